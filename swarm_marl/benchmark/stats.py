"""Aggregate statistics across seeds, as rliable (Agarwal et al., 2021) and marl-eval report them.

* :func:`column_means`: per column, the mean of its finite entries (a trace's mean over episodes).
* :func:`mean_ci`: the mean across runs with a Student-t confidence interval.
* :func:`iqm`: the interquartile mean, the mean of the middle 50% of scores. Like rliable's
  ``scipy.stats.trim_mean(scores, 0.25, axis=None)`` it drops ``int(0.25 n)`` scores at each end, so
  with fewer than 4 runs it equals the mean.
* :func:`stratified_bootstrap_ci`: percentile intervals from rliable's stratified bootstrap: each
  resample draws, within each task (column) separately, as many runs (rows) as it has, with
  replacement, and recomputes the statistic over the resampled (runs, tasks) matrix.

All randomness comes from the ``np.random.Generator`` passed in.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import stats as _scipy_stats


def column_means(table: np.ndarray) -> np.ndarray:
    """Mean of each column over its finite entries; NaN for a column with none (a step that every
    episode ended before), without numpy's empty-slice warning."""
    finite = np.isfinite(table)
    counts = finite.sum(axis=0)
    sums = np.where(finite, table, 0.0).sum(axis=0)
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def mean_ci(values: np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high) of ``values`` with a t-interval; NaN bounds for fewer than 2 values.

    NaN values are ignored; no finite value gives (NaN, NaN, NaN).
    """
    values = np.asarray(values, dtype=np.float64).ravel()
    values = values[np.isfinite(values)]
    n = values.size
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    mean = float(values.mean())
    if n < 2:
        return mean, float("nan"), float("nan")
    half = float(_scipy_stats.t.ppf(0.5 + confidence / 2.0, n - 1) * values.std(ddof=1) / np.sqrt(n))
    return mean, mean - half, mean + half


def iqm(scores: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Interquartile mean over all entries (``axis=None``) or over the trailing axes from ``axis``.

    With ``axis=k`` the array is flattened from axis k on and one IQM is returned per leading index
    (used to evaluate many bootstrap resamples at once).
    """
    scores = np.asarray(scores, dtype=np.float64)
    if axis is None:
        flat = np.sort(scores.ravel())
        cut = int(0.25 * flat.size)
        return float(flat[cut : flat.size - cut].mean())
    flat = np.sort(scores.reshape(scores.shape[:axis] + (-1,)), axis=-1)
    cut = int(0.25 * flat.shape[-1])
    return flat[..., cut : flat.shape[-1] - cut].mean(axis=-1)


def stratified_bootstrap_ci(
    scores: np.ndarray,
    rng: np.random.Generator,
    statistic: Callable[..., np.ndarray | float] = iqm,
    reps: int = 10_000,
    confidence: float = 0.95,
) -> tuple[float, float]:
    """Percentile interval of ``statistic`` over stratified bootstrap resamples of ``scores``.

    ``scores`` is (runs, tasks) (a 1-D array is one task). ``statistic(batch, axis=1)`` must reduce
    a (reps, runs, tasks) batch to (reps,) over the axes from 1 on, as :func:`iqm` does. NaN bounds
    for fewer than 2 runs, where a bootstrap says nothing.
    """
    scores = np.asarray(scores, dtype=np.float64)
    if scores.ndim == 1:
        scores = scores[:, None]
    if scores.ndim != 2:
        raise ValueError(f"scores must be (runs, tasks) or (runs,), got shape {scores.shape}")
    runs, tasks = scores.shape
    if runs < 2:
        return float("nan"), float("nan")
    # Resample the runs of each task independently: the strata are the tasks.
    rows = rng.integers(0, runs, size=(reps, runs, tasks))
    resampled = np.take_along_axis(np.broadcast_to(scores, (reps, runs, tasks)), rows, axis=1)
    values = np.asarray(statistic(resampled, axis=1), dtype=np.float64)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(values, [alpha, 1.0 - alpha])
    return float(low), float(high)
