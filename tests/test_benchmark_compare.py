"""A newcomer's main job: ``swarm-marl bench`` writes the user's folder ``runs/`` (never the
committed ``results/``), and ``swarm-marl compare`` sets its numbers beside the committed ones with a
verdict per row (exact, within the committed interval, outside)."""

from __future__ import annotations

import hashlib
import math
import shutil
from pathlib import Path

import pandas as pd
import pytest

from swarm_marl.benchmark.cli import main
from swarm_marl.benchmark.compare import (
    COMPARE_COLUMNS,
    KEYS,
    compare_folders,
    compare_summaries,
    summary_line,
    verdict,
)

ROOT = Path(__file__).resolve().parents[1]
COMMITTED_QUICK = ROOT / "results" / "quick"


def summary(rows: list[tuple[str, str, float, float, float]]) -> pd.DataFrame:
    """A summary.csv-shaped frame: (algorithm, metric, mean, ci_low, ci_high) per row."""
    return pd.DataFrame(
        [
            {"algorithm": a, "setting": "decentralised", "train": "n16", "scenario": "nominal", "metric": m,
             "mean": mean, "ci_low": low, "ci_high": high}
            for a, m, mean, low, high in rows
        ]
    )


def tree_digest(folder: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            digest.update(path.relative_to(folder).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def test_verdicts_exact_within_outside_and_missing_rows() -> None:
    reference = summary(
        [
            ("fixed_gains", "return", -63.25, -63.25, -63.25),
            ("ddpg", "return", -50.0, -60.0, -40.0),
            ("trpo", "return", -30.0, -35.0, -25.0),
            ("ppo_shared", "time_to_order", math.nan, math.nan, math.nan),
            ("random", "return", -90.0, -95.0, -85.0),
        ]
    )
    mine = summary(
        [
            ("fixed_gains", "return", -63.25, -63.25, -63.25),  # bit-identical: a static policy
            ("ddpg", "return", -44.5, -47.0, -42.0),  # a learner, inside the committed interval
            ("trpo", "return", -20.0, -22.0, -18.0),  # outside it
            ("ppo_shared", "time_to_order", math.nan, math.nan, math.nan),  # never reached, both sides
            ("td3_shared", "return", -10.0, -12.0, -8.0),  # not in the reference
        ]
    )
    comparison = compare_summaries(mine, reference)
    assert tuple(comparison.columns) == COMPARE_COLUMNS
    verdicts = dict(zip(comparison["algorithm"], comparison["verdict"], strict=True))
    assert verdicts == {
        "fixed_gains": "exact",
        "ddpg": "within",
        "trpo": "outside",
        "ppo_shared": "exact",
        "td3_shared": "not in reference",
        "random": "not run here",
    }
    # The user's rows in their order, then what only the reference holds.
    assert list(comparison["algorithm"]) == ["fixed_gains", "ddpg", "trpo", "ppo_shared", "td3_shared", "random"]
    ddpg = comparison[comparison["algorithm"] == "ddpg"].iloc[0]
    assert (ddpg["mean"], ddpg["reference_mean"], ddpg["reference_ci_low"], ddpg["reference_ci_high"]) == (
        -44.5, -50.0, -60.0, -40.0
    )
    assert summary_line(comparison) == (
        "6 rows: 3 exact or within the committed interval (2 exact, 1 within the committed interval, "
        "1 outside, 1 not in reference, 1 not run here)"
    )


def test_verdict_bounds_and_missing_intervals() -> None:
    assert verdict(1.0, 1.0, 2.0, 1.5) == "within"  # bounds belong to the interval
    assert verdict(2.0, 1.0, 2.0, 1.5) == "within"
    assert verdict(2.0000001, 1.0, 2.0, 1.5) == "outside"
    assert verdict(1.5, math.nan, math.nan, 1.4) == "outside"  # one seed: no interval to be inside
    assert verdict(math.nan, 1.0, 2.0, 1.5) == "outside"  # no finite value here, one there
    assert verdict(1.5, math.nan, math.nan, math.nan) == "outside"


def _user_folder(tmp_path: Path) -> Path:
    """A copy of the committed quick summary with one learner moved inside its interval, one
    outside, the static rows untouched."""
    folder = tmp_path / "runs" / "quick"
    folder.mkdir(parents=True)
    shutil.copy(COMMITTED_QUICK / "manifest.json", folder)
    frame = pd.read_csv(COMMITTED_QUICK / "summary.csv")
    inside = (frame["algorithm"] == "ddpg") & (frame["scenario"] == "nominal") & (frame["metric"] == "return")
    outside = (frame["algorithm"] == "trpo") & (frame["scenario"] == "nominal") & (frame["metric"] == "return")
    assert inside.sum() == 1 and outside.sum() == 1
    row = frame[inside].iloc[0]
    assert row["ci_low"] < row["ci_high"]
    frame.loc[inside, "mean"] = row["ci_low"] + 0.25 * (row["ci_high"] - row["ci_low"])
    frame.loc[outside, "mean"] = frame.loc[outside, "ci_high"] + 1.0
    frame.to_csv(folder / "summary.csv", index=False)
    return folder


def test_compare_cli_writes_compare_files_beside_the_committed_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _user_folder(tmp_path)
    assert main(["compare", str(folder), "--reference", str(COMMITTED_QUICK)]) == 0
    out = capsys.readouterr().out
    comparison = pd.read_csv(folder / "compare.csv", keep_default_na=False)
    assert len(comparison) == len(pd.read_csv(COMMITTED_QUICK / "summary.csv"))
    by_key = comparison.set_index(list(KEYS))["verdict"]
    assert by_key[("ddpg", "centralised", "n16", "nominal", "return")] == "within"
    assert by_key[("trpo", "centralised", "n16", "nominal", "return")] == "outside"
    assert by_key[("fixed_gains", "decentralised", "n16", "nominal", "return")] == "exact"
    counts = comparison["verdict"].value_counts()
    assert counts["within"] == 1 and counts["outside"] == 1 and counts["exact"] == len(comparison) - 2
    line = f"{len(comparison)} rows: {len(comparison) - 1} exact or within the committed interval"
    assert line in out and line in (folder / "compare.md").read_text()
    assert "| `trpo` | centralised | n16 | nominal | return |" in (folder / "compare.md").read_text()


def test_compare_defaults_to_the_committed_folder_of_the_suite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _user_folder(tmp_path)
    monkeypatch.chdir(tmp_path)
    # No results/quick under the working folder: a one-line usage error naming it.
    assert main(["compare", "runs/quick"]) == 2
    assert "reference folder results/quick does not exist" in capsys.readouterr().err
    monkeypatch.chdir(ROOT)
    comparison, _, reference = compare_folders(folder)
    assert reference == Path("results/quick") and (comparison["verdict"] == "outside").sum() == 1
    assert main(["compare", str(COMMITTED_QUICK)]) == 2  # the reference compared with itself
    assert main(["compare", str(tmp_path / "nothing")]) == 2


def test_bench_quick_writes_the_users_runs_folder_and_leaves_results_untouched(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    before = tree_digest(COMMITTED_QUICK)
    work = tmp_path / "clone"
    work.mkdir()
    (work / "results").symlink_to(ROOT / "results")  # a clone's committed results, beside its runs/
    monkeypatch.chdir(work)
    # The static references of one seed: the real quick suite, in seconds.
    only = ["--only", "algorithm=constant,fixed_gains", "--only", "seed=0"]
    assert main(["bench", "quick", *only]) == 0
    err = capsys.readouterr().err
    root = Path("runs") / "quick"
    assert (root / "summary.md").is_file() and (root / "plots").is_dir()
    assert sorted(p.parent.parent.name for p in root.glob("runs/*/n16/seed_0")) == ["constant", "fixed_gains"]
    assert f"tables: {root / 'summary.md'}" in err and f"plots:  {root / 'plots'}" in err
    assert "swarm-marl compare runs/quick" in err
    assert tree_digest(COMMITTED_QUICK) == before

    assert main(["compare", "runs/quick"]) == 0
    comparison = pd.read_csv(root / "compare.csv", keep_default_na=False)
    ran = comparison[comparison["algorithm"].isin(["constant", "fixed_gains"])]
    # Static policies do not depend on the training seed: seed 0 alone equals the committed mean.
    assert len(ran) > 0 and set(ran["verdict"]) == {"exact"}
    assert set(comparison.loc[~comparison.index.isin(ran.index), "verdict"]) == {"not run here"}

    # An explicit --results writes there instead (how the committed results are made).
    other = tmp_path / "elsewhere"
    assert main(["bench", "quick", *only, "--results", str(other), "--quiet", "--no-report"]) == 0
    assert len(list((other / "quick").glob("runs/*/n16/seed_0/run.json"))) == 2
    assert tree_digest(COMMITTED_QUICK) == before
