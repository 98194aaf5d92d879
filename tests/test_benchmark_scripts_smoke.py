"""Every script under ``benchmarks/`` runs in its smoke mode and writes what it writes for real.

Each script ``benchmarks/*.py`` runs as ``python <script> --smoke --out <tmp>`` in a fresh process, from an
empty working folder, and must exit 0, write only under ``--out`` (nothing under ``results/``, nothing
in the working folder) and write the files of its entry in :data:`CHECKS`, whose content is checked:
the CSVs' columns and rows, the Markdown tables' headers, and for the scripts that tabulate a
committed results folder, the committed tables themselves, byte for byte. A script without an entry
fails, so a new script cannot skip the smoke run. The figures of a smoke run mean nothing (tiny
budgets on a shared machine); only that every code path runs and writes its tables is checked.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCHMARKS = ROOT / "benchmarks"
RESULTS = ROOT / "results"
#: The scripts; ``_*.py`` are modules they share (``_options.py``: ``--out`` and ``--smoke``; ``_timing.py``: machine facts, baseline workers), not scripts.
SCRIPTS = sorted(path.name for path in BENCHMARKS.glob("*.py") if not path.name.startswith("_"))


def table(path: Path, columns: set[str], rows: int | None = None) -> pd.DataFrame:
    """The CSV at ``path``: it has at least ``columns``, and ``rows`` rows (or at least one)."""
    assert path.is_file(), f"{path.name} was not written"
    frame = pd.read_csv(path)
    assert columns <= set(frame.columns), f"{path.name} lacks {sorted(columns - set(frame.columns))}"
    if rows is None:
        assert len(frame) > 0, f"{path.name} has no rows"
    else:
        assert len(frame) == rows, f"{path.name} has {len(frame)} rows, expected {rows}"
    return frame


def markdown(path: Path, *headers: str) -> str:
    """The Markdown file at ``path``: a title, and every one of ``headers`` as a line followed by a table rule."""
    assert path.is_file(), f"{path.name} was not written"
    text = path.read_text()
    lines = text.splitlines()
    assert lines[0].startswith("# "), f"{path.name} has no title"
    for header in headers:
        starts = [i for i, line in enumerate(lines) if line.startswith(header)]
        assert starts, f"{path.name} has no table {header!r}"
        assert all(lines[i + 1].startswith("|-") for i in starts), f"{path.name}: {header!r} is not a table header"
    return text


def same_as_committed(written: Path, committed: Path) -> None:
    assert written.is_file(), f"{written} was not written"
    assert written.read_bytes() == committed.read_bytes(), f"{written.name} differs from the committed {committed}"


# ----------------------------------------------------------------------------- one check per script
def batched_curves(out: Path, stdout: str) -> None:
    curves = table(out / "batched_curves.csv", {"episode", "return", "final_polarisation", "mean_force", "seed", "learner"})
    batched = curves[curves["learner"] == "ddpg_batched"]
    assert sorted(set(zip(batched["seed"], batched["episode"]))) == [(s, e) for s in (0, 1) for e in range(3)]
    assert set(curves.loc[curves["learner"] != "ddpg_batched", "episode"]) == {0, 1, 2}  # the SB3 curves, cut
    markdown(out / "batched_curves.md", "| metric | batched values inside the SB3 seed band |",
             "| episodes | SB3 mean |")


def compact_results(out: Path, stdout: str) -> None:
    counts = table(out / "compact_results.csv", {"folder", "dry_run", "changed", "unchanged", "damaged"}, rows=2)
    copy = Path(counts["folder"].iloc[0])
    assert copy.parent == out and (RESULTS / copy.name / "manifest.json").is_file()  # a committed folder's copy
    runs = len(list(copy.glob("runs/*/*/seed_*/run.json")))
    assert runs > 0
    assert counts["dry_run"].tolist() == [True, False]
    assert (counts["changed"] + counts["unchanged"]).tolist() == [runs, runs]
    assert counts["damaged"].tolist() == [0, 0]


def ddpg_profile(out: Path, stdout: str) -> None:
    rows = table(out / "ddpg_profile.csv",
                 {"component", "cpu_us_per_env_step", "wall_us_per_env_step", "share_of_cpu", "calls"}).set_index("component")
    parts = ["env", "update: replay sample", "update: backward", "update: optimizer step", "update (total)",
             "action selection", "whole learning phase"]
    assert (rows.loc[parts, "calls"] > 0).all(), rows["calls"]  # every wrapped method was timed
    markdown(out / "ddpg_profile.md", "| component | CPU us / env step |")


def failure_speed(out: Path, stdout: str) -> None:
    rows = table(out / "failure_speed.csv", {"measurement", "form", "case", "cpu_us", "wall_us", "ratio", "target", "met"})
    committed = pd.read_csv(RESULTS / "performance" / "failure_speed.csv")
    pairs = set(zip(committed["measurement"], committed["form"]))
    assert pairs <= set(zip(rows["measurement"], rows["form"])), "the smoke run leaves out rows of the committed table"
    markdown(out / "failure_speed.md", "| env form | case | us/step (cpu) |")


def failures_table(out: Path, stdout: str) -> None:
    same_as_committed(out / "failures_v1" / "failures.md", RESULTS / "failures_v1" / "failures.md")


def gpu_speed(out: Path, stdout: str) -> None:
    import torch

    stem = "gpu_speed" if torch.cuda.is_available() else "gpu_speed_cpu_validation"
    if stem != "gpu_speed":
        assert "no CUDA device" in stdout and not (out / "gpu_speed.csv").exists()  # no GPU figure without a GPU
    rows = table(out / f"{stem}.csv", {"variant", "batch", "n_robots", "ms_per_step", "robot_steps_per_s", "device"},
                 rows=3)
    assert rows["batch"].tolist() == [1, 64, 1024] and (rows["robot_steps_per_s"] > 0).all()
    markdown(out / f"{stem}.md", "| variant | B | ms/step | robot-steps/s |")


def paper_claims(out: Path, stdout: str) -> None:
    for suite in ("paper", "paper_v1"):
        for name in ("claims.md", "claims_per_seed.csv"):
            same_as_committed(out / suite / name, RESULTS / suite / name)


def sb3_onpolicy_profile(out: Path, stdout: str) -> None:
    parts = table(out / "sb3_onpolicy_profile.csv", {"learner", "path", "repeat", "part", "cpu_s", "wall_s",
                                                     "cpu_ms_per_step"})
    assert set(zip(parts["learner"], parts["path"])) == {(l, p) for l in ("trpo", "ppo_shared")
                                                          for p in ("previous", "vector")}
    totals = parts[parts["part"] == "total"]
    assert len(totals) == 4 and (totals["cpu_s"] > 0).all()
    assert {"update: conjugate gradient", "update: value fit", "update: minibatch sampling"} <= set(parts["part"])
    markdown(out / "sb3_onpolicy_profile.md", "| learner | part | previous (ms/step) |",
             "| learner | now (ms/step) |")


#: Committed matrices that lag their folder's summary.csv: written before the trpo and ppo_shared
#: rows were added there, so a run today writes those rows too; every committed line must remain.
STALE_MATRICES = {"failures_v1"}


def scenario_matrix(out: Path, stdout: str) -> None:
    committed = sorted(RESULTS.glob("*/matrix_*.md"))
    assert committed
    for path in committed:
        written = out / path.parent.name / path.name
        if path.parent.name not in STALE_MATRICES:
            same_as_committed(written, path)
            continue
        lines, old = written.read_text().splitlines(), path.read_text().splitlines()
        assert [line for line in lines if line in set(old)] == old, f"{written} lost committed lines"


def seed_group_bench(out: Path, stdout: str) -> None:
    runs = table(out / "seed_group_bench.csv",
                 {"learner", "seeds", "repeat", "wall_seconds", "group_size", "train_seconds", "eval_seconds"}, rows=4)
    groups = dict(zip(zip(runs["learner"], runs["seeds"]), runs["group_size"]))
    assert groups == {("ddpg", 1): 1, ("ddpg", 2): 1, ("ddpg_batched", 1): 1, ("ddpg_batched", 2): 2}
    markdown(out / "seed_group_bench.md", "| learner | 1 seed (s) | 2 seeds (s) |")


def speed(out: Path, stdout: str) -> None:
    rows = table(out / "speed.csv", {"section", "case", "n_robots", "batch", "us_per_call", "robot_steps_per_s", "note"})
    sections = set(pd.read_csv(RESULTS / "performance" / "speed.csv")["section"])
    assert sections <= set(rows["section"]), f"the smoke run leaves out {sorted(sections - set(rows['section']))}"
    markdown(out / "speed.md", "| target | measured | met |", "| section | case | N | B |")


def training_speed(out: Path, stdout: str) -> None:
    for learner in ("ddpg", "trpo", "ppo_shared", "td3_shared"):  # the learners' table (printed only)
        assert f"| {learner} | " in stdout
    assert "'case': 'training ddpg (centralised) env steps/s'" in stdout  # the rows benchmarks/speed.py takes
    columns = {"learner", "implementation", "group_size", "group_ms_per_step_wall", "seed_steps_per_s_wall"}
    table(out / "training_speed_raw.csv", columns, rows=6)
    kept = table(out / "training_speed.csv", columns | {"per_seed_speedup_vs_sb3", "wall_vs_one_seed"}, rows=6)
    assert set(zip(kept["learner"], kept["group_size"])) == {
        ("ddpg", 1), ("ddpg_batched", 1), ("ddpg_batched", 2),
        ("td3_shared", 1), ("td3_shared_batched", 1), ("td3_shared_batched", 2)}
    markdown(out / "training_speed.md", "| seeds S | gather + bmm", "| learner | implementation | seeds S |")


def v1_landscape(out: Path, stdout: str) -> None:
    columns = {"k", "beta", "alpha", "mean_return", "ordered_fraction", "diverged_fraction", "git_commit"}
    cells = table(out / "landscape.csv", columns, rows=9)
    assert sorted(set(cells["beta"])) == [0.0, 50.0, 100.0] and sorted(set(cells["alpha"])) == [0.0, 1.0, 2.0]
    references = table(out / "references.csv", columns | {"name"}, rows=2)
    assert references["name"].tolist() == ["springs_off", "box_centre"]
    meta = json.loads((out / "meta.json").read_text())
    assert meta["grid"]["points_per_axis"] == 3 and meta["episodes"] == 2 * (9 + 2)
    assert (out / "landscape.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


#: Every script of benchmarks/ and the check of what its smoke run wrote.
CHECKS: dict[str, Callable[[Path, str], None]] = {
    "batched_curves.py": batched_curves,
    "compact_results.py": compact_results,
    "ddpg_profile.py": ddpg_profile,
    "failure_speed.py": failure_speed,
    "failures_table.py": failures_table,
    "gpu_speed.py": gpu_speed,
    "paper_claims.py": paper_claims,
    "sb3_onpolicy_profile.py": sb3_onpolicy_profile,
    "scenario_matrix.py": scenario_matrix,
    "seed_group_bench.py": seed_group_bench,
    "speed.py": speed,
    "training_speed.py": training_speed,
    "v1_landscape.py": v1_landscape,
}


def test_every_benchmark_script_has_a_smoke_check() -> None:
    assert set(SCRIPTS) == set(CHECKS), (
        f"benchmarks/ scripts without a smoke check: {sorted(set(SCRIPTS) - set(CHECKS))}; "
        f"checks of scripts that are gone: {sorted(set(CHECKS) - set(SCRIPTS))}"
    )


def _files(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("script", SCRIPTS)
def test_benchmark_script_smoke_run(script: str, tmp_path: Path) -> None:
    check = CHECKS.get(script)
    if check is None:
        pytest.fail(f"benchmarks/{script} has no entry in CHECKS: give it --smoke --out DIR and a check here")
    out, cwd = tmp_path / "out", tmp_path / "cwd"
    cwd.mkdir()
    committed = _files(RESULTS)
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT),
                                                                                       os.environ.get("PYTHONPATH")]))}
    done = subprocess.run([sys.executable, str(BENCHMARKS / script), "--smoke", "--out", str(out)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, f"{script} --smoke exited {done.returncode}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    assert _files(RESULTS) == committed, f"{script} --smoke wrote under results/"
    assert not any(cwd.iterdir()), f"{script} --smoke wrote into its working folder: {sorted(cwd.iterdir())}"
    check(out, done.stdout)


@pytest.mark.parametrize("suite", sorted((BENCHMARKS / "suites").glob("*.toml")), ids=lambda path: path.name)
def test_every_suite_under_benchmarks_plans_its_runs(suite: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    from swarm_marl.benchmark.cli import main

    assert main(["bench", str(suite), "--dry-run", "--results", str(tmp_path)]) == 0
    planned = capsys.readouterr().out.splitlines()
    assert planned and all(line.startswith("pending ") for line in planned), planned
    assert not any(tmp_path.iterdir())  # a dry run writes nothing
