"""The step cost of every env form with 30% of the robots failed against the intact swarm (issue 15's Speed).

    python benchmarks/failure_speed.py --baseline-root ../swarm_marl-main --out results/performance
    python benchmarks/failure_speed.py --smoke --out DIR   # both measurements once, in seconds (the tests' run)

Two measurements, both at N = 100 with episodes that never end while timed (``max_cycles`` = 10^9):

* **failed vs intact**, in ``--processes`` fresh worker processes one after another: in each, for
  each env form (``aes_flock_v0`` ParallelEnv, ``AESFlockCentralisedEnv``, ``AESFlockVectorEnv``
  and ``AESFlockRobotVecEnv`` at B = 1 and 64) three envs are built, intact, 30% vanished and 30%
  frozen (``failure_step=1``, so the robots fail in the first step and every timed step is a
  failed swarm's), and their steps are timed in alternating blocks, ``--repeats`` rounds; a
  process's figure is the median over its rounds, and the table gives the median over the
  processes (each process's ratio is listed: they differ by a few percent at B = 1, more than
  the rounds within one process do). Target: a failed swarm's step costs no more than the intact
  one's (ratio <= 1).
* **failures off vs a baseline tree** (``--baseline-root``, e.g. the main branch's checkout): the
  intact rows are timed by worker processes that import the package from this tree or from the
  baseline, alternately, ``--rounds`` times each; the figure is the median ratio over the rounds.
  Target: within 5% (ratio <= 1.05). The baseline's numba cache goes to a temporary folder, so
  nothing is written into that tree.

Times are thread CPU time (``time.thread_time``) per step: the machine may be shared, and CPU time
is less disturbed by other processes than wall time (both are recorded). Writes
``OUT/failure_speed.{csv,md}`` with the command, machine and load averages, and nothing else.
``--smoke``: one process, one round, one short block each; without ``--baseline-root`` the
comparison runs against this same tree, so that both measurements run.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]
N = 100
FORMS = ("ParallelEnv", "AESFlockCentralisedEnv", "AESFlockVectorEnv B=1", "AESFlockVectorEnv B=64",
         "AESFlockRobotVecEnv B=1", "AESFlockRobotVecEnv B=64")
CASES = {"intact": {}, **{f"30% {mode}": {"failure_fraction": 0.3, "failure_step": 1, "failure_mode": mode}
                          for mode in ("vanish", "freeze")}}


def make_step(form: str, failures: dict[str, Any]) -> Callable[[], Any]:
    """A closure that steps one env of ``form`` once (reset with seed 0 first)."""
    from swarm_marl import AESFlockCentralisedEnv, aes_flock_v0
    from swarm_marl.vector import AESFlockRobotVecEnv, AESFlockVectorEnv

    options = {"n_robots": N, "max_cycles": 10**9, **failures}
    action = np.full(3, 0.5, dtype=np.float32)
    if form == "ParallelEnv":
        par = aes_flock_v0.parallel_env(**options)
        par.reset(seed=0)
        return lambda: par.step({agent: action for agent in par.agents})
    if form == "AESFlockCentralisedEnv":
        central = AESFlockCentralisedEnv(**options)
        central.reset(seed=0)
        return lambda: central.step(action)
    batch = int(form.rsplit("=", 1)[1])
    if form.startswith("AESFlockVectorEnv"):
        vector = AESFlockVectorEnv(batch, **options)
        vector.reset(seed=0)
        actions = np.full((batch, 3), 0.5, dtype=np.float32)
        return lambda: vector.step(actions)
    robots = AESFlockRobotVecEnv(batch, **options)
    robots.seed(0)
    robots.reset()
    robot_actions = np.full((batch * N, 3), 0.5, dtype=np.float32)
    return lambda: robots.step(robot_actions)


def alternate(steps: dict[str, Callable[[], Any]], repeats: int, block_s: float) -> dict[str, dict[str, float]]:
    """Median (and min) CPU and wall microseconds per call of each closure, timed in alternating blocks."""
    for step in steps.values():
        for _ in range(20):  # warm: compile, caches
            step()
    first = next(iter(steps.values()))
    calls, start = 0, time.thread_time()
    while time.thread_time() - start < block_s:
        first()
        calls += 1
    cpu: dict[str, list[float]] = {key: [] for key in steps}
    wall: dict[str, list[float]] = {key: [] for key in steps}
    for _ in range(repeats):
        for key, step in steps.items():
            t_cpu, t_wall = time.thread_time(), time.perf_counter()
            for _ in range(calls):
                step()
            cpu[key].append((time.thread_time() - t_cpu) / calls * 1e6)
            wall[key].append((time.perf_counter() - t_wall) / calls * 1e6)
    return {key: {"cpu_us": statistics.median(cpu[key]), "cpu_min_us": min(cpu[key]),
                  "wall_us": statistics.median(wall[key]), "calls_per_block": calls} for key in steps}


def failed_vs_intact_here(repeats: int, block_s: float) -> dict[str, dict[str, dict[str, float]]]:
    """This process's figures: form -> case -> :func:`alternate`'s figures."""
    return {form: alternate({case: make_step(form, failures) for case, failures in CASES.items()}, repeats, block_s)
            for form in FORMS}


def failed_vs_intact(processes: int, repeats: int, block_s: float) -> list[dict[str, Any]]:
    """Failed against intact steps, measured in ``processes`` fresh worker processes of this tree."""
    runs = []
    for process in range(processes):
        done = subprocess.run([sys.executable, str(HERE), "--worker-failed", "--repeats", str(repeats),
                               "--block-seconds", str(block_s)], env={**os.environ, "PYTHONPATH": str(ROOT)},
                              cwd=ROOT, capture_output=True, text=True, check=True)
        runs.append(json.loads(done.stdout.split("RESULT ", 1)[1]))
        print(f"  process {process + 1}/{processes}: " + ", ".join(
            f"{form} {runs[-1][form][case]['cpu_us'] / runs[-1][form]['intact']['cpu_us']:.3f}"
            for form in FORMS for case in CASES if case != "intact"), flush=True)
    rows = []
    for form in FORMS:
        for case in CASES:
            ratios = [run[form][case]["cpu_us"] / run[form]["intact"]["cpu_us"] for run in runs]
            ratio = statistics.median(ratios)
            rows.append({"measurement": "failed vs intact", "form": form, "case": case,
                         **{key: statistics.median(run[form][case][key] for run in runs)
                            for key in ("cpu_us", "cpu_min_us", "wall_us", "calls_per_block")},
                         "ratio": ratio, "ratios": " ".join(f"{r:.3f}" for r in ratios),
                         "target": "<= 1 (intact)" if case != "intact" else "",
                         "met": ("yes" if ratio <= 1.0 else "no") if case != "intact" else ""})
            print(f"  {form:26s} {case:12s} {rows[-1]['cpu_us']:10.1f} us cpu  {ratio:6.3f}x (median of "
                  f"{processes})", flush=True)
    return rows


def worker(repeats: int, block_s: float) -> None:
    """Time the intact step of every form (this process's swarm_marl) and print one JSON line."""
    import swarm_marl

    out = {"package": swarm_marl.__file__}
    for form in FORMS:
        out[form] = alternate({"intact": make_step(form, {})}, repeats, block_s)["intact"]["cpu_us"]
    print("RESULT " + json.dumps(out), flush=True)


def off_vs_baseline(baseline: Path, rounds: int, repeats: int, block_s: float) -> list[dict[str, Any]]:
    """Intact steps of this tree against ``baseline``'s, worker processes alternating."""
    from benchmarks._timing import alternate_trees  # main puts this tree on sys.path first

    samples = alternate_trees(HERE, ["--worker", "--repeats", str(repeats), "--block-seconds", str(block_s)], ROOT,
                              baseline, rounds, FORMS)
    rows = []
    for form in FORMS:
        ratios = [a / b for a, b in zip(samples["this"][form], samples["baseline"][form])]
        ratio = statistics.median(ratios)
        rows.append({"measurement": "failures off vs baseline", "form": form, "case": "intact",
                     "cpu_us": statistics.median(samples["this"][form]),
                     "cpu_min_us": min(samples["this"][form]), "wall_us": "",
                     "baseline_cpu_us": statistics.median(samples["baseline"][form]),
                     "calls_per_block": "", "ratio": ratio, "ratios": " ".join(f"{r:.3f}" for r in ratios),
                     "target": "<= 1.05 (baseline)", "met": "yes" if ratio <= 1.05 else "no"})
    return rows


def machine(argv: list[str]) -> dict[str, str]:
    from benchmarks._timing import cpu_model, git_commit, load_average  # main puts this tree on sys.path first

    return {"command": " ".join(["python", "benchmarks/failure_speed.py", *argv]),
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"), "cpu": cpu_model(),
            "cpu_count": str(os.cpu_count()), "python": platform.python_version(), "numpy": np.__version__,
            "commit": git_commit(ROOT), "load_average_start": load_average()}


def write(rows: list[dict[str, Any]], meta: dict[str, str], out: Path, note: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    fields = ["measurement", "form", "case", "cpu_us", "cpu_min_us", "wall_us", "baseline_cpu_us", "calls_per_block",
              "ratio", "ratios", "target", "met"]
    with open(out / "failure_speed.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)

    def us(value: Any) -> str:
        return f"{value:,.1f}" if isinstance(value, float) else str(value)

    lines = ["# Robot failures: step cost with 30% of the robots failed, and with failures off", "",
             (f"Command: `{meta['command']}` (from the repository root; `benchmarks/failure_speed.py` says "
              "what is timed)."), "", "| machine | |", "|---|---|"]
    lines += [f"| {key} | {value} |" for key, value in meta.items() if key != "command"]
    lines += ["", note, "", ("N = 100; microseconds of thread CPU time per step: the median over a process's rounds, then "
               "over the processes."), "",
              "## Failed vs intact (worker processes, alternating blocks in each)", "",
              ("| env form | case | us/step (cpu) | us/step (wall) | ratio to intact (median of processes) | "
               "ratios per process | target | met |"), "|---|---|---:|---:|---:|---|---|---|"]
    for row in rows:
        if row["measurement"] == "failed vs intact":
            lines.append(f"| {row['form']} | {row['case']} | {us(row['cpu_us'])} | {us(row['wall_us'])} | "
                         f"{row['ratio']:.3f} | {row['ratios']} | {row['target']} | {row['met']} |")
    off = [row for row in rows if row["measurement"] == "failures off vs baseline"]
    if off:
        lines += ["", "## Failures off: this tree vs the baseline tree (worker processes, alternating)", "",
                  ("| env form | this us/step | baseline us/step | ratio (median of rounds) | ratios per round | "
                   "target | met |"), "|---|---:|---:|---:|---|---|---|"]
        for row in off:
            lines.append(f"| {row['form']} | {us(row['cpu_us'])} | {us(row['baseline_cpu_us'])} | {row['ratio']:.3f} | "
                         f"{row['ratios']} | {row['target']} | {row['met']} |")
    (out / "failure_speed.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out / 'failure_speed.csv'} and {out / 'failure_speed.md'}")


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=25, help="alternating rounds of timed blocks (median reported)")
    parser.add_argument("--block-seconds", type=float, default=0.02, help="CPU seconds of one timed block")
    parser.add_argument("--baseline-root", type=Path, default=None,
                        help="a checkout to compare the failure-free steps with (e.g. the main branch's)")
    parser.add_argument("--processes", type=int, default=3, help="worker processes for failed vs intact")
    parser.add_argument("--rounds", type=int, default=3, help="worker runs per side for --baseline-root")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default results/performance)")
    parser.add_argument("--smoke", action="store_true",
                        help="one process, one round, tiny blocks (seconds); needs --out")
    parser.add_argument("--note", default="", help="a line about the machine's state (e.g. what else ran on it)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--worker-failed", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.smoke:
        if args.out is None:
            parser.error("--smoke needs --out DIR (a smoke run must not replace the committed tables)")
        args.repeats, args.block_seconds, args.processes, args.rounds = 1, 0.002, 1, 1
        args.baseline_root = args.baseline_root or ROOT
    out = ROOT / "results" / "performance" if args.out is None else args.out
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    if args.worker:
        worker(args.repeats, args.block_seconds)
        return
    if args.worker_failed:
        print("RESULT " + json.dumps(failed_vs_intact_here(args.repeats, args.block_seconds)), flush=True)
        return
    sys.path.insert(0, str(ROOT))  # for benchmarks._timing (the workers above import no part of this tree)
    from benchmarks._timing import load_average

    meta = machine(argv)
    print("failed vs intact", flush=True)
    rows = failed_vs_intact(args.processes, args.repeats, args.block_seconds)
    if args.baseline_root is not None:
        print(f"failures off: this tree vs {args.baseline_root}", flush=True)
        rows += off_vs_baseline(args.baseline_root.resolve(), args.rounds, args.repeats, args.block_seconds)
    meta["load_average_end"] = load_average()
    write(rows, meta, out, args.note)


if __name__ == "__main__":
    main()
