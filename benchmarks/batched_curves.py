"""``ddpg_batched``'s learning curves against the committed SB3 ``ddpg`` curves of ``results/paper``.

    python benchmarks/batched_curves.py                 # the paper budget: 100 episodes, 5 seeds in one group
    python benchmarks/batched_curves.py --episodes 20   # the first 20 episodes only

Trains ``ddpg_batched`` with the paper suite's settings (N = 100, 1000-step episodes, "ddpg" preset,
seeds 0-4 in one group) and compares, episode by episode, its return and final polarisation
with the five SB3 seeds in ``results/paper/learning_curves.csv``: the SB3 seed band (min and max
over its 5 seeds), the fraction of batched (seed, episode) values inside that band, and the two
5-seed means. The seeds are different draws (the batched learner uses per-seed generators), so
the comparison is distributional. Writes ``batched_curves.csv`` (every episode of every seed of
both) and ``batched_curves.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

import swarm_marl
from swarm_marl.algorithms import TrainingCallback
from swarm_marl.algorithms.ddpg.batched import BatchedDDPG

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "results" / "performance"


class Curve(TrainingCallback):
    def __init__(self) -> None:
        self.rows: list[dict] = []

    def on_episode(self, record) -> None:  # an EpisodeRecord
        self.rows.append({"episode": record.episode, "return": record.episode_return,
                          "final_polarisation": record.final_polarisation, "mean_force": record.mean_force})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    torch.set_num_threads(1)
    seeds = [0, 1, 2, 3, 4]
    callbacks = [Curve() for _ in seeds]
    options = {"n_robots": 100, "max_cycles": 1000, "preset": "ddpg"}
    load = os.getloadavg()[0]
    start = time.perf_counter()
    BatchedDDPG().train_seeds(lambda: swarm_marl.AESFlockCentralisedEnv(**options), 1000 * args.episodes, seeds,
                              callbacks)
    minutes = (time.perf_counter() - start) / 60
    batched = pd.concat([pd.DataFrame(c.rows).assign(seed=s, learner="ddpg_batched") for s, c in zip(seeds, callbacks)])
    paper = pd.read_csv(ROOT / "results" / "paper" / "learning_curves.csv")
    sb3 = paper[(paper.algorithm == "ddpg") & (paper.episode < args.episodes)][
        ["episode", "return", "final_polarisation", "mean_force", "seed"]].assign(learner="ddpg (SB3, results/paper)")
    both = pd.concat([sb3, batched], ignore_index=True)
    args.out.mkdir(parents=True, exist_ok=True)
    both.to_csv(args.out / "batched_curves.csv", index=False)

    lines = ["# `ddpg_batched` learning curves vs the committed SB3 `ddpg` curves (`python benchmarks/batched_curves.py`)",
             "", (f"`--episodes {args.episodes}`, seeds 0-4 in one group, N = 100, 1000-step episodes, \"ddpg\" preset; "
                  f"trained in {minutes:.1f} min (load {load:.2f} at start). SB3: `results/paper/learning_curves.csv`."), "",
             "| metric | batched values inside the SB3 seed band | mean over episodes of the 5-seed mean: SB3 | batched |",
             "|---|---:|---:|---:|"]
    for metric in ("return", "final_polarisation"):
        band = sb3.groupby("episode")[metric].agg(["min", "max"])
        joined = batched.join(band, on="episode")
        inside = float(((joined[metric] >= joined["min"]) & (joined[metric] <= joined["max"])).mean())
        lines.append(f"| {metric} | {inside:.0%} | {sb3.groupby('episode')[metric].mean().mean():.3f} | "
                     f"{batched.groupby('episode')[metric].mean().mean():.3f} |")
    blocks = np.arange(args.episodes) // 10
    lines += ["", "Mean return per block of 10 episodes (5-seed means):", "",
              "| episodes | SB3 mean | SB3 seed range of block means | batched mean | batched seed range |",
              "|---|---:|---:|---:|---:|"]
    for block in sorted(set(blocks)):
        rows = []
        for frame in (sb3, batched):
            part = frame[frame.episode // 10 == block]
            per_seed = part.groupby("seed")["return"].mean()
            rows.append((per_seed.mean(), per_seed.min(), per_seed.max()))
        (a, a_lo, a_hi), (b, b_lo, b_hi) = rows
        lines.append(f"| {10 * block}-{10 * block + 9} | {a:.1f} | {a_lo:.1f} to {a_hi:.1f} | {b:.1f} | "
                     f"{b_lo:.1f} to {b_hi:.1f} |")
    (args.out / "batched_curves.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
