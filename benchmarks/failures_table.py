"""The robot-failure table of a results folder of the `failures_v1` suite.

    swarm-marl bench failures_v1 --jobs 2          # evaluation only: reuses results/paper_v1's policies
    python benchmarks/failures_table.py            # reads results/failures_v1/, writes failures.md there
    python benchmarks/failures_table.py --smoke --out DIR   # the same, written to DIR/failures_v1/

Reads ``raw.csv`` and ``manifest.json`` (what ``swarm-marl bench`` / ``swarm-marl report`` wrote) and
writes ``failures.md``: one table, a row per failure mode and algorithm, and for the nominal swarm
and each failure fraction

* **psi**: final polarisation of the active robots, mean over seeds of each seed's mean over its
  held-out episodes;
* **recovered**: of all held-out episodes (seeds x episodes), how many recover, that is have
  ``recovery_time`` >= 0 (0: psi never dropped below 95% of its value at the failure step), with
  the median recovery time in steps of those that do. A mean of ``recovery_time`` would average the
  -1 of "never" into step counts, so the summary tables' mean is not the number to read;
* **comp.**: the survivors' largest connected component as a fraction of them (mean as for psi).

The README's failures table comes from this script.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # for benchmarks._options, run from anywhere
from benchmarks._options import add_output_options, parse_output_options

ROOT = Path(__file__).resolve().parent.parent


def seed_mean(raw: pd.DataFrame, label: str, scenario: str, metric: str) -> float:
    rows = raw[(raw["algorithm"] == label) & (raw["scenario"] == scenario) & (raw["metric"] == metric)]
    return float(rows.groupby("seed")["value"].mean().mean()) if len(rows) else float("nan")


def recovered(raw: pd.DataFrame, label: str, scenario: str) -> str:
    """'k/n (median s)': episodes whose recovery_time is >= 0, and their median recovery time."""
    times = raw[(raw["algorithm"] == label) & (raw["scenario"] == scenario) & (raw["metric"] == "recovery_time")]
    values = times["value"].to_numpy(float)
    if not values.size:
        return "n/a"
    good = values[values >= 0]
    median = f" ({np.median(good):.0f})" if good.size else ""
    return f"{good.size}/{values.size}{median}"


def failure_scenarios(suite: dict) -> dict[str, list[tuple[float, str]]]:
    """Mode -> [(fraction, scenario name)] in the suite's order."""
    modes: dict[str, list[tuple[float, str]]] = {}
    for scenario in suite["scenarios"]:
        env = scenario.get("env", {})
        if env.get("failure_fraction", 0) > 0:
            modes.setdefault(env.get("failure_mode", "vanish"), []).append((env["failure_fraction"], scenario["name"]))
    return modes


def failure_table(raw: pd.DataFrame, labels: list[str], modes: dict[str, list[tuple[float, str]]]) -> list[str]:
    """One row per (mode, algorithm); the columns of each failure fraction side by side."""
    fractions = [fraction for fraction, _ in next(iter(modes.values()))]
    if any([fraction for fraction, _ in scenarios] != fractions for scenarios in modes.values()):
        raise ValueError(f"every failure mode needs the same fractions: {modes}")
    header = ["algorithm", "mode", "nominal psi"]
    for fraction in fractions:
        header += [f"{fraction:.0%}: psi", "recovered (median steps)", "comp."]
    lines = ["| " + " | ".join(header) + " |", "|---|---|" + "---:|" * (len(header) - 2)]
    for mode, scenarios in modes.items():
        for label in labels:
            cells = [label, mode, f"{seed_mean(raw, label, 'nominal', 'final_polarisation'):.3f}"]
            for _, name in scenarios:
                cells += [
                    f"{seed_mean(raw, label, name, 'final_polarisation'):.3f}",
                    recovered(raw, label, name),
                    f"{seed_mean(raw, label, name, 'largest_component_fraction'):.3f}",
                ]
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="?", type=Path, default=ROOT / "results" / "failures_v1")
    add_output_options(parser, "the results folder; with one, failures.md goes to OUT/<folder name>/",
                       "the table of the results folder, into OUT/<folder name>/")
    args = parse_output_options(parser, argv)
    out = args.results if args.out is None else args.out / args.results.name
    suite = json.loads((args.results / "manifest.json").read_text())["suite"]
    raw = pd.read_csv(args.results / "raw.csv")
    present = set(raw["algorithm"])
    labels = [entry["label"] for entry in suite["algorithms"] if entry["label"] in present]
    seeds = raw.groupby("algorithm")["seed"].nunique()
    episodes = raw.groupby(["algorithm", "seed"])["episode"].nunique().groupby("algorithm").min()
    step = next(
        (s["env"]["failure_step"] for s in suite["scenarios"] if s.get("env", {}).get("failure_fraction", 0) > 0), None
    )
    lines = [
        f"# Robot failures on `{args.results.name}` (`python benchmarks/failures_table.py`)",
        "",
        (f"Robots fail at step {step} of {suite['env'].get('max_cycles', 1000)}; "
         "definitions in the docstring of `benchmarks/failures_table.py`. "
         + ", ".join(f"{label}: {seeds[label]} seeds x {episodes[label]} episodes" for label in labels) + "."),
        "",
    ]
    lines += [*failure_table(raw, labels, failure_scenarios(suite)), ""]
    text = "\n".join(lines)
    out.mkdir(parents=True, exist_ok=True)
    (out / "failures.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
