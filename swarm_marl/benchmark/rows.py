"""What one run yields and the rows it becomes: evaluation rows, learning-curve rows, traces.

:class:`RunOutcome` is what :func:`swarm_marl.benchmark.execute.execute_run` returns (anywhere: this
process, a worker, a Ray task); :func:`eval_rows`, :func:`curve_rows` and :func:`trace_arrays` turn
it into the contents of the run folder's ``eval.csv`` (:data:`RAW_COLUMNS`), ``curve.csv``
(:data:`CURVE_COLUMNS`) and ``traces.npz``, which :func:`swarm_marl.benchmark.store.store_run`
writes. Every row carries the provenance of the code that made it (:func:`provenance_now`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from swarm_marl.api import EpisodeRecord
from swarm_marl.benchmark.plan import RunSpec
from swarm_marl.benchmark.protocol import TRACE_KEYS, ScenarioEvaluation
from swarm_marl.benchmark.stats import column_means
from swarm_marl.rollout import EPISODE_METRICS, FAILURE_METRICS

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


def provenance_now() -> dict[str, str]:
    """Package version and git commit of the code that runs now (recorded in every row)."""
    from swarm_marl.benchmark.io import git_commit, package_version

    return {"package_version": package_version(), "git_commit": git_commit()}
