"""Wall-clock of ``swarm-marl bench`` on a small paper-settings DDPG suite: 1 seed against 5 seeds.

    python benchmarks/seed_group_bench.py              # ddpg (SB3, one run at a time) and ddpg_batched (a seed group)
    python benchmarks/seed_group_bench.py --repeats 2

The suite: the paper's DDPG settings, N = 100, 6 training episodes of 200 steps (1200 env steps,
the first 1000 the uniform warm-up), 2 evaluation episodes, ``--jobs 1``. Each timing is the
whole command in a fresh process (start-up, training, evaluation, report), for ``--only seed=0``
and for all 5 seeds, into a fresh results folder; the configurations are interleaved so that the
ratios see the same load. Writes ``seed_group_bench.csv`` and ``.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

OUT = Path(__file__).resolve().parent.parent / "results" / "performance"
SPECS = {"ddpg": "ddpg", "ddpg_batched": "ddpg_batched"}
SUITE = """name = "seed_groups"
seeds = [0, 1, 2, 3, 4]
eval_episodes = 2
snapshot_steps = [0, 200]

[env]
n_robots = 100
max_cycles = 200
preset = "ddpg"

[[algorithms]]
label = "{label}"
spec = "{spec}"
episodes = 6
"""


def timed_bench(label: str, seeds: int, folder: Path) -> tuple[float, pd.DataFrame]:
    suite = folder / f"{label}.toml"
    suite.write_text(SUITE.format(label=label, spec=SPECS[label]))
    results = folder / f"results_{label}_{seeds}_{time.monotonic_ns()}"
    command = [sys.executable, "-m", "swarm_marl", "bench", str(suite), "--results", str(results), "--jobs", "1", "-q"]
    if seeds == 1:
        command += ["--only", "seed=0"]
    start = time.perf_counter()
    subprocess.run(command, check=True, env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)})
    seconds = time.perf_counter() - start
    runtime = pd.read_csv(results / "seed_groups" / "runtime.csv")
    if len(runtime) != seeds:
        raise RuntimeError(f"{label}: expected {seeds} finished run(s), runtime.csv has {len(runtime)}")
    return seconds, runtime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--summarise", type=Path, metavar="CSV",
                        help="rebuild seed_group_bench.md in --out from a seed_group_bench.csv (header from the existing .md)")
    args = parser.parse_args()
    if args.summarise:
        old = (args.out / "seed_group_bench.md").read_text().split("\n| learner |")[0].splitlines()[2:]
        write_markdown(pd.read_csv(args.summarise), args.out, old)
        return
    load_start = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory(prefix="seed_group_bench_") as folder:
        for repeat in range(args.repeats):
            for label in SPECS:
                for seeds in (1, 5):
                    seconds, runtime = timed_bench(label, seeds, Path(folder))
                    rows.append({"learner": label, "seeds": seeds, "repeat": repeat, "wall_seconds": seconds,
                                 "group_size": int(runtime["group_size"].max()),
                                 "train_seconds": float(runtime["train_seconds"].max()),
                                 "eval_seconds": float(runtime["eval_seconds"].sum()),
                                 "load_1min": os.getloadavg()[0]})
                    print(f"{label:>13} {seeds} seed(s): {seconds:.1f} s (load {rows[-1]['load_1min']:.2f})", flush=True)
    load_end = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    raw = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    raw.to_csv(args.out / "seed_group_bench.csv", index=False)
    write_markdown(raw, args.out, [
        (f"Paper-settings DDPG, N = 100, 6 training episodes of 200 steps, 2 evaluation episodes, `--jobs 1`; "
         f"whole command wall-clock, best of {args.repeats}; shared 2-core machine."), "",
        f"Load at start: `{load_start}`; at end: `{load_end}`."])


def write_markdown(raw: pd.DataFrame, out: Path, header: list[str]) -> None:
    best = raw.loc[raw.groupby(["learner", "seeds"], sort=False)["wall_seconds"].idxmin()].set_index(["learner", "seeds"])
    lines = ["# `swarm-marl bench`, 1 seed vs 5 seeds (`python benchmarks/seed_group_bench.py`)", "", *header, "",
             ("| learner | 1 seed (s) | 5 seeds (s) | 5 seeds / 1 seed | per-repeat ratios | 5 seeds: group size | "
              "5 seeds: training (s) |"), "|---|---:|---:|---:|---|---:|---:|"]
    for label in SPECS:
        one, five = best.loc[(label, 1)], best.loc[(label, 5)]
        mine = raw[raw.learner == label].pivot(index="repeat", columns="seeds", values="wall_seconds")
        ratios = ", ".join(f"{r:.2f}" for r in (mine[5] / mine[1]))
        five_runs = raw[(raw.learner == label) & (raw.seeds == 5) & (raw["repeat"] == five["repeat"])].iloc[0]
        # one group: its wall-clock; SB3: 5 runs in turn (runtime.csv's largest run time x 5 is an upper bound)
        training = (f"{five_runs.train_seconds:.1f}" if five_runs.group_size > 1
                    else f"<= {5 * five_runs.train_seconds:.1f} (5 runs)")
        lines.append(f"| {label} | {one.wall_seconds:.1f} | {five.wall_seconds:.1f} | "
                     f"{five.wall_seconds / one.wall_seconds:.2f}x | {ratios} | {int(five.group_size)} | {training} |")
    (out / "seed_group_bench.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
