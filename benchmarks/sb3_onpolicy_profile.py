"""Where centralised TRPO's and shared PPO's training time goes, on the package's vector envs and on the previous path.

    python benchmarks/sb3_onpolicy_profile.py                     # 10 000 steps each, both paths
    python benchmarks/sb3_onpolicy_profile.py --steps 4000 --learners trpo
    python benchmarks/sb3_onpolicy_profile.py --smoke --out DIR   # a check: tiny batches, N = 25

Trains the paper's ``trpo`` (N = 100, 1000-step episodes, "trpo" preset, batch 512) and
``ppo_shared`` (the same env, n_steps 128 x 100 robots per rollout) through their ``train`` with
torch on one thread, once on their training envs (``AESFlockSB3VecEnv`` / ``AESFlockRobotVecEnv``,
"vector") and once on the path they trained on before (SB3's ``DummyVecEnv`` over the single env /
the ParallelEnv through SuperSuit and ``swarm_marl.integrations.supersuit``, "previous"), the two paths alternating in
one process so that both see the same load. The two paths train bit-identical parameters
(``tests/test_sb3_training_envs.py``); this measures only their cost. Every call of the methods that
do the work is timed by wrapping it (process CPU time, so other processes' load counts little; wall
time beside it):

* ``env step``: the vector env's ``step_wait`` (the simulation, rewards, observations, autoreset);
* ``recorder``: ``EpisodeRecorder``'s bookkeeping around it;
* ``rollout: policy forward``: the policy's forward pass choosing each step's actions;
* ``rollout: SB3 buffer + conversion``: ``RolloutBuffer.add``, ``obs_as_tensor`` and GAE
  (``compute_returns_and_advantage``);
* ``rollout: SB3 loop rest``: the rest of ``collect_rollouts`` (action clipping, callbacks, bootstraps);
* TRPO ``update: conjugate gradient`` (the CG solve with its Fisher-vector products),
  ``update: Fisher set-up`` (the closed-form product's Jacobian graph), ``update: policy step rest``
  (objective and KL gradients, line search), ``update: value fit`` (10 Adam epochs on the value
  function);
* PPO ``update: forward (evaluate_actions)``, ``update: backward``, ``update: optimizer step +
  clip``, ``update: minibatch sampling``, ``update: rest``.

A 640-step run of each learner and path first takes the one-time costs (imports, kernel compilation,
first calls) out of the rows. Writes ``sb3_onpolicy_profile.csv`` and ``.md`` to ``--out`` (default
``results/performance``). ``--smoke`` checks the script on a tiny run whose figures mean nothing:
N = 25, 50-step episodes, TRPO batches of 64, PPO rollouts of 16 steps and one epoch, 128 steps a
run, one repeat, and a first run of 128 steps.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pandas as pd
import torch

from swarm_marl import AESFlockCentralisedEnv, AESFlockEnv
from swarm_marl.algorithms import TrainingCallback, get_algorithm
from swarm_marl.algorithms.common.sb3_training import EpisodeRecorder

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # for benchmarks._options, run from anywhere
from benchmarks._options import add_output_options, parse_output_options

ENV = {"n_robots": 100, "max_cycles": 1000, "preset": "trpo"}
SMOKE_ENV = {"n_robots": 25, "max_cycles": 50, "preset": "trpo"}
#: The smoke run's hyperparameters: every part of both updates on a few small batches.
SMOKE_HYPERPARAMETERS = {"trpo": {"batch_size": 64, "value_batch_size": 32},
                         "ppo_shared": {"n_steps": 16, "n_epochs": 1}}


class Clock:
    """Accumulated (CPU, wall) seconds per category."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = defaultdict(float)
        self.wall: dict[str, float] = defaultdict(float)

    def add(self, name: str, cpu: float, wall: float) -> None:
        self.cpu[name] += cpu
        self.wall[name] += wall

    def wrap(self, owner: Any, attribute: str, name: str) -> None:
        """Time every call of ``owner.attribute`` (an instance's method or a module's function)."""
        function = getattr(owner, attribute)

        @functools.wraps(function)
        def timed(*args: Any, **kwargs: Any) -> Any:
            cpu, wall = time.process_time(), time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.add(name, time.process_time() - cpu, time.perf_counter() - wall)

        setattr(owner, attribute, timed)

    def wrap_loop(self, buffer: Any, names: Callable[[int | None], str]) -> None:
        """Time each pass over ``buffer.get(batch_size)``, loop body included, as ``names(batch_size)``."""
        get = buffer.get

        def timed_get(batch_size: int | None = None) -> Iterator[Any]:
            cpu, wall = time.process_time(), time.perf_counter()
            try:
                yield from get(batch_size)
            finally:
                self.add(names(batch_size), time.process_time() - cpu, time.perf_counter() - wall)

        buffer.get = timed_get


