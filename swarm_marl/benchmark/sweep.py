"""Resumable sweeps: run what has not finished, store each run as it arrives, rebuild the report.

Layout of ``<results>/<suite>/`` (``<results>`` is ``runs`` by default, the user's folder; the
committed reference results are ``results``)::

    manifest.json        the suite (as a mapping), train and evaluation seeds, every run's id and
                         fingerprint, and every invocation: exact command, executor, jobs, commit
    runs/<algorithm>/<train>/seed_<s>/
        run.json         written last inside the folder, with the digests of the other files
        eval.csv         raw per-episode rows of this run
        curve.csv        learning curve of this run
        traces.npz       polarisation and force over time at evaluation (means over the
                         episodes); swarm snapshots of the first episode
        policy/          the saved policy (reload with swarm_marl.algorithms.load_policy)
    failures/<run>.txt   traceback of a run that failed (removed when it later succeeds)
    raw.csv, learning_curves.csv, runtime.csv, summary.csv, summary.md, marl_eval.json, plots/
                         rebuilt from the finished run folders (see swarm_marl.benchmark.report)

A suite with ``reuse_training_from`` takes the trained policy (and learning curve and training
time) of a run finished in another results folder under the same root whose training is defined
identically (:func:`swarm_marl.benchmark.plan.training_key`); only the evaluation runs again.

A run is skipped when its folder holds a whole finished run (:func:`swarm_marl.benchmark.store.read_run`)
with the same fingerprint (a hash of everything that determines its results); ``force`` reruns it.
A finished run whose fingerprint differs (the suite was edited) stops the sweep with an error rather
than mixing two definitions. A damaged run folder (a file missing, cut short or changed) is renamed
to ``seed_<s>.damaged-<time>/`` beside it, never deleted, and the run is done again.

``seeds``, ``only`` and ``max_runs`` choose what executes in one invocation; the folder's suite
keeps every seed it has held (the manifest's ``train_seeds``), so the tables always cover every
finished run of the folder: ``seeds=[8]`` on a folder with seeds 0-7 adds seed 8 to them.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import shlex
import socket
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm_marl.benchmark.executors import Executor, run_all
from swarm_marl.benchmark.io import SweepLock, atomic_write_json, atomic_write_text, remove_stale_temporaries, utc_now
from swarm_marl.benchmark.plan import RunSpec, plan_runs, select_runs
from swarm_marl.benchmark.progress import SweepProgress
from swarm_marl.benchmark.report import MANIFEST_FILE, build_report
from swarm_marl.benchmark.rows import RunOutcome, provenance_now
from swarm_marl.benchmark.store import (
    FAILURES_DIR,
    failure_file,
    find_trained_runs,
    reused_training,
    run_status,
    set_aside,
    store_run,
)
from swarm_marl.benchmark.suites import Suite, check_folder_name


@dataclass
class SweepResult:
    """What one invocation of :func:`run_sweep` did."""

    root: Path
    planned: int
    selected: int
    skipped: int
    executed: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)


def write_manifest(root: Path, suite: Suite, plan: Sequence[RunSpec], invocation: Mapping[str, Any]) -> None:
    """Record the suite and this invocation (appended to the earlier ones) atomically."""
    previous: list[Any] = []
    file = root / MANIFEST_FILE
    if file.is_file():
        previous = [
            item
            for item in json.loads(file.read_text(encoding="utf-8")).get("invocations", [])
            if item.get("id") != invocation.get("id")
        ]
    manifest = {
        "format": 1,
        "suite": suite.to_mapping(),
        "train_seeds": list(suite.seeds),
        "eval_seeds": list(suite.eval_seeds),
        "runs": [{"id": spec.run_id, "fingerprint": spec.fingerprint, "path": str(spec.path)} for spec in plan],
        "invocations": [*previous, dict(invocation)],
    }
    atomic_write_json(file, manifest)


def results_folder(results: str | Path, suite: Suite, name: str | None = None) -> Path:
    """``<results>/<name or suite.name>``, the name checked to be one folder (never ``..``)."""
    return Path(results) / check_folder_name(name if name is not None else suite.name, "results folder name (--name)")


def folder_suite(root: Path, suite: Suite, seeds: Sequence[int] | None = None) -> Suite:
    """``suite`` with every training seed the folder ``root`` has held (its manifest's
    ``train_seeds``) and ``seeds`` added after its own, so that the folder's tables keep covering
    every run it holds whichever seeds one invocation selects."""
    recorded: list[int] = []
    file = root / MANIFEST_FILE
    if file.is_file():
        try:
            recorded = [int(seed) for seed in json.loads(file.read_text(encoding="utf-8")).get("train_seeds", [])]
        except (ValueError, TypeError, AttributeError) as error:
            raise ValueError(f"{file} cannot be read: {error}") from None
    merged = list(dict.fromkeys([*suite.seeds, *recorded, *(seeds or ())]))
    return suite if merged == list(suite.seeds) else dataclasses.replace(suite, seeds=tuple(merged))


def selected_runs(
    plan: Sequence[RunSpec], only: Mapping[str, Sequence[str]] | None, seeds: Sequence[int] | None
) -> list[RunSpec]:
    """The runs of ``plan`` that ``only`` (see :func:`select_runs`) and ``seeds`` both select."""
    selected = select_runs(plan, only or {})
    if seeds is not None:
        wanted = {int(seed) for seed in seeds}
        selected = [spec for spec in selected if spec.seed in wanted]
    return selected


def run_sweep(
    suite: Suite,
    results: str | Path = "runs",
    *,
    name: str | None = None,
    jobs: int = 1,
    executor: Executor = "local",
    ray_address: str | None = None,
    force: bool = False,
    only: Mapping[str, Sequence[str]] | None = None,
    seeds: Sequence[int] | None = None,
    max_runs: int | None = None,
    group_seeds: bool = True,
    quiet: bool = False,
    report: bool = True,
    command: Sequence[str] | None = None,
    trust_code: bool = False,
) -> SweepResult:
    """Run the unfinished runs of ``suite`` into ``<results>/<name or suite.name>/``, then rebuild
    the report from every finished run of the folder.

    ``seeds`` (training seeds, added to the suite's where it lacks them), ``only`` and ``max_runs``
    limit what executes in this invocation (for finishing a long suite in pieces, or adding seeds);
    the report always covers every finished run of the folder (see the module docstring).
    ``group_seeds``: the runs to do that differ only by seed train in one ``train_seeds`` call
    where the algorithm has one (:mod:`swarm_marl.benchmark.groups`; ``max_runs`` applies first,
    counting a group of S as S runs). ``trust_code``: a policy lent by ``reuse_training_from`` may
    name any code (``bench --trust-code``); otherwise only what :func:`evaluate_saved` trusts.
    """
    root = results_folder(results, suite, name)
    if max_runs is not None and (isinstance(max_runs, bool) or not isinstance(max_runs, int) or max_runs < 0):
        raise ValueError(f"max_runs={max_runs!r} is invalid: expected an integer >= 0")
    with SweepLock(root):
        suite = folder_suite(root, suite, seeds)
        plan = plan_runs(suite)
        remove_stale_temporaries(root, ["plots", FAILURES_DIR, *sorted({str(spec.path.parent) for spec in plan})])
        status, set_aside_now = _check_folder(root, suite, plan, force)
        selected = selected_runs(plan, only, seeds)
        todo = [spec for spec in selected if force or status[spec.run_id] != "finished"]
        if max_runs is not None:
            todo = todo[:max_runs]
        todo = _lend_training(Path(results), root, suite, todo, trust_code)
        provenance = provenance_now()
        flags = {
            "executor": executor,
            "jobs": jobs,
            "force": force,
            "only": {key: list(values) for key, values in (only or {}).items()},
            "seeds": list(seeds) if seeds is not None else None,
            "max_runs": max_runs,
            "group_seeds": group_seeds,
        }
        invocation = _invocation(root, command, flags, todo, set_aside_now, provenance)
        write_manifest(root, suite, plan, invocation)
        result = SweepResult(root=root, planned=len(plan), selected=len(selected), skipped=len(selected) - len(todo))
        progress = SweepProgress(len(todo), quiet=quiet, description=f"{suite.name}")
        _announce(progress, Path(results), suite, todo, result, set_aside_now)
        try:
            run_all(todo, _OutcomeStore(root, provenance, result, progress), progress, executor=executor, jobs=jobs,
                    ray_address=ray_address, group_seeds=group_seeds)
        finally:
            progress.close()
            invocation.update(finished=utc_now(), executed=list(result.executed), failed=list(result.failed))
            write_manifest(root, suite, plan, invocation)
        if report:
            build_report(root, suite, plan, quiet=quiet)
    return result


def _invocation(
    root: Path,
    command: Sequence[str] | None,
    flags: Mapping[str, Any],
    todo: Sequence[RunSpec],
    set_aside_now: Mapping[str, Path],
    provenance: Mapping[str, str],
) -> dict[str, Any]:
    """The manifest's record of one invocation: its exact command and flags, what it set aside and
    will run, where it runs, and the code's provenance."""
    return {
        "id": f"{utc_now()}-{os.getpid()}",
        "command": shlex.join(command) if command is not None else "python API: swarm_marl.benchmark.run_sweep",
        "started": utc_now(),
        **flags,
        "set_aside": {run_id: str(path.relative_to(root)) for run_id, path in set_aside_now.items()},
        "to_run": [spec.run_id for spec in todo],
        "training_reused": {spec.run_id: spec.reuse.source for spec in todo if spec.reuse is not None},
        "host": socket.gethostname(),
        "python": platform.python_version(),
        "argv0": sys.argv[0] if sys.argv else "",
        **provenance,
    }


def _check_folder(
    root: Path, suite: Suite, plan: Sequence[RunSpec], force: bool
) -> tuple[dict[str, str], dict[str, Path]]:
    """Every run's status in ``root`` (damaged runs moved aside first, and so pending) and where the
    damaged ones went; refuses finished runs of another definition of the suite unless ``force``."""
    status: dict[str, str] = {spec.run_id: run_status(root, spec) for spec in plan}
    set_aside_now = {spec.run_id: set_aside(root, spec) for spec in plan if status[spec.run_id] == "damaged"}
    for run_id in set_aside_now:
        status[run_id] = "pending"
    stale = [run_id for run_id, value in status.items() if value == "stale"]
    if stale and not force:
        raise RuntimeError(
            f"{len(stale)} finished run(s) in {root} were made under a different definition of suite "
            f"{suite.name!r} (e.g. {stale[0]}); rerun with --force to replace them, or write elsewhere with --name"
        )
    return status, set_aside_now


def _lend_training(
    results: Path, root: Path, suite: Suite, todo: Sequence[RunSpec], trust_code: bool = False
) -> list[RunSpec]:
    """``todo`` with the training of identically trained runs of ``suite.reuse_training_from`` lent."""
    lent = find_trained_runs(results, suite.reuse_training_from, exclude=root)
    return [
        dataclasses.replace(
            spec, reuse=dataclasses.replace(reused_training(results, lent[spec.training_key]), trust_code=trust_code)
        )
        if spec.training_key in lent
        else spec
        for spec in todo
    ]


def _announce(
    progress: SweepProgress,
    results: Path,
    suite: Suite,
    todo: Sequence[RunSpec],
    result: SweepResult,
    set_aside_now: Mapping[str, Path],
) -> None:
    """What the sweep found before it starts: damaged runs moved aside, runs skipped, training lent."""
    for run_id, path in set_aside_now.items():
        progress.message(f"damaged run {run_id} moved aside to {path}; it runs again")
    if result.skipped:
        progress.message(f"{result.skipped} finished run(s) skipped (use --force to rerun)")
    reused = sum(spec.reuse is not None for spec in todo)
    if reused:
        sources = ", ".join(str(results / source) for source in suite.reuse_training_from)
        progress.message(f"{reused} run(s) take their trained policy from {sources} (identical training)")


@dataclass
class _OutcomeStore:
    """Stores each outcome as it arrives (driver only): a finished run's folder, or a failure's traceback."""

    root: Path
    provenance: Mapping[str, str]
    result: SweepResult
    progress: SweepProgress

    def __call__(self, spec: RunSpec, outcome: RunOutcome) -> None:
        failure = failure_file(self.root, spec)
        if outcome.error is None:
            store_run(self.root, spec, outcome, self.provenance)
            if failure.exists():
                failure.unlink()
            self.result.executed.append(spec.run_id)
            rate = outcome.env_steps / outcome.train_seconds if outcome.train_seconds > 0 else float("nan")
            self.progress.finished(
                spec.run_id,
                f"finished {spec.run_id}: {outcome.env_steps} env steps in {outcome.train_seconds:.1f} s "
                f"({rate:.0f} steps/s), evaluation {outcome.eval_seconds:.1f} s",
            )
        else:
            atomic_write_text(failure, f"run {spec.run_id} failed at {outcome.finished}\n\n{outcome.error}")
            self.result.failed.append(spec.run_id)
            last = outcome.error.strip().splitlines()[-1] if outcome.error.strip() else "error"
            self.progress.finished(spec.run_id, f"FAILED {spec.run_id}: {last} (traceback in {failure})")
