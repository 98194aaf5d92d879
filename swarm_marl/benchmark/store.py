"""The run store on disk: a run folder's files, how one is written, read back and judged.

* :func:`store_run` (driver only) writes an outcome into a temporary folder, fsyncs it and renames
  it to ``runs/<label>/<train>/seed_<seed>/`` in one step. A run folder therefore exists complete
  or not at all: a kill loses at most the runs in flight.
* :func:`read_run` is the one definition of a finished run: every file of :data:`RUN_FILES` is
  there and reads back whole (the digests ``run.json`` records, the rows its description implies).
  A run folder that fails it is *damaged* (:class:`DamagedRunError`): ``report`` refuses to write
  tables from it, and a sweep moves it aside (:func:`set_aside`, never deleted) and runs it again.
* :func:`find_trained_runs` and :func:`reused_training` let a suite reuse the trained policies of
  another results folder (``Suite.reuse_training_from``): a run whose
  :func:`~swarm_marl.benchmark.plan.training_key` matches one finished there is evaluated on the
  saved policy instead of training again.

The file-layout constants live here, with the code that reads and writes them.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from swarm_marl.algorithms import METADATA_FILE, read_policy_metadata
from swarm_marl.api import EpisodeRecord
from swarm_marl.benchmark.io import fsync_tree, pack_dir, replace_dir, staging_name, unpack_dir
from swarm_marl.benchmark.plan import ReusedTraining, RunSpec, training_key
from swarm_marl.benchmark.rows import (
    CURVE_COLUMNS,
    RAW_COLUMNS,
    RunOutcome,
    compact_traces,
    curve_rows,
    eval_rows,
    trace_arrays,
)

RUN_FILE = "run.json"
EVAL_FILE = "eval.csv"
CURVE_FILE = "curve.csv"
TRACES_FILE = "traces.npz"
POLICY_DIR = "policy"
FAILURES_DIR = "failures"
RUN_FORMAT = 1
#: The files of a finished run folder (``run.json`` written last); see :func:`read_run`.
RUN_FILES = (RUN_FILE, EVAL_FILE, CURVE_FILE, TRACES_FILE, f"{POLICY_DIR}/{METADATA_FILE}")
#: A run folder's name: ``seed_<seed>``. Folders set aside (``seed_<s>.damaged-<time>``) do not match.
RUN_DIR_NAME = re.compile(r"seed_[0-9]+")

#: "finished": :func:`read_run` accepts the folder and its fingerprint is the planned one; "stale":
#: finished under another definition; "damaged": the folder exists but is not a whole finished run;
#: "pending": no folder.
RunStatus = Literal["finished", "pending", "stale", "damaged"]


class DamagedRunError(ValueError):
    """A run folder that exists but does not hold a whole finished run (see :func:`read_run`)."""

    def __init__(self, run_dir: Path, reason: str) -> None:
        super().__init__(f"{run_dir}: {reason}")
        self.run_dir, self.reason = Path(run_dir), reason


def failure_file(root: Path, spec: RunSpec) -> Path:
    """Where the traceback of ``spec``'s last failed attempt is kept (removed when it succeeds)."""
    return root / FAILURES_DIR / f"{spec.label}__{spec.train}__seed_{spec.seed}.txt"


def read_run_file(run_dir: Path) -> dict[str, Any] | None:
    """The run's ``run.json``, or None when it is missing or unreadable (see :func:`read_run` for
    the whole check)."""
    file = run_dir / RUN_FILE
    if not file.is_file():
        return None
    try:
        record = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return record if isinstance(record, dict) else None


def file_digests(run_dir: Path) -> dict[str, str]:
    """sha256 of every file under ``run_dir`` but ``run.json``, by relative POSIX path (what
    ``run.json`` records, so that :func:`read_run` notices a file changed or cut short later)."""
    digests = {}
    for path in sorted(run_dir.rglob("*")):
        relative = path.relative_to(run_dir).as_posix()
        if path.is_file() and relative != RUN_FILE:
            digests[relative] = hashlib.sha256(path.read_bytes()).hexdigest()
    return digests


