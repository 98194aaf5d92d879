"""Wall-clock of ``swarm-marl bench`` on a small paper-settings DDPG suite: 1 seed against 5 seeds.

    python benchmarks/seed_group_bench.py              # ddpg (SB3, one run at a time) and ddpg_batched (a seed group)
    python benchmarks/seed_group_bench.py --repeats 2
    python benchmarks/seed_group_bench.py --smoke --out DIR   # 1 vs 2 seeds, N = 25, 2 episodes of 20 steps

The suite: the paper's DDPG settings, N = 100, 6 training episodes of 200 steps (1200 env steps,
the first 1000 the uniform warm-up), 2 evaluation episodes, ``--jobs 1``. Each timing is the
whole command in a fresh process (start-up, training, evaluation, report), for ``--only seed=0``
and for all 5 seeds, into a fresh results folder; the configurations are interleaved so that the
ratios see the same load. Writes ``seed_group_bench.csv`` and ``.md`` to ``--out`` (default
``results/performance``). ``--smoke`` checks the script on a tiny suite (1 seed against 2, N = 25,
2 training episodes of 20 steps, 10 of warm-up, 1 evaluation episode) and rebuilds the table from
its CSV as ``--summarise`` does; its times mean nothing.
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

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # for benchmarks._options, run from anywhere
from benchmarks._options import add_output_options, parse_output_options

OUT = Path(__file__).resolve().parent.parent / "results" / "performance"
LEARNERS = ("ddpg", "ddpg_batched")
SUITE = """name = "seed_groups"
seeds = {seeds}
eval_episodes = {eval_episodes}
snapshot_steps = [0, {max_cycles}]

[env]
n_robots = {n_robots}
max_cycles = {max_cycles}
preset = "ddpg"

[[algorithms]]
label = "{label}"
spec = "{label}"
episodes = {episodes}
hyperparameters = {{ learning_starts = {learning_starts} }}
"""
#: The measured suite (the first 1000 of its 1200 steps the paper's warm-up) and the smoke run's.
PAPER = {"group": 5, "n_robots": 100, "max_cycles": 200, "episodes": 6, "eval_episodes": 2, "learning_starts": 1000}
SMOKE = {"group": 2, "n_robots": 25, "max_cycles": 20, "episodes": 2, "eval_episodes": 1, "learning_starts": 10}


def timed_bench(label: str, seeds: int, folder: Path, settings: dict[str, int]) -> tuple[float, pd.DataFrame]:
    suite = folder / f"{label}.toml"
    options = {key: value for key, value in settings.items() if key != "group"}
    suite.write_text(SUITE.format(label=label, seeds=list(range(settings["group"])), **options))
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


def summarise(csv: Path, out: Path) -> None:
    """Rebuild ``out/seed_group_bench.md`` from a ``seed_group_bench.csv``, keeping the existing header."""
    old = (out / "seed_group_bench.md").read_text().split("\n| learner |")[0].splitlines()[2:]
    write_markdown(pd.read_csv(csv), out, old)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--summarise", type=Path, metavar="CSV",
                        help="rebuild seed_group_bench.md in --out from a seed_group_bench.csv (header from the existing .md)")
    add_output_options(parser, "results/performance", "1 vs 2 seeds on a tiny suite, then --summarise of its CSV")
    args = parse_output_options(parser, argv, OUT)
    if args.summarise:
        summarise(args.summarise, args.out)
        return
    settings = SMOKE if args.smoke else PAPER
    load_start = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory(prefix="seed_group_bench_") as folder:
        for repeat in range(args.repeats):
            for label in LEARNERS:
                for seeds in (1, settings["group"]):
                    seconds, runtime = timed_bench(label, seeds, Path(folder), settings)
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
        (f"Paper-settings DDPG, N = {settings['n_robots']}, {settings['episodes']} training episodes of "
         f"{settings['max_cycles']} steps, {settings['eval_episodes']} evaluation episodes, `--jobs 1`; "
         f"whole command wall-clock, best of {args.repeats}; shared 2-core machine."), "",
        f"Load at start: `{load_start}`; at end: `{load_end}`."])
    if args.smoke:
        summarise(args.out / "seed_group_bench.csv", args.out)


def write_markdown(raw: pd.DataFrame, out: Path, header: list[str]) -> None:
    best = raw.loc[raw.groupby(["learner", "seeds"], sort=False)["wall_seconds"].idxmin()].set_index(["learner", "seeds"])
    g = int(raw["seeds"].max())  # the group's seeds (5 in the measurement)
    lines = [f"# `swarm-marl bench`, 1 seed vs {g} seeds (`python benchmarks/seed_group_bench.py`)", "", *header, "",
             (f"| learner | 1 seed (s) | {g} seeds (s) | {g} seeds / 1 seed | per-repeat ratios | {g} seeds: group size | "
              f"{g} seeds: training (s) |"), "|---|---:|---:|---:|---|---:|---:|"]
    for label in LEARNERS:
        one, five = best.loc[(label, 1)], best.loc[(label, g)]
        mine = raw[raw.learner == label].pivot(index="repeat", columns="seeds", values="wall_seconds")
        ratios = ", ".join(f"{r:.2f}" for r in (mine[g] / mine[1]))
        five_runs = raw[(raw.learner == label) & (raw.seeds == g) & (raw["repeat"] == five["repeat"])].iloc[0]
        # one group: its wall-clock; SB3: g runs in turn (runtime.csv's largest run time x g is an upper bound)
        training = (f"{five_runs.train_seconds:.1f}" if five_runs.group_size > 1
                    else f"<= {g * five_runs.train_seconds:.1f} ({g} runs)")
        lines.append(f"| {label} | {one.wall_seconds:.1f} | {five.wall_seconds:.1f} | "
                     f"{five.wall_seconds / one.wall_seconds:.2f}x | {ratios} | {int(five.group_size)} | {training} |")
    (out / "seed_group_bench.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
