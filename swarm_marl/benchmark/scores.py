"""Scores across seeds from the raw evaluation rows: ``summary.csv`` and ``aggregate.csv``.

A seed's score is the mean over its evaluation episodes (NaN episodes, e.g. a time to order never
reached, left out); :func:`summarise` gives per algorithm, training condition, scenario and metric
the mean across seeds with its t-interval and the IQM with its stratified-bootstrap interval;
:func:`aggregate_over_scenarios` the IQM over (seeds x scenarios), scenarios as strata. The
statistics themselves are :mod:`swarm_marl.benchmark.stats`'s. Raw values: nothing is normalised.
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np
import pandas as pd

from swarm_marl.benchmark.stats import iqm, mean_ci, stratified_bootstrap_ci
from swarm_marl.rollout import EPISODE_METRICS, FAILURE_METRICS

GROUP_KEYS = ["algorithm", "setting", "train", "scenario"]
SUMMARY_COLUMNS = [
    *GROUP_KEYS,
    "metric",
    "n_seeds",
    "n_episodes",
    "episodes_total",
    "mean",
    "ci_low",
    "ci_high",
    "iqm",
    "iqm_low",
    "iqm_high",
]


def _group_rng(seed: int, key: tuple[Any, ...]) -> np.random.Generator:
    """The bootstrap generator of one summary row: from the suite's seed and the row's key, so a
    row's interval does not change when other rows are added."""
    return np.random.default_rng([seed, zlib.crc32(repr(key).encode())])


def seed_scores(raw: pd.DataFrame) -> pd.DataFrame:
    """Per (group, metric, seed): the mean over finite episode values, their count and the total."""
    frame = raw.assign(finite=np.isfinite(raw["value"].astype(float)))
    grouped = frame.groupby([*GROUP_KEYS, "metric", "seed"], sort=True)
    return grouped.agg(
        score=("value", lambda v: float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")),
        n_episodes=("finite", "sum"),
        episodes_total=("value", "size"),
    ).reset_index()


def summarise(raw: pd.DataFrame, confidence: float = 0.95, reps: int = 10_000, seed: int = 0) -> pd.DataFrame:
    """The summary table (:data:`SUMMARY_COLUMNS`) of raw per-episode rows."""
    if raw.empty:
        return pd.DataFrame(columns=SUMMARY_COLUMNS)
    per_seed = seed_scores(raw)
    rows = []
    for key, group in per_seed.groupby([*GROUP_KEYS, "metric"], sort=True):
        scores = group["score"].to_numpy(dtype=float)
        finite = scores[np.isfinite(scores)]
        mean, low, high = mean_ci(finite, confidence)
        if finite.size:
            centre = float(iqm(finite))
            iqm_low, iqm_high = stratified_bootstrap_ci(
                finite[:, None], _group_rng(seed, key), reps=reps, confidence=confidence
            )
        else:
            centre, iqm_low, iqm_high = float("nan"), float("nan"), float("nan")
        rows.append(
            [
                *key,
                int(finite.size),
                int(group["n_episodes"].sum()),
                int(group["episodes_total"].sum()),
                mean,
                low,
                high,
                centre,
                iqm_low,
                iqm_high,
            ]
        )
    summary = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
    order = {name: index for index, name in enumerate(EPISODE_METRICS + FAILURE_METRICS)}
    summary["_order"] = summary["metric"].map(order).fillna(len(order))
    return (
        summary.sort_values(["train", "scenario", "algorithm", "_order"]).drop(columns="_order").reset_index(drop=True)
    )


AGGREGATE_COLUMNS = [
    "algorithm",
    "setting",
    "train",
    "scenarios",
    "metric",
    "n_seeds",
    "n_scenarios",
    "mean",
    "iqm",
    "iqm_low",
    "iqm_high",
]


def aggregate_over_scenarios(
    raw: pd.DataFrame, confidence: float = 0.95, reps: int = 10_000, seed: int = 0
) -> pd.DataFrame:
    """Per algorithm, training condition and metric: the IQM over (seeds x scenarios) with rliable's
    stratified-bootstrap interval, the scenarios being the strata (:data:`AGGREGATE_COLUMNS`).

    Only the scenarios evaluated for every algorithm of the training condition count (the same
    tasks for every method, as rliable requires), and only when there are 2 or more of them; an
    algorithm's seeds are those with a finite score in all of them. Raw values, not normalised.
    """
    if raw.empty:
        return pd.DataFrame(columns=AGGREGATE_COLUMNS)
    per_seed = seed_scores(raw)
    rows = []
    for train, part in per_seed.groupby("train", sort=True):
        algorithms = set(part["algorithm"])
        scenarios = sorted(
            scenario for scenario, cell in part.groupby("scenario") if set(cell["algorithm"]) == algorithms
        )
        if len(scenarios) < 2:
            continue
        block = part[part["scenario"].isin(scenarios)]
        for (label, setting, metric), group in block.groupby(["algorithm", "setting", "metric"], sort=True):
            matrix = group.pivot_table(index="seed", columns="scenario", values="score", aggfunc="first")
            matrix = matrix.reindex(columns=scenarios).dropna(axis=0, how="any")
            scores = matrix.to_numpy(dtype=float)
            key = (label, setting, train, "+".join(scenarios), metric)
            if scores.size:
                low, high = stratified_bootstrap_ci(scores, _group_rng(seed, key), reps=reps, confidence=confidence)
                centre, mean = float(iqm(scores)), float(scores.mean())
            else:
                low = high = centre = mean = float("nan")
            rows.append([*key, int(scores.shape[0]), len(scenarios), mean, centre, low, high])
    return pd.DataFrame(rows, columns=AGGREGATE_COLUMNS)
