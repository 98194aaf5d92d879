"""One metric of a results folder as a matrix: (algorithm, training condition) x evaluation scenario.

    python benchmarks/scenario_matrix.py results/generalisation                  # final polarisation
    python benchmarks/scenario_matrix.py results/generalisation --metric return --digits 1
    python benchmarks/scenario_matrix.py --smoke --out DIR     # every committed matrix, into DIR/<folder>/

Reads ``summary.csv`` and ``manifest.json`` (what ``swarm-marl bench`` / ``swarm-marl report`` wrote) and prints, and
writes as ``<results>/matrix_<metric>.md``, the mean across seeds with its 95% t-interval and the
number of seeds of every cell; "n/a" where the policy was not evaluated (a centralised policy at
another N). The README's generalisation table comes from this script.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # for benchmarks._options, run from anywhere
from benchmarks._options import add_output_options, parse_output_options

ROOT = Path(__file__).resolve().parent.parent
#: The matrices committed under results/, folder -> {metric: digits}: what ``--smoke`` writes again.
COMMITTED = {
    "generalisation": {"final_polarisation": 3, "return": 0, "final_mean_force_unit": 2},
    "generalisation_v1": dict.fromkeys(("final_polarisation", "return", "final_mean_force_unit"), 3),
    "failures_v1": dict.fromkeys(("final_polarisation", "largest_component_fraction", "recovery_time"), 3),
}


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


def shown(folder: Path) -> str:
    """The folder as the committed tables name it: relative to the repository when it lies inside."""
    try:
        return folder.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return str(folder)


def write_matrix(results: Path, metric: str, digits: int, out: Path) -> str:
    """``out/matrix_<metric>.md`` from ``results``' summary.csv and manifest.json; returns its text."""
    summary = pd.read_csv(results / "summary.csv")
    if metric not in set(summary["metric"]):
        raise SystemExit(f"{metric!r} is not a metric of {results}/summary.csv: {sorted(set(summary['metric']))}")
    suite = json.loads((results / "manifest.json").read_text())["suite"]
    lines = [
        (f"# `{metric}` by evaluation scenario (`python benchmarks/scenario_matrix.py {shown(results)} "
        f"--metric {metric}`)"),
        "",
        "Mean across seeds [95% t-interval] (seeds); n/a: not evaluated there (see summary.md).",
        "",
        *matrix(summary, suite, metric, digits),
        "",
    ]
    text = "\n".join(lines)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"matrix_{metric}.md").write_text(text)
    return text


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="?", type=Path, help="a results folder, e.g. results/generalisation")
    parser.add_argument("--metric", default="final_polarisation", help="a metric of summary.csv")
    parser.add_argument("--digits", type=int, default=3)
    add_output_options(parser, "the results folder; with one, the matrix goes to OUT/<folder name>/",
                       "every matrix committed under results/, into OUT/<folder name>/")
    args = parse_output_options(parser, argv)
    if args.smoke:
        for name, metrics in COMMITTED.items():
            for metric, digits in metrics.items():
                write_matrix(ROOT / "results" / name, metric, digits, args.out / name)
                print(f"wrote {args.out / name / f'matrix_{metric}.md'}")
        return
    if args.results is None:
        parser.error("a results folder is needed (or --smoke)")
    out = args.results if args.out is None else args.out / args.results.name
    print(write_matrix(args.results, args.metric, args.digits, out))


if __name__ == "__main__":
    main()