def previous_recorder(learner: Any, options: dict[str, Any]) -> EpisodeRecorder:
    """The training env the learner used before its vector env: DummyVecEnv / SuperSuit."""
    if learner.setting == "centralised":
        from stable_baselines3.common.vec_env import DummyVecEnv

        return EpisodeRecorder(DummyVecEnv([lambda: AESFlockCentralisedEnv(**options)] * learner.n_envs))
    from swarm_marl.integrations.supersuit import make_shared_vec_env

    return EpisodeRecorder(make_shared_vec_env(AESFlockEnv(**options), learner.n_copies),
                           agents_per_swarm=options["n_robots"])


def profile(learner: Any, path: str, steps: int, options: dict[str, Any] = ENV) -> dict[str, Any]:
    """Train ``learner`` for ``steps`` env steps on ``path`` ("vector" or "previous"), every piece timed."""
    import sb3_contrib.trpo.trpo as trpo_module
    import stable_baselines3.common.on_policy_algorithm as on_policy

    from swarm_marl.algorithms.trpo import fisher

    clock = Clock()
    cls = type(learner)
    build, make_model = cls.make_recorder, cls.make_model
    central = learner.setting == "centralised"

    def make_recorder(self: Any, env_options: dict[str, Any]) -> EpisodeRecorder:
        recorder = build(self, env_options) if path == "vector" else previous_recorder(self, options)
        clock.wrap(recorder.venv, "step_wait", "env step")
        clock.wrap(recorder, "step_wait", "_recorder+env")
        return recorder

    def timed_model(self: Any, recorder: EpisodeRecorder, *args: Any) -> Any:
        model = make_model(self, recorder, *args)
        clock.wrap(model, "collect_rollouts", "_rollout")
        clock.wrap(model, "train", "_update")
        clock.wrap(model.policy, "forward", "rollout: policy forward")
        clock.wrap(model.rollout_buffer, "add", "_buffer add")
        clock.wrap(model.rollout_buffer, "compute_returns_and_advantage", "_gae")
        if central:
            clock.wrap_loop(model.rollout_buffer, lambda b: "_policy step" if b is None else "update: value fit")
        else:
            clock.wrap_loop(model.rollout_buffer, lambda b: "_ppo epochs")
            clock.wrap(model.policy, "evaluate_actions", "update: forward (evaluate_actions)")
            clock.wrap(model.policy.optimizer, "step", "_optimizer step")
            clock.wrap(model.rollout_buffer, "_get_samples", "update: minibatch sampling")
        return model

    originals = {
        (on_policy, "obs_as_tensor"): on_policy.obs_as_tensor,
        (trpo_module, "conjugate_gradient_solver"): trpo_module.conjugate_gradient_solver,
        (fisher._GaussianFisher, "__init__"): fisher._GaussianFisher.__init__,
        (torch.Tensor, "backward"): torch.Tensor.backward,
        (torch.nn.utils, "clip_grad_norm_"): torch.nn.utils.clip_grad_norm_,
    }
    clock.wrap(on_policy, "obs_as_tensor", "_obs_as_tensor")
    clock.wrap(trpo_module, "conjugate_gradient_solver", "update: conjugate gradient")
    clock.wrap(fisher._GaussianFisher, "__init__", "update: Fisher set-up")
    clock.wrap(torch.Tensor, "backward", "_backward")
    clock.wrap(torch.nn.utils, "clip_grad_norm_", "_clip")
    cls.make_recorder, cls.make_model = make_recorder, timed_model  # type: ignore[method-assign]
    try:
        factory = (lambda: AESFlockCentralisedEnv(**options)) if central else (lambda: AESFlockEnv(**options))
        cpu, wall = time.process_time(), time.perf_counter()
        learner.train(factory, steps, seed=0, callback=TrainingCallback())
        total_cpu, total_wall = time.process_time() - cpu, time.perf_counter() - wall
    finally:
        cls.make_recorder, cls.make_model = build, make_model  # type: ignore[method-assign]
        for (owner, attribute), original in originals.items():
            setattr(owner, attribute, original)

    rows: dict[str, tuple[float, float]] = {}

    def part(name: str, *keys: str, minus: tuple[str, ...] = ()) -> None:
        rows[name] = tuple(sum(getattr(clock, kind)[k] for k in keys) - sum(getattr(clock, kind)[k] for k in minus)
                           for kind in ("cpu", "wall"))  # type: ignore[assignment]

    part("env step", "env step")
    part("recorder", "_recorder+env", minus=("env step",))
    part("rollout: policy forward", "rollout: policy forward")
    part("rollout: SB3 buffer + conversion", "_buffer add", "_obs_as_tensor", "_gae")
    part("rollout: SB3 loop rest", "_rollout", minus=("_recorder+env", "rollout: policy forward", "_buffer add",
                                                       "_obs_as_tensor", "_gae"))
    if central:
        part("update: conjugate gradient", "update: conjugate gradient")
        part("update: Fisher set-up", "update: Fisher set-up")
        part("update: policy step rest", "_policy step", minus=("update: conjugate gradient", "update: Fisher set-up"))
        part("update: value fit", "update: value fit")
        part("update: rest", "_update", minus=("_policy step", "update: value fit"))
    else:
        part("update: forward (evaluate_actions)", "update: forward (evaluate_actions)")
        part("update: backward", "_backward")
        part("update: optimizer step + clip", "_optimizer step", "_clip")
        part("update: minibatch sampling", "update: minibatch sampling")
        part("update: rest", "_update", minus=("update: forward (evaluate_actions)", "_backward", "_optimizer step",
                                               "_clip", "update: minibatch sampling"))
    part("rollout (total)", "_rollout")
    part("update (total)", "_update")
    rows["outside learn (set-up)"] = (total_cpu - clock.cpu["_rollout"] - clock.cpu["_update"],
                                      total_wall - clock.wall["_rollout"] - clock.wall["_update"])
    rows["total"] = (total_cpu, total_wall)
    return {"rows": rows, "steps": steps}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=10_000, help="env steps per run (N = 100 robots)")
    parser.add_argument("--learners", nargs="+", default=["trpo", "ppo_shared"], choices=["trpo", "ppo_shared"])
    parser.add_argument("--repeats", type=int, default=2, help="runs per (learner, path), interleaved; the CSV keeps all")
    parser.add_argument("--note", default="", help="a sentence on the machine's state for the report (e.g. its load)")
    add_output_options(parser, "results/performance", "N = 25, tiny batches, 128 steps a run")
    args = parse_output_options(parser, argv, Path(__file__).resolve().parent.parent / "results" / "performance")
    options, hyperparameters, first_steps = ENV, {"trpo": {}, "ppo_shared": {}}, 640
    if args.smoke:
        options, hyperparameters, first_steps = SMOKE_ENV, SMOKE_HYPERPARAMETERS, 128
        args.steps, args.repeats = 128, 1
    torch.set_num_threads(1)
    learners = {name: get_algorithm(name, **hyperparameters[name]) for name in args.learners}
    records = []
    for name in args.learners:  # one-time costs (imports, kernel compilation, first calls) out of the rows
        for path in ("previous", "vector"):
            profile(learners[name], path, first_steps, options)
    loads = [os.getloadavg()]
    for name in args.learners:
        for repeat in range(args.repeats):
            for path in ("previous", "vector"):
                result = profile(learners[name], path, args.steps, options)
                loads.append(os.getloadavg())
                for part, (cpu, wall) in result["rows"].items():
                    records.append({"learner": name, "path": path, "repeat": repeat, "part": part,
                                    "cpu_s": round(cpu, 3), "wall_s": round(wall, 3),
                                    "cpu_ms_per_step": round(1000 * cpu / args.steps, 4)})
                total = result["rows"]["total"]
                print(f"{name:10s} {path:8s} #{repeat} cpu {total[0]:7.1f} s  wall {total[1]:7.1f} s", flush=True)
    frame = pd.DataFrame(records)
    args.out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(args.out / "sb3_onpolicy_profile.csv", index=False)
    # each part: the mean over repeats of CPU ms per env step
    mean = frame.groupby(["learner", "part", "path"])["cpu_ms_per_step"].mean()
    order = list(dict.fromkeys(zip(frame.learner, frame.part)))
    outer = ("env step", "recorder", "rollout: ", "update: ")

    def ms(learner: str, part: str, path: str = "vector") -> float:
        return float(mean[(learner, part, path)])

    body = ["| learner | part | previous (ms/step) | vector (ms/step) | vector share of total |",
            "|---|---|---:|---:|---:|"]
    for learner, part in sorted(order, key=lambda key: (args.learners.index(key[0]), not key[1].startswith(outer))):
        share = 100 * ms(learner, part) / ms(learner, "total")
        body.append(f"| {learner} | {part} | {ms(learner, part, 'previous'):.3f} | {ms(learner, part):.3f} | "
                    f"{share:.1f}% |")
    # Seed batching shares per-call overhead between S seeds; the work that grows with the data does not
    # shrink. Upper bound on the gain: the rollout's per-step overhead (the policy's forward pass for
    # one swarm, SB3's loop, buffer, recorder) vanishes; the env step and the whole update stay.
    shared = ("rollout: policy forward", "rollout: SB3 loop rest", "rollout: SB3 buffer + conversion", "recorder")
    bound = [("| learner | now (ms/step) | floor if seed-batched (ms/step) | best speed-up | 5 seeds x 270k steps now "
             "(CPU min) | at the floor (CPU min) |"), "|---|---:|---:|---:|---:|---:|"]
    minutes_now = minutes_floor = 0.0
    gains = {}
    for learner in args.learners:
        total = ms(learner, "total")
        floor = total - sum(ms(learner, part) for part in shared)
        now, at_floor = 5 * 270_000 * total / 60_000, 5 * 270_000 * floor / 60_000
        gains[learner] = total / floor
        minutes_now, minutes_floor = minutes_now + now, minutes_floor + at_floor
        bound.append(f"| {learner} | {total:.3f} | {floor:.3f} | {total / floor:.2f}x | {now:.0f} | {at_floor:.0f} |")
    kind = "the smoke run's tiny" if args.smoke else "paper"
    lines = [
        "# Where centralised TRPO's and shared PPO's training time goes",
        "",
        (f"`python benchmarks/sb3_onpolicy_profile.py --steps {args.steps} --repeats {args.repeats} --learners "
         f"{' '.join(args.learners)}`: {args.steps} env steps per run, N = {options['n_robots']}, "
         f"{options['max_cycles']}-step episodes, \"trpo\" preset, "
         f"{kind} hyperparameters, torch on 1 thread; ms of process CPU time per env step (wall-clock in the CSV). "
         "\"previous\": DummyVecEnv / SuperSuit; \"vector\": the package's vector envs (bit-identical training). "
         f"Prefixed rows split the `(total)` rows; the mean of {args.repeats} interleaved runs per path."),
        "",
        f"Machine: {platform.platform()}, {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"torch {torch.__version__}; load averages (1, 5, 15 min) before and after each run: "
        + ", ".join(f"({a:.2f}, {b:.2f}, {c:.2f})" for a, b, c in loads) + ". " + args.note,
        "",
        *body,
        "",
        "## What seed batching could buy",
        "",
        ("Seed batching shares per-call overhead between S seeds; the work that grows with the data (the env "
         "step, every gradient, conjugate-gradient and value-fit pass over a batch) does not shrink. Floor: the "
         "vector path with the rollout's per-step overhead (policy forward, SB3 loop, buffer and recorder) "
         "gone entirely, an upper bound on what any S buys per seed. Sweep minutes: paper_v1's 5 seeds x "
         "270 episodes, CPU time; `--jobs 2` on 2 idle cores halves the wall-clock at best."),
        "",
        *bound,
        "",
        (f"TRPO and PPO together: {minutes_now:.0f} CPU minutes now ({minutes_now / 2:.0f} min of wall-clock on 2 "
         f"idle cores), {minutes_floor:.0f} ({minutes_floor / 2:.0f}) at the seed-batching floor."),
        "",
        "## Recommendation",
        "",
        ("Seed batching pays where per-call overhead dominates (DDPG's batch-32 update after every env step). "
         "Here much of the time is work that grows with the data: "
         + "; ".join(f"{learner} at most {gain:.2f}x per seed, even if batching removed the rollout's overhead "
                     "entirely" for learner, gain in gains.items())
         + ". The update (TRPO's conjugate gradient and value fit over 512-image batches, PPO's 20 minibatch "
         "passes over 12 800 robot transitions per rollout) stays whatever S is. A paper_v1 sweep's TRPO and PPO "
         f"rows cannot train in under {minutes_floor / 2:.0f} min of wall-clock on 2 cores at this floor "
         f"({minutes_now / 2:.0f} min today), before DDPG's, TD3's and the references' rows."),
        "",
    ]
    (args.out / "sb3_onpolicy_profile.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
