"""Where a paper-budget DDPG run spends its time: the environment, the gradient updates, the rest.

    python benchmarks/ddpg_profile.py                  # 4000 steps (1000 warm-up + 3000 learning)
    python benchmarks/ddpg_profile.py --steps 8000
    python benchmarks/ddpg_profile.py --smoke --out DIR   # 300 steps, N = 25, 50-step episodes: a check

Trains the paper's centralised DDPG (``get_algorithm("ddpg")``, N = 100, 1000-step episodes,
"ddpg" preset, torch on one thread) through the public API and times, by wrapping the methods
that do the work, every call of:

* ``env``: the training vector env's ``step_wait`` and ``reset`` (``AESFlockSB3VecEnv``: the
  simulation, reward and image);
* ``update: replay sample``, ``update: backward``, ``update: optimizer step`` and ``update: rest``
  (forward passes, losses, the soft target update), which together are SB3's ``train`` (one
  gradient step of critic and actor per env step, batch 32, as the paper has it);
* ``action selection``: the actor's forward pass for the next action (``policy.predict``);
* ``SB3 loop and wrappers``: everything else (replay-buffer insertion, OU noise, the vector-env
  and recording wrappers, callbacks).

Only the learning phase (after ``learning_starts``) is counted, so the shares describe the 97% of
a 100-episode run that learns. CPU (process) time is reported beside wall-clock because the machine
may be shared; the shares use CPU time. Writes ``ddpg_profile.csv`` and ``.md`` to ``--out`` (default
``results/performance``). ``--smoke`` checks the script on a tiny run (300 steps, 100 of warm-up, N = 25,
50-step episodes so that progress reports come often enough to time); its figures mean nothing.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd
import stable_baselines3
import torch

import swarm_marl
from swarm_marl.algorithms import TrainingCallback, get_algorithm
from swarm_marl.vector import AESFlockSB3VecEnv

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # for benchmarks._options, run from anywhere
from benchmarks._options import add_output_options, parse_output_options

OUT = Path(__file__).resolve().parent.parent / "results" / "performance"
PAPER_STEPS = 100_000
PAPER_ENV = {"n_robots": 100, "max_cycles": 1000, "preset": "ddpg"}
SMOKE_ENV = {"n_robots": 25, "max_cycles": 50, "preset": "ddpg"}


class Clock:
    """Accumulated wall and CPU seconds per component, counted only while ``active``."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = defaultdict(float)
        self.cpu: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self.active = False

    def wrap(self, owner: Any, name: str, component: str) -> None:
        original: Callable[..., Any] = getattr(owner, name)

        @functools.wraps(original)
        def timed(*args: Any, **kwargs: Any) -> Any:
            if not self.active:
                return original(*args, **kwargs)
            wall, cpu = time.perf_counter(), time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                self.wall[component] += time.perf_counter() - wall
                self.cpu[component] += time.process_time() - cpu
                self.calls[component] += 1

        setattr(owner, name, timed)


class StartAfter(TrainingCallback):
    """Switches the clock on at the first progress report past ``start`` steps; records the span."""

    def __init__(self, clock: Clock, start: int) -> None:
        self.clock, self.start = clock, start
        self.span: dict[str, float] = {}

    def on_progress(self, env_steps: int, total_steps: int) -> None:
        if not self.clock.active and env_steps >= self.start:
            self.clock.active = True
            self.span = {"steps": env_steps, "wall": time.perf_counter(), "cpu": time.process_time()}

    def on_end(self, env_steps: int) -> None:
        self.span = {
            "steps": env_steps - self.span["steps"],
            "wall": time.perf_counter() - self.span["wall"],
            "cpu": time.process_time() - self.span["cpu"],
        }
        self.clock.active = False


