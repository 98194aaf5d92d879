"""Where a paper-budget DDPG run spends its time: the environment, the gradient updates, the rest.

    python benchmarks/ddpg_profile.py                  # 4000 steps (1000 warm-up + 3000 learning)
    python benchmarks/ddpg_profile.py --steps 8000

Trains the paper's centralised DDPG (``get_algorithm("ddpg")``, N = 100, 1000-step episodes,
"ddpg" preset, torch on one thread) through the public API and times, by wrapping the methods
that do the work, every call of:

* ``env``: ``AESFlockCentralisedEnv.step`` and ``reset`` (the simulation, reward and image);
* ``update: replay sample``, ``update: backward``, ``update: optimizer step`` and ``update: rest``
  (forward passes, losses, the soft target update), which together are SB3's ``train`` (one
  gradient step of critic and actor per env step, batch 32, as the paper has it);
* ``action selection``: the actor's forward pass for the next action (``policy.predict``);
* ``SB3 loop and wrappers``: everything else (replay-buffer insertion, OU noise, the vector-env
  and recording wrappers, callbacks).

Only the learning phase (after ``learning_starts``) is counted, so the shares describe the 97% of
a 100-episode run that learns. CPU (process) time is reported beside wall-clock because the machine
may be shared; the shares use CPU time. Writes ``results/performance/ddpg_profile.csv`` and ``.md``.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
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
from swarm_marl.algorithms.ddpg.sb3 import LeanDDPG
from swarm_marl.envs.centralised import AESFlockCentralisedEnv

OUT = Path(__file__).resolve().parent.parent / "results" / "performance"
PAPER_STEPS = 100_000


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


def profile(steps: int, learning_starts: int) -> tuple[pd.DataFrame, dict[str, float]]:
    torch.set_num_threads(1)
    clock = Clock()
    clock.wrap(AESFlockCentralisedEnv, "step", "env")
    clock.wrap(AESFlockCentralisedEnv, "reset", "env")
    clock.wrap(LeanDDPG, "train", "update (total)")
    clock.wrap(stable_baselines3.common.buffers.ReplayBuffer, "sample", "update: replay sample")
    clock.wrap(torch.Tensor, "backward", "update: backward")
    clock.wrap(torch.optim.SGD, "step", "update: optimizer step")
    clock.wrap(stable_baselines3.td3.policies.TD3Policy, "predict", "action selection")

    algorithm = get_algorithm("ddpg", learning_starts=learning_starts)
    options = {"n_robots": 100, "max_cycles": 1000, "preset": "ddpg"}
    callback = StartAfter(clock, learning_starts + 100)
    algorithm.train(lambda: swarm_marl.AESFlockCentralisedEnv(**options), steps, seed=0, callback=callback)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000, help="env steps of the run (default 4000)")
    parser.add_argument("--learning-starts", type=int, default=1000, help="DDPG's warm-up (the paper setting: 1000)")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    load = os.getloadavg()
    table, span = profile(args.steps, args.learning_starts)
    minutes_cpu = PAPER_STEPS * span["cpu"] / span["steps"] / 60
    minutes_wall = PAPER_STEPS * span["wall"] / span["steps"] / 60
    env_share = float(table.loc[table["component"] == "env", "share_of_cpu"].iloc[0])
    header = (
        f"DDPG (paper settings, N = 100) learning phase: {span['steps']} env steps timed; "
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
