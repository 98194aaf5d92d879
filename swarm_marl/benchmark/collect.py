"""A results folder read back: its manifest and suite, and every finished run of a plan as tables.

Every run folder is read and checked first (:func:`swarm_marl.benchmark.store.read_run`): if any is
damaged, :class:`DamagedRunsError` names them all and the caller (:func:`swarm_marl.benchmark.report.build_report`)
writes nothing. What comes back (:class:`Collected`) is in memory: the raw evaluation rows
(:data:`~swarm_marl.benchmark.rows.RAW_COLUMNS`), the learning curves
(:data:`~swarm_marl.benchmark.rows.CURVE_COLUMNS`), one runtime row per run (:data:`RUNTIME_COLUMNS`),
and which runs are pending or failed.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from swarm_marl.benchmark.plan import RunSpec
from swarm_marl.benchmark.rows import CURVE_COLUMNS, RAW_COLUMNS
from swarm_marl.benchmark.store import DamagedRunError, failure_file, read_run
from swarm_marl.benchmark.suites import Suite, suite_from_mapping

RUNTIME_COLUMNS = [
    "suite",
    "algorithm",
    "setting",
    "train",
    "seed",
    "env_steps",
    "training_episodes",
    "train_seconds",
    "eval_seconds",
    "env_steps_per_second",
    "group_size",
    "host",
    "started",
    "finished",
    "package_version",
    "git_commit",
    "training_reused_from",
]
MANIFEST_FILE = "manifest.json"


def read_manifest(root: str | Path) -> dict[str, Any]:
    """The ``manifest.json`` of a results folder (see :mod:`swarm_marl.benchmark.sweep`)."""
    file = Path(root) / MANIFEST_FILE
    if not file.is_file():
        raise FileNotFoundError(f"{file} does not exist: {root} holds no swarm-marl results")
    return json.loads(file.read_text(encoding="utf-8"))


def suite_of(root: str | Path) -> Suite:
    """The suite recorded in a results folder's manifest."""
    return suite_from_mapping(read_manifest(root)["suite"], f"{Path(root) / MANIFEST_FILE}")


@dataclass
class Collected:
    """The finished runs of a results folder, read back."""

    finished: list[tuple[RunSpec, dict[str, Any]]] = field(default_factory=list)
    pending: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    """Pending runs whose last attempt failed (traceback in ``failures/``)."""
    raw: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=list(RAW_COLUMNS)))
    curves: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=list(CURVE_COLUMNS)))
    runtime: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=RUNTIME_COLUMNS))


class DamagedRunsError(RuntimeError):
    """Run folders of a results folder that exist but are not whole finished runs: the report
    writes nothing from them (``swarm-marl bench`` moves them aside and runs them again)."""

    def __init__(self, root: Path, damaged: Sequence[DamagedRunError]) -> None:
        self.damaged = list(damaged)
        names = "; ".join(f"{error.run_dir.relative_to(root)}: {error.reason}" for error in self.damaged)
        super().__init__(
            f"{len(self.damaged)} damaged run folder(s) in {root}, nothing written: {names} "
            "(rerun swarm-marl bench to set them aside and redo them)"
        )


def collect(root: Path, plan: Sequence[RunSpec]) -> Collected:
    """Read every finished run of ``plan`` (same fingerprint) under ``root``; raise
    :class:`DamagedRunsError` naming every damaged run folder of the plan."""
    collected = Collected()
    raws, curves, runtimes = [], [], []
    damaged: list[DamagedRunError] = []
    for spec in plan:
        try:
            run = read_run(root / spec.path)
        except FileNotFoundError:
            run = None
        except DamagedRunError as error:
            damaged.append(error)
            continue
        if run is None or run.record["fingerprint"] != spec.fingerprint:
            collected.pending.append(spec.run_id)
            if failure_file(root, spec).is_file():
                collected.failed.append(spec.run_id)
            continue
        record = run.record
        collected.finished.append((spec, record))
        raws.append(run.eval)
        if not run.curve.empty:
            curves.append(run.curve)
        runtimes.append(
            {
                "suite": spec.suite,
                "algorithm": spec.label,
                "setting": spec.setting,
                "train": spec.train,
                "seed": spec.seed,
                **{key: record.get(key) for key in RUNTIME_COLUMNS[5:-1]},
                "group_size": record.get("group_size") or 1,  # runs stored before seed groups: 1
                # the source run's folder, when the policy was trained in another results folder
                "training_reused_from": (record.get("training_reused_from") or {}).get("run", ""),
            }
        )
    if damaged:
        raise DamagedRunsError(root, damaged)
    if raws:
        collected.raw = pd.concat(raws, ignore_index=True)[list(RAW_COLUMNS)]
    if curves:
        collected.curves = pd.concat(curves, ignore_index=True)[list(CURVE_COLUMNS)]
    if runtimes:
        collected.runtime = pd.DataFrame(runtimes, columns=RUNTIME_COLUMNS)
    return collected