def profile(steps: int, learning_starts: int, options: dict[str, Any]) -> tuple[pd.DataFrame, dict[str, float]]:
    torch.set_num_threads(1)
    clock = Clock()
    algorithm = get_algorithm("ddpg", learning_starts=learning_starts)
    learner = type(algorithm)
    make_model = learner.make_model

    def timed_model(self: Any, *args: Any) -> Any:
        model = make_model(self, *args)
        clock.wrap(model, "train", "update (total)")  # the instance's: SB3's learn calls self.train
        return model

    originals = [(owner, name, getattr(owner, name)) for owner, name in (
        (AESFlockSB3VecEnv, "step_wait"), (AESFlockSB3VecEnv, "reset"),
        (stable_baselines3.common.buffers.ReplayBuffer, "sample"), (torch.Tensor, "backward"),
        (torch.optim.SGD, "step"), (stable_baselines3.td3.policies.TD3Policy, "predict"), (learner, "make_model"))]
    clock.wrap(AESFlockSB3VecEnv, "step_wait", "env")
    clock.wrap(AESFlockSB3VecEnv, "reset", "env")
    clock.wrap(stable_baselines3.common.buffers.ReplayBuffer, "sample", "update: replay sample")
    clock.wrap(torch.Tensor, "backward", "update: backward")
    clock.wrap(torch.optim.SGD, "step", "update: optimizer step")
    clock.wrap(stable_baselines3.td3.policies.TD3Policy, "predict", "action selection")
    learner.make_model = timed_model  # type: ignore[method-assign]
    callback = StartAfter(clock, learning_starts + 100)
    try:
        algorithm.train(lambda: swarm_marl.AESFlockCentralisedEnv(**options), steps, seed=0, callback=callback)
    finally:
        for owner, name, original in originals:
            setattr(owner, name, original)
    span = callback.span

    update_parts = ("update: replay sample", "update: backward", "update: optimizer step")
    cpu, wall = dict(clock.cpu), dict(clock.wall)
    cpu["update: rest"] = cpu["update (total)"] - sum(cpu.get(k, 0.0) for k in update_parts)
    wall["update: rest"] = wall["update (total)"] - sum(wall.get(k, 0.0) for k in update_parts)
    counted = ("env", "update (total)", "action selection")
    cpu["SB3 loop and wrappers"] = span["cpu"] - sum(cpu.get(k, 0.0) for k in counted)
    wall["SB3 loop and wrappers"] = span["wall"] - sum(wall.get(k, 0.0) for k in counted)
    order = ["env", *update_parts, "update: rest", "update (total)", "action selection", "SB3 loop and wrappers"]
    rows = [
        {
            "component": name,
            "cpu_us_per_env_step": 1e6 * cpu.get(name, 0.0) / span["steps"],
            "wall_us_per_env_step": 1e6 * wall.get(name, 0.0) / span["steps"],
            "share_of_cpu": cpu.get(name, 0.0) / span["cpu"],
            "calls": clock.calls.get(name, 0),
        }
        for name in order
    ]
    rows.append(
        {
            "component": "whole learning phase",
            "cpu_us_per_env_step": 1e6 * span["cpu"] / span["steps"],
            "wall_us_per_env_step": 1e6 * span["wall"] / span["steps"],
            "share_of_cpu": 1.0,
            "calls": span["steps"],
        }
    )
    return pd.DataFrame(rows), span


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000, help="env steps of the run (default 4000)")
    parser.add_argument("--learning-starts", type=int, default=1000, help="DDPG's warm-up (the paper setting: 1000)")
    add_output_options(parser, "results/performance", "300 steps, 100 of warm-up, N = 25, 50-step episodes")
    args = parse_output_options(parser, argv, OUT)
    options = PAPER_ENV
    if args.smoke:
        args.steps, args.learning_starts, options = 300, 100, SMOKE_ENV
    load = os.getloadavg()
    table, span = profile(args.steps, args.learning_starts, options)
    minutes_cpu = PAPER_STEPS * span["cpu"] / span["steps"] / 60
    minutes_wall = PAPER_STEPS * span["wall"] / span["steps"] / 60
    env_share = float(table.loc[table["component"] == "env", "share_of_cpu"].iloc[0])
    header = (
        f"DDPG (paper settings, N = {options['n_robots']}, {options['max_cycles']}-step episodes) learning phase: "
        f"{span['steps']} env steps timed; "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs, torch {torch.__version__} "
        f"(1 thread), stable-baselines3 {stable_baselines3.__version__}; load average {load[0]:.2f} at start. "
        f"At this rate a {PAPER_STEPS}-step run takes {minutes_cpu:.1f} min of CPU ({minutes_wall:.1f} min wall); "
        f"the environment is {env_share:.1%} of it."
    )
    print(header)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "ddpg_profile.csv", index=False)
    lines = [
        "# Where DDPG's time goes (`python benchmarks/ddpg_profile.py`)",
        "",
        header,
        "",
        "| component | CPU us / env step | wall us / env step | share of CPU | calls |",
        "|---|---:|---:|---:|---:|",
        *[
            f"| {r.component} | {r.cpu_us_per_env_step:.1f} | {r.wall_us_per_env_step:.1f} | {r.share_of_cpu:.1%} | {r.calls} |"
            for r in table.itertuples()
        ],
        "",
    ]
    (args.out / "ddpg_profile.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
