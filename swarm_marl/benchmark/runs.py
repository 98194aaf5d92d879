"""One run of a sweep: train one algorithm from one seed in one condition, evaluate it, store it.

* :func:`plan_runs` turns a suite into :class:`RunSpec` s (seed-major order, so a partial sweep
  holds every algorithm at its first seeds first).
* :func:`execute_run` does the work, anywhere (this process, a worker process, a Ray task): it
  touches no results file and returns a :class:`RunOutcome` holding everything, the saved policy
  included as a tar archive. Algorithms are built with ``get_algorithm`` and driven only through
  the protocol in :mod:`swarm_marl.api`.
* :func:`find_trained_runs` and :func:`reused_training` let a suite reuse the trained policies of
  another results folder (``Suite.reuse_training_from``): a run whose :func:`training_key` matches
  one finished there is evaluated on the saved policy instead of training again.
* :func:`store_run` (driver only) writes the outcome into a temporary folder, fsyncs it and renames
  it to ``runs/<label>/<train>/seed_<seed>/`` in one step. A run folder therefore exists complete
  or not at all: a kill loses at most the runs in flight.
* :func:`read_run` is the one definition of a finished run: every file of :data:`RUN_FILES` is
  there and reads back whole (the digests ``run.json`` records, the rows its description implies).
  A run folder that fails it is *damaged* (:class:`DamagedRunError`): ``report`` refuses to write
  tables from it, and a sweep moves it aside (:func:`set_aside`, never deleted) and runs it again.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import os
import platform
import re
import shutil
import socket
import tempfile
import time
import traceback
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from swarm_marl.algorithms.policy_io import METADATA_FILE, read_policy_metadata
from swarm_marl.api import EpisodeRecord, Setting, TrainingCallback
from swarm_marl.benchmark.io import (
    fsync_tree,
    pack_dir,
    replace_dir,
    staging_name,
    unpack_dir,
)
from swarm_marl.benchmark.progress import ProgressSink, ThrottledSink
from swarm_marl.benchmark.protocol import TRACE_KEYS, ScenarioEvaluation, applicability, evaluate_policy
from swarm_marl.benchmark.stats import column_means
from swarm_marl.benchmark.suites import AlgorithmEntry, Condition, FrozenMap, Suite, frozen_fields
from swarm_marl.rollout import EPISODE_METRICS, FAILURE_METRICS, make_env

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
    options: FrozenMap
    """The scenario's env options (the training env's, updated by the scenario's)."""
    skip_reason: str | None = None

    def __post_init__(self) -> None:
        frozen_fields(self, "options")


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines one run's results (and nothing that does not)."""

    suite: str
    label: str
    spec: str
    hyperparameters: FrozenMap
    """Keyword arguments of the algorithm's constructor: ``get_algorithm(spec, **hyperparameters)``."""
    setting: Setting
    train: str
    train_options: FrozenMap
    """Env options of the training env: ``make_env(setting, train_options)``."""
    seed: int
    total_steps: int
    scenarios: tuple[ScenarioPlan, ...]
    eval_seeds: tuple[int, ...]
    snapshot_steps: tuple[int, ...]
    reuse: ReusedTraining | None = field(default=None, compare=False, repr=False)
    """Training lent by another results folder (set by the sweep; not part of the fingerprint, since
    the same training gives the same policy)."""

    def __post_init__(self) -> None:
        frozen_fields(self, "hyperparameters", "train_options")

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
            "hyperparameters": dict(self.hyperparameters),
            "setting": self.setting,
            "train": self.train,
            "train_options": dict(self.train_options),
            "seed": self.seed,
            "total_steps": self.total_steps,
            "scenarios": [
                {"name": s.name, "options": dict(s.options), "skip_reason": s.skip_reason} for s in self.scenarios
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
    return datetime.now(UTC).isoformat(timespec="seconds")


def plan_runs(suite: Suite) -> list[RunSpec]:
    """Every run of ``suite``, seed-major. Builds each algorithm once (``get_algorithm``) to learn
    its setting, which decides which scenarios its policies apply to."""
    from swarm_marl.algorithms import get_algorithm

    per_entry: list[tuple[AlgorithmEntry, Condition, FrozenMap, Setting, tuple[ScenarioPlan, ...]]] = []
    for condition in suite.train:
        for entry in suite.algorithms:
            setting: Setting = get_algorithm(entry.spec, **entry.hyperparameters).setting
            train_options = suite.train_options(entry, condition)
            plans: list[ScenarioPlan] = []
            for scenario in suite.scenarios:
                options = suite.eval_options(entry, condition, scenario)
                plans.append(ScenarioPlan(scenario.name, options, applicability(setting, train_options, options)))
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
                    train_options=train_options,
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


def write_missing_metadata(saved: Path, algorithm: Any, spec: RunSpec) -> None:
    """Write ``policy.json`` beside what ``Policy.save`` wrote when it wrote none: the protocol asks a
    policy for its own files only, and the harness knows the rest (the algorithm's spec, setting,
    hyperparameters and training env), so a plug-in implementing only the two protocols of
    :mod:`swarm_marl.api` reloads through its own ``load_policy``. A ``policy.json`` that
    the policy wrote itself (every bundled one does) is kept as it is."""
    from swarm_marl.algorithms import algorithm_spec, save_policy_metadata
    from swarm_marl.config import AESFlockConfig

    if (saved / METADATA_FILE).is_file():
        return
    save_policy_metadata(
        saved,
        algorithm=algorithm_spec(algorithm),
        setting=spec.setting,
        env_options=dataclasses.asdict(AESFlockConfig.from_kwargs(**spec.train_options)),
        hyperparameters=spec.hyperparameters,
    )


def execute_run(spec: RunSpec, sink: ProgressSink | None = None) -> RunOutcome:
    """Train (or take ``spec.reuse``'s trained policy) and evaluate one run; never raises for a
    failing algorithm (the outcome holds the error)."""
    from swarm_marl.algorithms import get_algorithm

    outcome = RunOutcome(run_id=spec.run_id, started=_now(), host=socket.gethostname())
    try:
        with single_thread(), tempfile.TemporaryDirectory(prefix="swarm_marl_policy_") as folder:
            saved = Path(folder) / POLICY_DIR
            if spec.reuse is None:
                algorithm = get_algorithm(spec.spec, **spec.hyperparameters)
                if algorithm.setting != spec.setting:
                    raise RuntimeError(f"{spec.spec} builds a {algorithm.setting} algorithm, planned as {spec.setting}")
                callback = RecordingCallback(spec.run_id, sink)
                factory = functools.partial(make_env, spec.setting, spec.train_options)
                start = time.perf_counter()
                policy = algorithm.train(factory, spec.total_steps, spec.seed, callback)
                outcome.train_seconds = time.perf_counter() - start
                outcome.records = list(callback.records)
                outcome.env_steps = callback.env_steps or spec.total_steps
                policy.save(saved)
                write_missing_metadata(saved, algorithm, spec)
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
    """Evaluate the policy saved at ``saved`` on the run's scenarios into ``outcome``."""
    from swarm_marl.algorithms import algorithm_spec, is_trusted_spec, load_policy, resolve_algorithm_class

    # The suite named spec.spec, so its code is trusted; a policy trained here was saved by
    # it. A lent policy comes from another folder: trusted only if it names that same code.
    named = read_policy_metadata(saved).algorithm
    trusted = (
        spec.reuse is None
        or is_trusted_spec(named)
        or named in (spec.spec, algorithm_spec(resolve_algorithm_class(spec.spec)))
    )
    # What is evaluated is the saved policy, reloaded for every episode: the tables
    # describe the artefact in the run folder, and `swarm-marl eval` reproduces them.
    start = time.perf_counter()
    for scenario in spec.scenarios:
        if scenario.skip_reason is None:
            outcome.evaluations[scenario.name] = evaluate_policy(
                functools.partial(load_policy, saved, trust_code=trusted),
                scenario.options,
                spec.eval_seeds,
                spec.snapshot_steps,
            )
    outcome.eval_seconds = time.perf_counter() - start


# ----------------------------------------------------------------------------- storing
def episode_rows(evaluation: ScenarioEvaluation) -> list[tuple[int, int, str, float]]:
    """One scenario's evaluation in long form: (episode, eval_seed, metric, value) per episode and
    :data:`~swarm_marl.rollout.EPISODE_METRICS` name, then the
    :data:`~swarm_marl.rollout.FAILURE_METRICS` the episode reports (those with robot failures).
    The core of :func:`eval_rows` and of ``swarm-marl eval --out``."""
    return [
        (episode, eval_seed, metric, metrics[metric])
        for episode, (eval_seed, metrics) in enumerate(zip(evaluation.eval_seeds, evaluation.metrics, strict=True))
        for metric in EPISODE_METRICS + tuple(name for name in FAILURE_METRICS if name in metrics)
    ]


def eval_rows(spec: RunSpec, outcome: RunOutcome, provenance: Mapping[str, str]) -> pd.DataFrame:
    """The run's raw per-episode rows (long form, :data:`RAW_COLUMNS`)."""
    rows = []
    for scenario in spec.scenarios:
        evaluation = outcome.evaluations.get(scenario.name)
        if evaluation is None:
            continue
        for episode, eval_seed, metric, value in episode_rows(evaluation):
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
                    value,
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


#: Suffix of a stored trace: ``<scenario>/<key>_mean`` is the per-step mean over the evaluation
#: episodes of :data:`~swarm_marl.benchmark.protocol.TRACE_KEYS` ``key`` (what the evaluation plot draws).
MEAN_TRACE_SUFFIX = "_mean"


def compact_traces(arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The arrays of ``traces.npz`` kept under the results-size rule (``results/README.md``): per
    scenario and trace key, the per-step mean over the evaluation episodes (float64, NaN at a step
    that every episode ended before), and the snapshots of the first episode. Per-episode traces
    (``<scenario>/<key>``, episodes x steps) are dropped; ``swarm-marl eval`` replays any episode.
    Arrays already compact pass through unchanged, so applying it twice changes nothing."""
    compact: dict[str, np.ndarray] = {}
    for name, values in arrays.items():
        scenario, _, key = name.rpartition("/")
        if key in TRACE_KEYS:
            compact[f"{scenario}/{key}{MEAN_TRACE_SUFFIX}"] = column_means(np.asarray(values))
        else:
            compact[name] = np.asarray(values)
    return compact


def mean_trace(arrays: Mapping[str, np.ndarray], scenario: str, key: str) -> np.ndarray | None:
    """The per-step mean over the evaluation episodes of trace ``key`` in ``scenario``, from a run's
    ``traces.npz`` arrays, compact or (written before the rule) per episode; None when absent."""
    stored = arrays.get(f"{scenario}/{key}{MEAN_TRACE_SUFFIX}")
    if stored is not None:
        return np.asarray(stored)
    per_episode = arrays.get(f"{scenario}/{key}")
    return None if per_episode is None else column_means(np.asarray(per_episode))


def trace_arrays(outcome: RunOutcome) -> dict[str, np.ndarray]:
    """What a run stores in ``traces.npz``: for each evaluated scenario "<scenario>/<key>_mean" per
    trace key (:func:`compact_traces`) and, when snapshots were taken, "<scenario>/snapshot_steps",
    "<scenario>/positions" and "<scenario>/headings"."""
    arrays: dict[str, np.ndarray] = {}
    for name, evaluation in outcome.evaluations.items():
        for key, values in evaluation.traces.items():
            arrays[f"{name}/{key}"] = values
        if evaluation.positions is not None and evaluation.headings is not None:
            arrays[f"{name}/snapshot_steps"] = np.asarray(evaluation.snapshot_steps, dtype=np.int64)
            arrays[f"{name}/positions"] = evaluation.positions
            arrays[f"{name}/headings"] = evaluation.headings
    return compact_traces(arrays)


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


def provenance_now() -> dict[str, str]:
    """Package version and git commit of the code that runs now (recorded in every row)."""
    from swarm_marl.benchmark.io import git_commit, package_version

    return {"package_version": package_version(), "git_commit": git_commit()}


__all__ = [
    "CURVE_COLUMNS",
    "FILTER_KEYS",
    "MEAN_TRACE_SUFFIX",
    "RAW_COLUMNS",
    "RUN_FILES",
    "DamagedRunError",
    "FinishedRun",
    "RecordingCallback",
    "ReusedTraining",
    "RunOutcome",
    "RunSpec",
    "ScenarioPlan",
    "compact_run",
    "compact_traces",
    "curve_rows",
    "eval_rows",
    "execute_run",
    "find_trained_runs",
    "mean_trace",
    "plan_runs",
    "provenance_now",
    "read_run",
    "read_run_file",
    "reused_training",
    "run_status",
    "select_runs",
    "set_aside",
    "store_run",
    "trace_arrays",
    "training_key",
]