@dataclass
class FinishedRun:
    """A finished run folder, read back and checked by :func:`read_run`."""

    record: dict[str, Any]
    """Its ``run.json``."""
    eval: pd.DataFrame
    """Its ``eval.csv`` (:data:`RAW_COLUMNS`)."""
    curve: pd.DataFrame
    """Its ``curve.csv`` (:data:`CURVE_COLUMNS`)."""


def _read_csv(run_dir: Path, name: str, columns: Sequence[str]) -> pd.DataFrame:
    try:
        frame = pd.read_csv(run_dir / name)
    except (OSError, ValueError, pd.errors.ParserError) as error:
        raise DamagedRunError(run_dir, f"{name} cannot be read: {str(error).splitlines()[0]}") from None
    if list(frame.columns) != list(columns):
        raise DamagedRunError(run_dir, f"{name} has the columns {list(frame.columns)}, expected {list(columns)}")
    return frame


def _read_eval_rows(run_dir: Path, scenarios: Sequence[str], eval_seeds: Sequence[int]) -> pd.DataFrame:
    """``eval.csv``, checked to hold one complete row per evaluated scenario, evaluation seed and metric."""
    rows = _read_csv(run_dir, EVAL_FILE, RAW_COLUMNS)
    keys = [column for column in RAW_COLUMNS if column != "value"]
    if len(rows) and (rows[keys].isna().any().any() or not pd.api.types.is_numeric_dtype(rows["value"])):
        raise DamagedRunError(run_dir, f"{EVAL_FILE} has incomplete rows")
    names, metric_names = rows["scenario"].astype(str), rows["metric"].astype(str)
    # A scenario's metrics are those of its rows: failure scenarios add recovery_time and n_failed.
    metrics = {s: set(metric_names[names == s]) for s in scenarios}
    expected = {(s, e, eval_seeds[e], m) for s in scenarios for e in range(len(eval_seeds)) for m in metrics[s]}
    found = set(zip(names, rows["episode"], rows["eval_seed"], metric_names, strict=True))
    if found != expected or len(rows) != len(expected) or not all(metrics.values()):
        raise DamagedRunError(
            run_dir,
            f"{EVAL_FILE} holds {len(rows)} rows, not one per evaluated scenario ({len(scenarios)}), "
            f"evaluation seed ({len(eval_seeds)}) and metric",
        )
    return rows


def read_run(run_dir: Path) -> FinishedRun:
    """Read a run folder and check that it holds a whole finished run, or raise.

    ``FileNotFoundError`` when there is no folder (the run is pending); :class:`DamagedRunError`,
    naming the file, when the folder exists but any file of :data:`RUN_FILES` is missing or does not
    read back whole: a file whose digest differs from the one in ``run.json``, ``eval.csv`` without
    exactly one row per evaluated scenario, evaluation seed and metric, ``curve.csv`` without one row
    per training episode, an unreadable ``traces.npz`` or ``policy/policy.json``.
    """
    if not run_dir.is_dir():
        raise FileNotFoundError(f"{run_dir} does not exist")
    missing = [name for name in RUN_FILES if not (run_dir / name).is_file()]
    if missing:
        raise DamagedRunError(run_dir, f"{', '.join(missing)} missing")
    record = read_run_file(run_dir)
    if record is None or not isinstance(record.get("run"), dict) or not isinstance(record.get("fingerprint"), str):
        raise DamagedRunError(run_dir, f"{RUN_FILE} is not a run record")
    recorded = record.get("files")
    if recorded is not None:  # runs stored before the digests were recorded are checked by content only
        present = file_digests(run_dir)  # files added later (a user's notes) are no damage
        changed = sorted(name for name in recorded if recorded[name] != present.get(name))
        if changed:
            raise DamagedRunError(run_dir, f"{', '.join(changed)} differ from what {RUN_FILE} recorded")
    try:
        description = record["run"]
        scenarios = [s["name"] for s in description["scenarios"] if s.get("skip_reason") is None]
        eval_seeds = [int(seed) for seed in description["eval_seeds"]]
        episodes = int(record["training_episodes"])
    except (KeyError, TypeError, ValueError):
        raise DamagedRunError(run_dir, f"{RUN_FILE} lacks its run description") from None

    rows = _read_eval_rows(run_dir, scenarios, eval_seeds)
    curve = _read_csv(run_dir, CURVE_FILE, CURVE_COLUMNS)
    if len(curve) != episodes or curve[["episode", "env_steps", "length"]].isna().any().any():
        raise DamagedRunError(run_dir, f"{CURVE_FILE} holds {len(curve)} complete rows, expected {episodes}")
    try:
        with np.load(run_dir / TRACES_FILE, allow_pickle=False) as traces:
            for key in traces.files:
                traces[key]
    except Exception as error:  # noqa: BLE001 - any failure to read the archive back means damage
        raise DamagedRunError(run_dir, f"{TRACES_FILE} cannot be read: {error}") from None
    try:
        read_policy_metadata(run_dir / POLICY_DIR)
    except (OSError, ValueError) as error:
        raise DamagedRunError(run_dir, str(error)) from None
    return FinishedRun(record=record, eval=rows, curve=curve)


