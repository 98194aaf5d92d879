"""The definitions behind the README's reproduction numbers (``benchmarks/paper_claims.py``), on
curves whose answer is known by hand."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "paper_claims.py"
spec = importlib.util.spec_from_file_location("paper_claims", SCRIPT)
assert spec is not None and spec.loader is not None
claims = importlib.util.module_from_spec(spec)
spec.loader.exec_module(claims)


def test_convergence_is_the_first_episode_whose_running_mean_covers_90_percent_of_the_rise() -> None:
    returns = np.r_[np.zeros(20), np.ones(40)]
    # The 10-episode window ending at episode 28 holds episodes 19..28: nine ones, mean 0.9.
    assert claims.convergence_episode(returns) == 28
    assert claims.convergence_episode(-returns) == 28  # a falling return converges the same way


def test_force_overshoot_is_how_far_the_curve_passes_its_final_value() -> None:
    falling_with_dip = np.r_[np.ones(20), np.full(20, -0.2), np.zeros(30)]
    assert claims.force_overshoot(falling_with_dip) == pytest.approx(0.2)
    assert claims.force_overshoot(np.linspace(1.0, 0.0, 50)) == 0.0
    rising_with_peak = np.r_[np.zeros(20), np.full(20, 1.5), np.ones(30)]
    assert claims.force_overshoot(rising_with_peak) == pytest.approx(0.5)


def test_force_roughness_is_the_mean_step_change_over_the_range() -> None:
    assert claims.force_roughness(np.tile([0.0, 1.0], 20)) == pytest.approx(1.0)
    assert claims.force_roughness(np.linspace(0.0, 1.0, 11)) == pytest.approx(0.1)
    assert claims.force_roughness(np.ones(10)) == 0.0


def test_flocking_episode_is_the_first_whose_running_mean_polarisation_reaches_0_95() -> None:
    polarisation = np.r_[np.full(15, 0.1), np.ones(30)]
    # The window ending at episode 23 holds 15..23 (nine ones) and episode 14 (0.1): mean 0.91.
    # The window ending at episode 24 holds only ones.
    assert claims.flocking_episode(polarisation) == 24
    assert claims.flocking_episode(np.full(40, 0.94)) is None


def test_ordered_episodes_counts_the_episodes_with_a_time_to_order() -> None:
    import pandas as pd

    raw = pd.DataFrame(
        {
            "algorithm": ["a", "a", "a", "b", "a"],
            "metric": ["time_to_order", "time_to_order", "time_to_order", "time_to_order", "return"],
            "value": [120.0, np.nan, 300.0, 50.0, 1.0],
        }
    )
    assert claims.ordered_episodes(raw, "a") == "2/3"
