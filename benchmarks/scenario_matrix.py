"""One metric of a results folder as a matrix: (algorithm, training condition) x evaluation scenario.

    python benchmarks/scenario_matrix.py results/generalisation                  # final polarisation
    python benchmarks/scenario_matrix.py results/generalisation --metric return --digits 1

Reads ``summary.csv`` and ``manifest.json`` (what ``swarm-marl bench`` / ``swarm-marl report`` wrote) and prints, and
writes as ``<results>/matrix_<metric>.md``, the mean across seeds with its 95% t-interval and the
number of seeds of every cell; "n/a" where the policy was not evaluated (a centralised policy at
another N). The README's generalisation table comes from this script.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd


def matrix(summary: pd.DataFrame, suite: dict, metric: str, digits: int) -> list[str]:
    """Rows in the suite's order of algorithms and training conditions, columns in its scenario order."""
    part = summary[summary["metric"] == metric].set_index(["algorithm", "train", "scenario"])
    scenarios = [scenario["name"] for scenario in suite["scenarios"]]
    lines = [
        "| algorithm | setting | trained in | " + " | ".join(scenarios) + " |",
        "|---|---|---|" + "---|" * len(scenarios),
    ]
    for condition in suite["train"]:
        for entry in suite["algorithms"]:
            label, train = entry["label"], condition["name"]
            cells, setting = [], None
            for scenario in scenarios:
                if (label, train, scenario) not in part.index:
                    cells.append("n/a")
                    continue
                row = part.loc[(label, train, scenario)]
                setting = row["setting"]
                text = f"{row['mean']:.{digits}f}"
                if row["n_seeds"] >= 2 and pd.notna(row["ci_low"]):
                    text += f" [{row['ci_low']:.{digits}f}, {row['ci_high']:.{digits}f}]"
                cells.append(f"{text} ({int(row['n_seeds'])})")
            if setting is not None:
                lines.append(f"| {label} | {setting} | {train} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="a results folder, e.g. results/generalisation")
    parser.add_argument("--metric", default="final_polarisation", help="a metric of summary.csv")
    parser.add_argument("--digits", type=int, default=3)
    args = parser.parse_args()
    summary = pd.read_csv(args.results / "summary.csv")
    if args.metric not in set(summary["metric"]):
        raise SystemExit(f"{args.metric!r} is not a metric of {args.results}/summary.csv: {sorted(set(summary['metric']))}")
    suite = json.loads((args.results / "manifest.json").read_text())["suite"]
    lines = [
        (f"# `{args.metric}` by evaluation scenario (`python benchmarks/scenario_matrix.py {args.results} "
        f"--metric {args.metric}`)"),
        "",
        "Mean across seeds [95% t-interval] (seeds); n/a: not evaluated there (see summary.md).",
        "",
        *matrix(summary, suite, args.metric, args.digits),
        "",
    ]
    text = "\n".join(lines)
    (args.results / f"matrix_{args.metric}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