def run_status(root: Path, spec: RunSpec) -> RunStatus:
    """The state of ``spec``'s folder under ``root`` (see :data:`RunStatus`)."""
    try:
        finished = read_run(root / spec.path)
    except FileNotFoundError:
        return "pending"
    except DamagedRunError:
        return "damaged"
    return "finished" if finished.record["fingerprint"] == spec.fingerprint else "stale"


def set_aside(root: Path, spec: RunSpec) -> Path:
    """Rename ``spec``'s (damaged) folder to ``seed_<s>.damaged-<UTC time>`` beside it, keeping
    everything in it, so that the run can be redone; returns the new name."""
    run_dir = root / spec.path
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    target = run_dir.with_name(f"{run_dir.name}.damaged-{stamp}")
    index = 1
    while target.exists():
        index += 1
        target = run_dir.with_name(f"{run_dir.name}.damaged-{stamp}-{index}")
    os.replace(run_dir, target)
    return target


def find_trained_runs(results: Path, sources: Sequence[str], exclude: Path | None = None) -> dict[str, Path]:
    """Finished runs of the results folders ``results/<source>`` by :func:`training_key` (the first
    source listed wins a tie). Folders that do not exist hold nothing; ``exclude`` is skipped."""
    found: dict[str, Path] = {}
    for source in sources:
        folder = results / source
        if exclude is not None and folder.resolve() == exclude.resolve():
            continue
        for file in sorted(folder.glob(f"runs/*/*/*/{RUN_FILE}")):
            if not RUN_DIR_NAME.fullmatch(file.parent.name):
                continue
            try:
                record = read_run(file.parent).record
            except (FileNotFoundError, DamagedRunError):
                continue  # a damaged run lends nothing
            found.setdefault(training_key(record["run"]), file.parent)
    return found


def reused_training(results: Path, run_dir: Path) -> ReusedTraining:
    """The training of the finished run in ``run_dir`` (under ``results``), ready to lend."""
    record = read_run_file(run_dir)
    if record is None:
        raise FileNotFoundError(f"{run_dir} holds no finished run")
    curve = pd.read_csv(run_dir / CURVE_FILE)
    records = tuple(
        EpisodeRecord(
            episode=int(row.episode),
            env_steps=int(row.env_steps),
            episode_return=float(row["return"]),
            mean_force=float(row.mean_force),
            final_polarisation=float(row.final_polarisation),
            length=int(row.length),
            diverged=bool(row.diverged),
        )
        for _, row in curve.iterrows()
    )
    return ReusedTraining(
        source=run_dir.relative_to(results).as_posix(),
        policy_archive=pack_dir(run_dir / POLICY_DIR),
        records=records,
        train_seconds=float(record["train_seconds"]),
        env_steps=int(record["env_steps"]),
        git_commit=str(record.get("git_commit", "unknown")),
        fingerprint=str(record["fingerprint"]),
    )


