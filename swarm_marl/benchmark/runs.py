"""One run of a sweep: train one algorithm from one seed in one condition, evaluate it, store it.

* :func:`plan_runs` turns a suite into :class:`RunSpec` s (seed-major order, so a partial sweep
  holds every algorithm at its first seeds first).
* :func:`execute_run` does the work, anywhere (this process, a worker process, a Ray task): it
  touches no results file and returns a :class:`RunOutcome` holding everything, the saved policy
  included as a tar archive. Algorithms are built with ``get_algorithm`` and driven only through
  the protocol in :mod:`swarm_marl.algorithms.api`.
* :func:`find_trained_runs` and :func:`reused_training` let a suite reuse the trained policies of
  another results folder (``Suite.reuse_training_from``): a run whose :func:`training_key` matches
  one finished there is evaluated on the saved policy instead of training again.
* :func:`store_run` (driver only) writes the outcome into a temporary folder, fsyncs it and renames
  it to ``runs/<label>/<train>/seed_<seed>/`` in one step; ``run.json`` inside marks it finished. A
  run folder therefore exists complete or not at all: a kill loses at most the runs in flight.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import platform
import shutil
import socket
import tempfile
import time
import traceback
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from swarm_marl.algorithms.api import EpisodeRecord, Setting, TrainingCallback
from swarm_marl.benchmark.io import (
    fsync_tree,
    pack_dir,
    replace_dir,
    unpack_dir,
)
from swarm_marl.benchmark.progress import ProgressSink, ThrottledSink
from swarm_marl.benchmark.protocol import ScenarioEvaluation, applicability, evaluate_policy
from swarm_marl.benchmark.suites import Frozen, Suite, freeze, thaw
from swarm_marl.rollout import EPISODE_METRICS, make_env

#: Columns of the raw per-episode rows (long form: one metric value per row).
RAW_COLUMNS = (
    "suite",
    "algorithm",
    "setting",
    "train",
    "scenario",
    "seed",
    "episode",
    "eval_seed",
    "metric",
    "value",
    "package_version",
    "git_commit",
)
#: Columns of the learning-curve rows (one training episode per row).
CURVE_COLUMNS = (
    "suite",
    "algorithm",
    "setting",
    "train",
    "seed",
    "episode",
    "env_steps",
    "return",
    "mean_force",
    "final_polarisation",
    "length",
    "diverged",
    "package_version",
    "git_commit",
)
RUN_FILE = "run.json"
EVAL_FILE = "eval.csv"
CURVE_FILE = "curve.csv"
TRACES_FILE = "traces.npz"
POLICY_DIR = "policy"
FAILURES_DIR = "failures"
RUN_FORMAT = 1

RunStatus = Literal["finished", "pending", "stale"]

#: The fields of a run's description that decide its training, and so its saved policy. Two runs
#: equal in these train the same policy, whatever their suite, label or evaluation scenarios.
TRAINING_FIELDS = ("spec", "hyperparameters", "setting", "train_options", "seed", "total_steps")


def training_key(description: Mapping[str, Any]) -> str:
    """A hash of what decides a run's training (:data:`TRAINING_FIELDS` of a ``run.json`` "run" or
    :meth:`RunSpec.describe`)."""
    text = json.dumps({key: description[key] for key in TRAINING_FIELDS}, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class ReusedTraining:
    """The training of a finished run in another results folder, lent to a run with the same
    :func:`training_key`: its saved policy, learning curve and training time."""

    source: str
    """The source run's folder, relative to the results root ("paper/runs/ddpg/n100/seed_0")."""
    policy_archive: bytes
    records: tuple[EpisodeRecord, ...]
    train_seconds: float
    env_steps: int
    git_commit: str
    """The commit that trained it (this sweep's commit is recorded separately)."""
    fingerprint: str

    def describe(self) -> dict[str, Any]:
        return {"run": self.source, "git_commit": self.git_commit, "fingerprint": self.fingerprint}


