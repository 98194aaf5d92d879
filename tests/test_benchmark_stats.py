"""The summary statistics against scipy and against what a stratified bootstrap must do."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from swarm_marl.benchmark.stats import iqm, mean_ci, stratified_bootstrap_ci


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 8, 13, 40])
def test_iqm_equals_scipy_trim_mean_as_rliable_uses_it(n: int) -> None:
    scores = np.random.default_rng(n).normal(size=n) ** 3
    assert iqm(scores) == pytest.approx(stats.trim_mean(scores, 0.25, axis=None))


def test_iqm_over_a_matrix_uses_every_entry_and_batches_along_a_leading_axis() -> None:
    scores = np.random.default_rng(0).normal(size=(7, 3))
    assert iqm(scores) == pytest.approx(stats.trim_mean(scores, 0.25, axis=None))
    batch = np.random.default_rng(1).normal(size=(4, 6, 2))
    np.testing.assert_allclose(iqm(batch, axis=1), [stats.trim_mean(b, 0.25, axis=None) for b in batch])


def test_mean_ci_is_the_student_t_interval_and_ignores_nan() -> None:
    values = np.array([0.2, 0.5, 0.9, np.nan, 0.4])
    finite = values[np.isfinite(values)]
    mean, low, high = mean_ci(values, 0.95)
    expected = stats.t.interval(0.95, finite.size - 1, loc=finite.mean(), scale=stats.sem(finite))
    assert mean == pytest.approx(finite.mean())
    assert (low, high) == pytest.approx(expected)
    one = mean_ci(np.array([3.0]))
    assert one[0] == 3.0 and np.isnan(one[1]) and np.isnan(one[2])
    assert all(np.isnan(v) for v in mean_ci(np.array([np.nan])))


def test_stratified_bootstrap_resamples_runs_within_each_task() -> None:
    # Task 0 scores are all 0 and task 1 scores all 100: a stratified resample always holds as many
    # of each, so the mean of every resample is exactly 50; an unstratified one would vary.
    scores = np.stack([np.zeros(6), np.full(6, 100.0)], axis=1)

    def flat_mean(batch: np.ndarray, axis: int) -> np.ndarray:
        return batch.reshape(batch.shape[0], -1).mean(axis=-1)

    low, high = stratified_bootstrap_ci(scores, np.random.default_rng(0), statistic=flat_mean, reps=500)
    assert low == high == 50.0


def test_stratified_bootstrap_is_reproducible_and_covers_the_iqm() -> None:
    scores = np.random.default_rng(3).normal(1.0, 0.3, size=(10, 1))
    first = stratified_bootstrap_ci(scores, np.random.default_rng(7), reps=2000)
    again = stratified_bootstrap_ci(scores, np.random.default_rng(7), reps=2000)
    assert first == again
    assert first[0] < iqm(scores) < first[1]
    assert all(np.isnan(v) for v in stratified_bootstrap_ci(scores[:1], np.random.default_rng(0)))
    with pytest.raises(ValueError, match="runs, tasks"):
        stratified_bootstrap_ci(np.zeros((2, 2, 2)), np.random.default_rng(0))


def test_trace_means_skip_steps_that_every_episode_ended_before() -> None:
    import warnings

    from swarm_marl.benchmark.stats import column_means

    table = np.array([[1.0, 2.0, np.nan], [3.0, np.nan, np.nan]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        means = column_means(table)
    np.testing.assert_array_equal(means, [2.0, 2.0, np.nan])


def _raw_rows(cells: dict[tuple[str, str, int], list[float]]) -> pd.DataFrame:
    """Raw rows of metric "return" for (algorithm, scenario, seed) -> episode values, train "t"."""
    from swarm_marl.benchmark.rows import RAW_COLUMNS

    rows = [
        ("s", label, "decentralised", "t", scenario, seed, episode, 1_000_000 + episode, "return", value, "0", "c")
        for (label, scenario, seed), values in cells.items()
        for episode, value in enumerate(values)
    ]
    return pd.DataFrame(rows, columns=list(RAW_COLUMNS))


def test_the_aggregate_over_scenarios_is_the_iqm_of_the_seed_by_scenario_matrix() -> None:
    from swarm_marl.benchmark.scores import aggregate_over_scenarios

    rng = np.random.default_rng(3)
    cells = {
        (label, scenario, seed): list(rng.normal(offset + 10 * k, 1.0, size=2))
        for label, offset in (("a", 0.0), ("b", 5.0))
        for k, scenario in enumerate(("x", "y"))
        for seed in range(5)
    }
    cells[("a", "z", 0)] = [100.0, 100.0]  # only "a" was evaluated on z: z is not a shared task
    del cells[("b", "y", 4)]  # b's seed 4 lacks scenario y: it drops out of b's matrix
    table = aggregate_over_scenarios(_raw_rows(cells), reps=500, seed=0).set_index("algorithm")
    assert list(table["scenarios"]) == ["x+y", "x+y"]
    for label, seeds in (("a", 5), ("b", 4)):
        matrix = np.array([[np.mean(cells[(label, sc, s)]) for sc in ("x", "y")] for s in range(seeds)])
        row = table.loc[label]
        assert row["n_seeds"] == seeds and row["n_scenarios"] == 2
        assert row["iqm"] == pytest.approx(stats.trim_mean(matrix.ravel(), 0.25))
        assert row["mean"] == pytest.approx(matrix.mean())
        assert row["iqm_low"] <= row["iqm"] <= row["iqm_high"]
    # One shared scenario is no aggregate.
    only_x = {key: value for key, value in cells.items() if key[1] == "x"}
    assert aggregate_over_scenarios(_raw_rows(only_x), reps=50).empty