def write_traces(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    with open(path, "wb") as handle:
        np.savez_compressed(handle, **arrays)  # type: ignore[arg-type]  # numpy stub: allow_pickle


def write_run_file(run_dir: Path, record: Mapping[str, Any]) -> None:
    (run_dir / RUN_FILE).write_text(
        json.dumps(record, indent=2, sort_keys=True, allow_nan=False) + "\n", encoding="utf-8"
    )


def store_run(root: Path, spec: RunSpec, outcome: RunOutcome, provenance: Mapping[str, str]) -> Path:
    """Write a successful outcome as the run's folder, atomically (see the module docstring)."""
    if outcome.error is not None:
        raise ValueError(f"run {spec.run_id} failed; its outcome cannot be stored as finished")
    run_dir = root / spec.path
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = staging_name(run_dir)
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir()
    try:
        eval_rows(spec, outcome, provenance).to_csv(staging / EVAL_FILE, index=False, lineterminator="\n")
        curve_rows(spec, outcome, provenance).to_csv(staging / CURVE_FILE, index=False, lineterminator="\n")
        write_traces(staging / TRACES_FILE, trace_arrays(outcome))
        unpack_dir(outcome.policy_archive, staging / POLICY_DIR)
        steps_per_second = (
            outcome.env_steps / outcome.train_seconds if outcome.train_seconds > 0 and outcome.env_steps > 0 else None
        )
        record = {
            "format": RUN_FORMAT,
            "status": "finished",
            "fingerprint": spec.fingerprint,
            "files": file_digests(staging),
            "run": spec.describe(),
            "skipped_scenarios": {s.name: s.skip_reason for s in spec.scenarios if s.skip_reason is not None},
            "training_episodes": len(outcome.records),
            "env_steps": outcome.env_steps,
            "train_seconds": outcome.train_seconds,
            "eval_seconds": outcome.eval_seconds,
            "env_steps_per_second": steps_per_second,
            "group_size": outcome.group_size,
            "training_reused_from": spec.reuse.describe() if spec.reuse is not None else None,
            "started": outcome.started,
            "finished": outcome.finished,
            "host": outcome.host,
            "python": platform.python_version(),
            **provenance,
        }
        write_run_file(staging, record)
        fsync_tree(staging)
        replace_dir(staging, run_dir)
    except BaseException as error:
        shutil.rmtree(staging, ignore_errors=True)
        if isinstance(error, OSError) and error.errno is not None and error.filename is None:
            error.filename = str(run_dir)  # a failed write (disk full) names no file by itself
        raise
    return run_dir


def compact_run(run_dir: Path) -> bool:
    """Apply the results-size rule (:func:`compact_traces`) to a finished run folder written before
    it; True when the folder changed. Only ``traces.npz`` and its digest in ``run.json`` (where it
    records digests) change, so
    the run stays finished with the same fingerprint and tables. The folder is rewritten in a staging
    copy and renamed into place, like :func:`store_run`: a kill leaves the old or the new folder."""
    run_dir = Path(run_dir)
    record = read_run(run_dir).record
    with np.load(run_dir / TRACES_FILE, allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    compact = compact_traces(arrays)
    if compact.keys() == arrays.keys():
        return False
    staging = staging_name(run_dir)
    if staging.exists():
        shutil.rmtree(staging)
    try:
        shutil.copytree(run_dir, staging)
        write_traces(staging / TRACES_FILE, compact)
        if "files" in record:  # a run stored before the digests were recorded keeps its run.json
            write_run_file(staging, {**record, "files": file_digests(staging)})
        fsync_tree(staging)
        read_run(staging)
        replace_dir(staging, run_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return True
