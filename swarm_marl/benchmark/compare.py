"""``swarm-marl compare``: a results folder's numbers beside the committed reference results.

Learned policies are not bit-identical across CPUs (floating-point reductions differ), so a user's
rerun of a committed suite is not expected to equal it: static policies reproduce exactly, learners
differ within their spread across seeds. :func:`compare_summaries` therefore sets, per
``summary.csv`` row (algorithm, setting, training condition, scenario, metric), the user's mean
beside the committed mean and its committed t-interval across seeds, and gives each row a verdict
(:data:`VERDICTS`): the same number, inside the committed interval, or outside it. The comparison
is information, not a test: nothing here fails on a difference.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from swarm_marl.benchmark.collect import read_manifest
from swarm_marl.benchmark.io import atomic_write_csv, atomic_write_text
from swarm_marl.benchmark.markdown import table
from swarm_marl.benchmark.scores import GROUP_KEYS

#: The committed results a folder is compared with by default: ``results/<suite name>``.
REFERENCE_ROOT = Path("results")
SUMMARY_FILE = "summary.csv"
COMPARE_CSV = "compare.csv"
COMPARE_MD = "compare.md"
KEYS = (*GROUP_KEYS, "metric")
#: A row's verdict: "exact" (the same mean, NaN counting as equal to NaN), "within" (inside the
#: committed interval, bounds included), "outside", or a row that only one side holds.
VERDICTS = ("exact", "within", "outside", "not in reference", "not run here")
COMPARE_COLUMNS = (*KEYS, "mean", "reference_mean", "reference_ci_low", "reference_ci_high", "verdict")


def default_reference(folder: str | Path) -> Path:
    """``results/<suite name>`` for the suite recorded in ``folder``'s manifest."""
    return REFERENCE_ROOT / str(read_manifest(folder)["suite"]["name"])


def read_summary(folder: Path) -> pd.DataFrame:
    file = folder / SUMMARY_FILE
    if not file.is_file():
        raise FileNotFoundError(f"{file} does not exist: run `swarm-marl report {folder}` to write it")
    return pd.read_csv(file)


def verdict(mean: float, low: float, high: float, reference: float) -> str:
    """The verdict (:data:`VERDICTS`) of a mean against the reference's mean and interval."""
    if mean == reference or (math.isnan(mean) and math.isnan(reference)):
        return "exact"
    if math.isfinite(mean) and math.isfinite(low) and math.isfinite(high) and low <= mean <= high:
        return "within"
    return "outside"


def compare_summaries(mine: pd.DataFrame, reference: pd.DataFrame) -> pd.DataFrame:
    """One row per summary row of either side (:data:`COMPARE_COLUMNS`), in ``mine``'s order, then
    the reference rows ``mine`` lacks."""
    ours = mine[[*KEYS, "mean"]]
    theirs = reference[[*KEYS, "mean", "ci_low", "ci_high"]].rename(
        columns={"mean": "reference_mean", "ci_low": "reference_ci_low", "ci_high": "reference_ci_high"}
    )
    merged = ours.merge(theirs, on=list(KEYS), how="outer", indicator="side", sort=False)
    merged["verdict"] = [
        "not in reference"
        if row.side == "left_only"
        else "not run here"
        if row.side == "right_only"
        else verdict(row.mean, row.reference_ci_low, row.reference_ci_high, row.reference_mean)
        for row in merged.itertuples()
    ]
    order = {key: index for index, key in enumerate(ours[list(KEYS)].itertuples(index=False, name=None))}
    position = [order.get(key, len(order)) for key in merged[list(KEYS)].itertuples(index=False, name=None)]
    merged = merged.assign(_position=position).sort_values("_position", kind="stable")
    return merged[list(COMPARE_COLUMNS)].reset_index(drop=True)


def summary_line(comparison: pd.DataFrame) -> str:
    """How many rows got each verdict, e.g. "240 rows: 150 exact, 80 within ..., 10 outside"."""
    counts = comparison["verdict"].value_counts()
    within = int(counts.get("exact", 0) + counts.get("within", 0))
    parts = [
        f"{int(counts.get('exact', 0))} exact",
        f"{int(counts.get('within', 0))} within the committed interval",
        f"{int(counts.get('outside', 0))} outside",
    ]
    parts += [f"{int(counts[name])} {name}" for name in VERDICTS[3:] if counts.get(name, 0)]
    return f"{len(comparison)} rows: {within} exact or within the committed interval ({', '.join(parts)})"


def _cell(value: float) -> str:
    return "–" if not math.isfinite(value) else f"{value:.6g}"


def compare_markdown(folder: Path, reference: Path, comparison: pd.DataFrame, same_suite: bool) -> str:
    """compare.md: the summary line, then every row with its verdict."""
    lines = [
        f"# `{folder}` beside `{reference}`",
        "",
        summary_line(comparison) + ".",
        "",
        (
            "Mean across seeds here and in the reference, with the reference's t-interval across seeds. "
            "Static policies reproduce exactly; learned ones differ across CPUs, so a learner's mean is "
            "expected inside the committed interval, not equal to it."
        ),
        "",
    ]
    if not same_suite:
        lines += ["The two folders hold different definitions of the suite (e.g. `--set` overrides).", ""]
    rows = [
        [
            *(f"`{row.algorithm}`", row.setting, row.train, row.scenario, row.metric),
            _cell(row.mean),
            f"{_cell(row.reference_mean)} [{_cell(row.reference_ci_low)}, {_cell(row.reference_ci_high)}]",
            row.verdict,
        ]
        for row in comparison.itertuples()
    ]
    header = ["algorithm", "setting", "train", "scenario", "metric", "mean here", "reference [CI]", "verdict"]
    return "\n".join([*lines, table(header, rows), ""])


def compare_folders(folder: str | Path, reference: str | Path | None = None) -> tuple[pd.DataFrame, str, Path]:
    """Compare ``folder``'s ``summary.csv`` with ``reference``'s (default :func:`default_reference`);
    writes ``compare.csv`` and ``compare.md`` into ``folder``. Returns the comparison, the Markdown
    and the reference folder."""
    folder = Path(folder)
    reference = default_reference(folder) if reference is None else Path(reference)
    if not reference.is_dir():
        raise FileNotFoundError(
            f"reference folder {reference} does not exist: pass the committed results to compare with as --reference DIR"
        )
    if folder.resolve() == reference.resolve():
        raise ValueError(f"{folder} is the reference folder itself: compare your own results folder with it")
    comparison = compare_summaries(read_summary(folder), read_summary(reference))
    same_suite = read_manifest(folder).get("suite") == read_manifest(reference).get("suite")
    markdown = compare_markdown(folder, reference, comparison, same_suite)
    atomic_write_csv(folder / COMPARE_CSV, comparison)
    atomic_write_text(folder / COMPARE_MD, markdown)
    return comparison, markdown, reference
