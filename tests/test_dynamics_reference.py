"""The compiled core against the naive reference in tests/reference.py.

The dynamics are chaotic while the swarm is disordered (rounding differences grow about 100x every
100 steps), so the disordered comparison runs 100 steps with a tight tolerance; whole episodes are
compared in an ordered regime, where errors do not grow.
"""

from __future__ import annotations

import numpy as np
import pytest
from reference import bonds_by_distance, reference_mean_force, reference_polarisation, reference_step, spring_forces

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import build_lattice, initial_state, metrics, step

#: Largest allowed absolute difference in positions/headings after a 100-step disordered run.
STEP_TOLERANCE = 1e-9


def reference_bonds(lattice, config):
    return bonds_by_distance([tuple(p) for p in lattice.nominal_positions.tolist()], config.cutoff)


def run_both(config: AESFlockConfig, gains_per_robot: np.ndarray, steps: int, seed: int):
    """Step core and reference side by side from the same start with identically seeded generators."""
    lattice = build_lattice(config)
    state = initial_state(lattice, config, np.random.default_rng(seed))
    positions, headings = state.positions[0].tolist(), state.headings[0].tolist()
    bonds = reference_bonds(lattice, config)
    core_rng, reference_rng = np.random.default_rng(seed + 1), np.random.default_rng(seed + 1)
    worst = 0.0
    for _ in range(steps):
        state = step(state, gains_per_robot[None], lattice, config, core_rng)
        positions, headings = reference_step(positions, headings, gains_per_robot.tolist(), bonds, config, reference_rng)
        worst = max(
            worst,
            float(np.abs(state.positions[0] - np.array(positions)).max()),
            float(np.abs(np.angle(np.exp(1j * (state.headings[0] - np.array(headings))))).max()),
        )
    return state, positions, headings, bonds, worst


def test_bond_graph_matches_brute_force_search():
    for lattice_kind in ("square", "hex"):
        config = AESFlockConfig(n_robots=37, lattice=lattice_kind)
        lattice = build_lattice(config)
        expected = {(i, j): rest for i, j, rest in reference_bonds(lattice, config)}
        found = {(int(i), int(j)): float(rest) for (i, j), rest in zip(lattice.bonds, lattice.rest_lengths)}
        assert found.keys() == expected.keys()
        assert all(found[key] == pytest.approx(expected[key], abs=1e-12) for key in expected)


def test_unit_forces_match_reference_on_jittered_lattice():
    config = AESFlockConfig(n_robots=50, position_noise=1.0)
    lattice = build_lattice(config)
    state = initial_state(lattice, config, np.random.default_rng(3))
    expected = spring_forces(state.positions[0].tolist(), reference_bonds(lattice, config), [1.0] * 50)
    np.testing.assert_allclose(state.unit_forces[0], np.array(expected), atol=1e-13, rtol=0)


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"integrator": "explicit"},
        {"substeps": 3},
        {"sensing_noise": 0.05, "heading_noise": 0.02},
        {"sensing_noise": 0.05, "heading_noise": 0.02, "substeps": 2, "lattice": "hex"},
        {"max_speed": 0.03, "max_turn_rate": 0.05},
    ],
    ids=["default", "explicit", "substeps", "noise", "noise-substeps-hex", "limits"],
)
def test_disordered_swarm_matches_reference_for_100_steps(options):
    config = AESFlockConfig(n_robots=30, **options)
    rng = np.random.default_rng(7)
    per_robot_gains = np.column_stack([rng.uniform(0, 2, 30), rng.uniform(0, 5, 30), rng.uniform(0, 0.1, 30)])
    state, positions, headings, bonds, worst = run_both(config, per_robot_gains, steps=100, seed=11)
    assert worst < STEP_TOLERANCE
    # The metrics agree with the naive formulas on the final state too.
    stiffness = per_robot_gains[:, 0]
    assert metrics.polarisation(state.headings)[0] == pytest.approx(reference_polarisation(headings), abs=1e-9)
    reference_forces = spring_forces(positions, bonds, stiffness.tolist())
    core_force = metrics.mean_force_magnitude(state.unit_forces, stiffness[None])[0]
    assert core_force == pytest.approx(reference_mean_force(reference_forces), abs=1e-9)


def test_ordered_regime_matches_reference_over_a_whole_episode():
    """Gains that flock (k=2, beta=1, alpha=0.1): the full 1000-step episode stays in agreement."""
    config = AESFlockConfig(n_robots=25, position_noise=0.2)
    lattice = build_lattice(config)
    start = initial_state(lattice, config, np.random.default_rng(5))
    aligned = np.full(25, 0.3) + np.random.default_rng(6).normal(0, 0.2, 25)
    gains = np.tile([2.0, 1.0, 0.1], (25, 1))
    state = type(start)(start.positions, aligned[None], start.unit_forces)
    positions, headings = start.positions[0].tolist(), aligned.tolist()
    bonds = reference_bonds(lattice, config)
    rng = np.random.default_rng(0)
    for _ in range(1000):
        state = step(state, gains[None], lattice, config, rng)
        positions, headings = reference_step(positions, headings, gains.tolist(), bonds, config, rng)
    assert metrics.polarisation(state.headings)[0] > 0.99  # it really is the ordered regime
    np.testing.assert_allclose(state.positions[0], np.array(positions), atol=1e-8, rtol=0)
    np.testing.assert_allclose(state.headings[0], np.array(headings), atol=1e-9, rtol=0)