@dataclass(frozen=True)
class ScenarioPlan:
    """One evaluation scenario of a run: its env options, or why the policy cannot act there."""

    name: str
    options: Frozen
    skip_reason: str | None = None


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines one run's results (and nothing that does not)."""

    suite: str
    label: str
    spec: str
    hyperparameters: Frozen
    setting: Setting
    train: str
    train_options: Frozen
    seed: int
    total_steps: int
    scenarios: tuple[ScenarioPlan, ...]
    eval_seeds: tuple[int, ...]
    snapshot_steps: tuple[int, ...]
    reuse: ReusedTraining | None = field(default=None, compare=False, repr=False)
    """Training lent by another results folder (set by the sweep; not part of the fingerprint, since
    the same training gives the same policy)."""

    @property
    def run_id(self) -> str:
        return f"{self.label}/{self.train}/seed_{self.seed}"

    @property
    def path(self) -> Path:
        """The run's folder, relative to the suite's results folder."""
        return Path("runs", self.label, self.train, f"seed_{self.seed}")

    def describe(self) -> dict[str, Any]:
        """A plain-JSON description (what ``run.json`` records and the fingerprint hashes)."""
        return {
            "suite": self.suite,
            "label": self.label,
            "spec": self.spec,
            "hyperparameters": thaw(self.hyperparameters),
            "setting": self.setting,
            "train": self.train,
            "train_options": thaw(self.train_options),
            "seed": self.seed,
            "total_steps": self.total_steps,
            "scenarios": [
                {"name": s.name, "options": thaw(s.options), "skip_reason": s.skip_reason} for s in self.scenarios
            ],
            "eval_seeds": list(self.eval_seeds),
            "snapshot_steps": list(self.snapshot_steps),
        }

    @functools.cached_property
    def fingerprint(self) -> str:
        text = json.dumps(self.describe(), sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def training_key(self) -> str:
        return training_key(self.describe())


@dataclass
class RunOutcome:
    """What :func:`execute_run` returns: the results, or the error that stopped the run."""

    run_id: str
    error: str | None = None
    records: list[EpisodeRecord] = field(default_factory=list)
    evaluations: dict[str, ScenarioEvaluation] = field(default_factory=dict)
    policy_archive: bytes = b""
    train_seconds: float = 0.0
    eval_seconds: float = 0.0
    env_steps: int = 0
    started: str = ""
    finished: str = ""
    host: str = ""
    group_size: int = 1
    """Seeds trained together in the call that trained this run (``train_seeds``); 1 for ``train``."""


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def plan_runs(suite: Suite) -> list[RunSpec]:
    """Every run of ``suite``, seed-major. Builds each algorithm once (``get_algorithm``) to learn
    its setting, which decides which scenarios its policies apply to."""
    from swarm_marl.algorithms import get_algorithm

    per_entry: list[tuple[Any, Any, dict[str, Any], Setting, tuple[ScenarioPlan, ...]]] = []
    for condition in suite.train:
        for entry in suite.algorithms:
            setting: Setting = get_algorithm(entry.spec, **thaw(entry.hyperparameters)).setting
            train_options = suite.train_options(entry, condition)
            plans: list[ScenarioPlan] = []
            for scenario in suite.scenarios:
                options = suite.eval_options(entry, condition, scenario)
                plans.append(
                    ScenarioPlan(scenario.name, freeze(options), applicability(setting, train_options, options))
                )
            per_entry.append((entry, condition, train_options, setting, tuple(plans)))
    plan = []
    for seed in suite.seeds:
        for entry, condition, train_options, setting, scenarios in per_entry:
            plan.append(
                RunSpec(
                    suite=suite.name,
                    label=entry.label,
                    spec=entry.spec,
                    hyperparameters=entry.hyperparameters,
                    setting=setting,
                    train=condition.name,
                    train_options=freeze(train_options),
                    seed=seed,
                    total_steps=entry.budget(train_options),
                    scenarios=scenarios,
                    eval_seeds=suite.eval_seeds,
                    snapshot_steps=suite.snapshot_steps,
                )
            )
    return plan


#: Keys that ``--only KEY=VALUE[,VALUE...]`` filters on.
FILTER_KEYS = ("algorithm", "train", "seed", "setting")


def select_runs(plan: Sequence[RunSpec], only: Mapping[str, Sequence[str]]) -> list[RunSpec]:
    """The runs matching every ``only`` key (any of its values): algorithm (label), train, seed, setting."""
    unknown = sorted(set(only) - set(FILTER_KEYS))
    if unknown:
        raise ValueError(f"--only key(s) {unknown} are invalid: expected any of {list(FILTER_KEYS)}")

    def value(spec: RunSpec, key: str) -> str:
        return str({"algorithm": spec.label, "train": spec.train, "seed": spec.seed, "setting": spec.setting}[key])

    for key, values in only.items():
        known = sorted({value(spec, key) for spec in plan})
        missing = sorted({str(v) for v in values} - set(known))
        if missing:
            raise ValueError(
                f"--only {key}={','.join(missing)} matches no run of the suite; its {key} values are {known}"
            )
    return [spec for spec in plan if all(value(spec, key) in {str(v) for v in values} for key, values in only.items())]


def failure_file(root: Path, spec: RunSpec) -> Path:
    """Where the traceback of ``spec``'s last failed attempt is kept (removed when it succeeds)."""
    return root / FAILURES_DIR / f"{spec.label}__{spec.train}__seed_{spec.seed}.txt"


def read_run_file(run_dir: Path) -> dict[str, Any] | None:
    """The run's ``run.json``, or None when the run has not finished."""
    file = run_dir / RUN_FILE
    if not file.is_file():
        return None
    try:
        return json.loads(file.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):  # pragma: no cover - files are written atomically
        return None


def run_status(root: Path, spec: RunSpec) -> RunStatus:
    """ "finished" (same fingerprint), "stale" (finished under another definition) or "pending"."""
    record = read_run_file(root / spec.path)
    if record is None:
        return "pending"
    return "finished" if record.get("fingerprint") == spec.fingerprint else "stale"


# ----------------------------------------------------------------------------- reuse
def find_trained_runs(results: Path, sources: Sequence[str], exclude: Path | None = None) -> dict[str, Path]:
    """Finished runs of the results folders ``results/<source>`` by :func:`training_key` (the first
    source listed wins a tie). Folders that do not exist hold nothing; ``exclude`` is skipped."""
    found: dict[str, Path] = {}
    for source in sources:
        folder = results / source
        if exclude is not None and folder.resolve() == exclude.resolve():
            continue
        for file in sorted(folder.glob(f"runs/*/*/*/{RUN_FILE}")):
            if file.parent.name.startswith("."):
                continue
            record = read_run_file(file.parent)
            if record is None or not (file.parent / POLICY_DIR).is_dir():
                continue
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


# ----------------------------------------------------------------------------- execution
class RecordingCallback(TrainingCallback):
    """Keeps the learning curve (every EpisodeRecord) and forwards progress to a sink."""

    def __init__(self, run_id: str, sink: ProgressSink | None) -> None:
        self.records: list[EpisodeRecord] = []
        self.env_steps = 0
        self._progress = ThrottledSink(sink, run_id) if sink is not None else None
        self._total = 0

    def on_start(self, total_steps: int) -> None:
        self._total = total_steps
        if self._progress is not None:
            self._progress(0, total_steps)

    def on_progress(self, env_steps: int, total_steps: int) -> None:
        self.env_steps = max(self.env_steps, int(env_steps))
        if self._progress is not None:
            self._progress(env_steps, total_steps)

    def on_episode(self, record: EpisodeRecord) -> None:
        self.records.append(record)
        self.env_steps = max(self.env_steps, int(record.env_steps))

    def on_end(self, env_steps: int) -> None:
        self.env_steps = max(self.env_steps, int(env_steps))
        if self._progress is not None:
            self._progress(self._total or env_steps, self._total or env_steps)


@contextlib.contextmanager
def single_thread() -> Iterator[None]:
    """torch on one thread for the run (measured several times faster than 2 for these small nets,
    and runs side by side do not oversubscribe the cores); restored afterwards."""
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is a dependency
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def execute_run(spec: RunSpec, sink: ProgressSink | None = None) -> RunOutcome:
    """Train (or take ``spec.reuse``'s trained policy) and evaluate one run; never raises for a
    failing algorithm (the outcome holds the error)."""
    from swarm_marl.algorithms import get_algorithm

    outcome = RunOutcome(run_id=spec.run_id, started=_now(), host=socket.gethostname())
    try:
        with single_thread(), tempfile.TemporaryDirectory(prefix="swarm_marl_policy_") as folder:
            saved = Path(folder) / POLICY_DIR
            if spec.reuse is None:
                algorithm = get_algorithm(spec.spec, **thaw(spec.hyperparameters))
                if algorithm.setting != spec.setting:
                    raise RuntimeError(f"{spec.spec} builds a {algorithm.setting} algorithm, planned as {spec.setting}")
                callback = RecordingCallback(spec.run_id, sink)
                factory = functools.partial(make_env, spec.setting, thaw(spec.train_options))
                start = time.perf_counter()
                policy = algorithm.train(factory, spec.total_steps, spec.seed, callback)
                outcome.train_seconds = time.perf_counter() - start
                outcome.records = list(callback.records)
                outcome.env_steps = callback.env_steps or spec.total_steps
                policy.save(saved)
                outcome.policy_archive = pack_dir(saved)
            else:
                unpack_dir(spec.reuse.policy_archive, saved)
                outcome.policy_archive = spec.reuse.policy_archive
                outcome.records = list(spec.reuse.records)
                outcome.train_seconds = spec.reuse.train_seconds
                outcome.env_steps = spec.reuse.env_steps
            evaluate_saved(spec, outcome, saved)
    except Exception:  # noqa: BLE001 - one failing run must not stop the sweep
        outcome.error = traceback.format_exc()
    outcome.finished = _now()
    return outcome


def evaluate_saved(spec: RunSpec, outcome: RunOutcome, saved: Path) -> None:
    """Evaluate the policy saved at ``saved`` on the run's scenarios into ``outcome``.

    What is evaluated is the saved policy, reloaded for every episode: the tables describe the
    artefact in the run folder, and `swarm-marl eval` reproduces them.
    """
    from swarm_marl.algorithms import load_policy

    start = time.perf_counter()
    for scenario in spec.scenarios:
        if scenario.skip_reason is None:
            outcome.evaluations[scenario.name] = evaluate_policy(
                functools.partial(load_policy, saved),
                thaw(scenario.options),
                spec.eval_seeds,
                spec.snapshot_steps,
            )
    outcome.eval_seconds = time.perf_counter() - start


# ----------------------------------------------------------------------------- storing
def eval_rows(spec: RunSpec, outcome: RunOutcome, provenance: Mapping[str, str]) -> pd.DataFrame:
    """The run's raw per-episode rows (long form, :data:`RAW_COLUMNS`)."""
    rows = []
    for scenario in spec.scenarios:
        evaluation = outcome.evaluations.get(scenario.name)
        if evaluation is None:
            continue
        for episode, (eval_seed, metrics) in enumerate(zip(evaluation.eval_seeds, evaluation.metrics, strict=True)):
            for metric in EPISODE_METRICS:
                rows.append(
                    (
                        spec.suite,
                        spec.label,
                        spec.setting,
                        spec.train,
                        scenario.name,
                        spec.seed,
                        episode,
                        eval_seed,
                        metric,
                        metrics[metric],
                        provenance["package_version"],
                        provenance["git_commit"],
                    )
                )
    return pd.DataFrame(rows, columns=list(RAW_COLUMNS))


def curve_rows(spec: RunSpec, outcome: RunOutcome, provenance: Mapping[str, str]) -> pd.DataFrame:
    """The run's learning curve, one row per training episode (:data:`CURVE_COLUMNS`)."""
    rows = [
        (
            spec.suite,
            spec.label,
            spec.setting,
            spec.train,
            spec.seed,
            r.episode,
            r.env_steps,
            r.episode_return,
            r.mean_force,
            r.final_polarisation,
            r.length,
            bool(r.diverged),
            provenance["package_version"],
            provenance["git_commit"],
        )
        for r in outcome.records
    ]
    return pd.DataFrame(rows, columns=list(CURVE_COLUMNS))


def trace_arrays(outcome: RunOutcome) -> dict[str, np.ndarray]:
    """Evaluation traces and snapshots as named arrays: "<scenario>/<key>"."""
    arrays: dict[str, np.ndarray] = {}
    for name, evaluation in outcome.evaluations.items():
        for key, values in evaluation.traces.items():
            arrays[f"{name}/{key}"] = values
        if evaluation.positions is not None and evaluation.headings is not None:
            arrays[f"{name}/snapshot_steps"] = np.asarray(evaluation.snapshot_steps, dtype=np.int64)
            arrays[f"{name}/positions"] = evaluation.positions
            arrays[f"{name}/headings"] = evaluation.headings
    return arrays


def store_run(root: Path, spec: RunSpec, outcome: RunOutcome, provenance: Mapping[str, str]) -> Path:
    """Write a successful outcome as the run's folder, atomically (see the module docstring)."""
    if outcome.error is not None:
        raise ValueError(f"run {spec.run_id} failed; its outcome cannot be stored as finished")
    run_dir = root / spec.path
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = run_dir.parent / f".{run_dir.name}.{os.getpid()}.tmp"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir()
    try:
        eval_rows(spec, outcome, provenance).to_csv(staging / EVAL_FILE, index=False, lineterminator="\n")
        curve_rows(spec, outcome, provenance).to_csv(staging / CURVE_FILE, index=False, lineterminator="\n")
        with open(staging / TRACES_FILE, "wb") as handle:
            np.savez_compressed(handle, **trace_arrays(outcome))  # type: ignore[arg-type]  # numpy stub: allow_pickle
        unpack_dir(outcome.policy_archive, staging / POLICY_DIR)
        steps_per_second = (
            outcome.env_steps / outcome.train_seconds if outcome.train_seconds > 0 and outcome.env_steps > 0 else None
        )
        record = {
            "format": RUN_FORMAT,
            "status": "finished",
            "fingerprint": spec.fingerprint,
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
        (staging / RUN_FILE).write_text(
            json.dumps(record, indent=2, sort_keys=True, allow_nan=False) + "\n", encoding="utf-8"
        )
        fsync_tree(staging)
        replace_dir(staging, run_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return run_dir


def provenance_now() -> dict[str, str]:
    """Package version and git commit of the code that runs now (recorded in every row)."""
    from swarm_marl.benchmark.io import git_commit, package_version

    return {"package_version": package_version(), "git_commit": git_commit()}


__all__ = [
    "CURVE_COLUMNS",
    "FILTER_KEYS",
    "RAW_COLUMNS",
    "RecordingCallback",
    "ReusedTraining",
    "RunOutcome",
    "RunSpec",
    "ScenarioPlan",
    "curve_rows",
    "eval_rows",
    "execute_run",
    "find_trained_runs",
    "plan_runs",
    "provenance_now",
    "read_run_file",
    "reused_training",
    "run_status",
    "select_runs",
    "store_run",
    "trace_arrays",
    "training_key",
]
