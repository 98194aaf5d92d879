"""Training speed of the learning baselines, in environment steps per second, on the paper's task.

    python benchmarks/training_speed.py                    # every learner, default measurement
    python benchmarks/training_speed.py --learners ddpg trpo --repeats 3
    python benchmarks/training_speed.py --variants         # also the cadence / head variants below

Each row trains one learner through the public API (``get_algorithm(name).train``) on the paper's
configuration (N = 100, 1000-step episodes; "ddpg" preset for DDPG and the decentralised learners,
"trpo" for TRPO) for a short run and times the steady state: from the first progress report after
``--skip`` steps (past DDPG's random warm-up and the first TRPO batch) to the end. The rate is
extrapolated to the learner's default budget (DDPG, PPO, TD3: 100 episodes; TRPO: 270). Wall-clock
and CPU (process) time are both reported: on a shared machine the wall rate falls with other
people's load while the CPU rate mostly does not, so the load average is printed too. With
``--repeats`` the best repeat is kept (the least disturbed one).

The ``bounds`` column is the fraction of action components the learner sent to the env that lay
exactly on 0 or 1 during the run (clipped Gaussian samples, or saturated tanh plus noise). The
``trpo_sb3_head`` variant is sb3-contrib's own Gaussian head (linear mean, log-std 0) for
comparison with the sigmoid mean and log-std log(0.2) that ``trpo`` uses.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time
from dataclasses import dataclass

import torch

import swarm_marl
from swarm_marl import aes_flock_v0
from swarm_marl.algorithms import TrainingCallback, get_algorithm


@dataclass(frozen=True)
class Case:
    """One row: a learner, its hyperparameters and the measurement."""

    label: str
    name: str
    hyperparameters: dict
    preset: str
    steps: int
    skip: int


CASES = {
    "ddpg": Case("ddpg", "ddpg", {}, "ddpg", 4000, 1500),
    "trpo": Case("trpo", "trpo", {}, "trpo", 8192, 1024),
    "ppo_shared": Case("ppo_shared", "ppo_shared", {}, "ddpg", 2048, 256),
    "td3_shared": Case("td3_shared", "td3_shared", {}, "ddpg", 3200, 1200),
}
VARIANTS = {
    "ddpg_n_envs4": Case(
        "ddpg n_envs=4 gradient_steps=4", "ddpg", {"n_envs": 4, "gradient_steps": 4}, "ddpg", 3000, 1500
    ),
    "ddpg_train_freq4": Case(
        "ddpg train_freq=4 gradient_steps=4", "ddpg", {"train_freq": 4, "gradient_steps": 4}, "ddpg", 3000, 1500
    ),
    "ddpg_batch_norm": Case("ddpg batch_norm", "ddpg", {"batch_norm": True}, "ddpg", 3000, 1500),
    "ddpg_2threads": Case(
        "ddpg torch_threads=2", "ddpg", {"torch_threads": 2, "learning_starts": 900}, "ddpg", 1200, 1000
    ),
    "trpo_n_envs8": Case("trpo n_envs=8", "trpo", {"n_envs": 8}, "trpo", 12288, 2048),
    "trpo_sb3_head": Case(
        "trpo_sb3_head (linear mean, log-std 0)",
        "trpo",
        {"sigmoid_mean": False, "log_std_init": 0.0},
        "trpo",
        12288,
        2048,
    ),
}


class Timer(TrainingCallback):
    """Wall and CPU time at every progress report."""

    def __init__(self) -> None:
        self.marks: list[tuple[int, float, float]] = []

    def on_progress(self, env_steps: int, total_steps: int) -> None:
        self.marks.append((env_steps, time.perf_counter(), time.process_time()))

    def on_end(self, env_steps: int) -> None:
        self.marks.append((env_steps, time.perf_counter(), time.process_time()))

    def rates(self, skip: int) -> tuple[int, float, float]:
        start = next(mark for mark in self.marks if mark[0] >= skip)
        end = self.marks[-1]
        if end[0] <= start[0]:
            raise ValueError(f"nothing timed after {skip} steps: progress marks at {[m[0] for m in self.marks]}")
        steps = end[0] - start[0]
        return steps, steps / (end[1] - start[1]), steps / (end[2] - start[2])


def measure(case: Case) -> dict:
    algorithm = get_algorithm(case.name, **case.hyperparameters)
    options = {"n_robots": 100, "max_cycles": 1000, "preset": case.preset}
    if algorithm.setting == "centralised":
        factory = lambda: swarm_marl.AESFlockCentralisedEnv(**options)
    else:
        factory = lambda: aes_flock_v0.parallel_env(**options)
    timer = Timer()
    policy = algorithm.train(factory, case.steps, seed=0, callback=timer)
    steps, wall, cpu = timer.rates(case.skip)
    recorder = policy.model.env  # the EpisodeRecorder the learner trained through
    budget = type(algorithm).default_total_steps
    return {
        "learner": case.label,
        "setting": algorithm.setting,
        "measured_steps": steps,
        "wall_rate": wall,
        "cpu_rate": cpu,
        "budget": budget,
        "budget_minutes": budget / wall / 60,
        "bounds": recorder.bound_components / max(recorder.action_components, 1),
    }


def benchmark_rows(quick: bool = False) -> list[dict]:
    """Rows for ``benchmarks/speed.py``'s table: each learner's training env steps/s at N = 100.

    ``quick`` times a quarter of the usual steps (the warm-up skipped is unchanged).
    """
    rows = []
    for case in CASES.values():
        if quick:
            case = dataclasses.replace(case, steps=case.skip + max(256, (case.steps - case.skip) // 4))
        row = measure(case)
        rows.append({
            "case": f"training {row['learner']} ({row['setting']}) env steps/s",
            "steps_per_s": row["wall_rate"],
            "n_robots": 100,
            "batch": 1,
            "note": f"default budget {row['budget']} steps: {row['budget_minutes']:.1f} min at this rate",
        })
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--learners", nargs="+", default=list(CASES), choices=list(CASES) + list(VARIANTS))
    parser.add_argument(
        "--variants", action="store_true", help="also measure the variants (cadence, batch norm, threads, TRPO head)"
    )
    parser.add_argument("--repeats", type=int, default=1, help="keep the best of this many runs per row")
    args = parser.parse_args()
    names = list(args.learners) + (list(VARIANTS) if args.variants else [])
    load_before = os.getloadavg()
    print(
        f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs, torch {torch.__version__}"
    )
    print(
        f"# load average at start: {load_before[0]:.2f} (1 min), {load_before[1]:.2f} (5 min); the machine is shared\n"
    )
    header = "| learner | setting | steps timed | steps/s (wall) | steps/s (CPU) | default budget | minutes at wall rate | on bounds |"
    print(header)
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for name in names:
        case = CASES.get(name) or VARIANTS[name]
        rows = [measure(case) for _ in range(max(1, args.repeats))]
        row = max(rows, key=lambda r: r["wall_rate"])
        print(
            f"| {row['learner']} | {row['setting']} | {row['measured_steps']} | {row['wall_rate']:.0f} | {row['cpu_rate']:.0f} | "
            f"{row['budget']} | {row['budget_minutes']:.1f} | {row['bounds']:.1%} |",
            flush=True,
        )
    load_after = os.getloadavg()
    print(f"\n# load average at end: {load_after[0]:.2f} (1 min), {load_after[1]:.2f} (5 min)")


if __name__ == "__main__":
    main()
