"""Each metric on a configuration whose value is known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import build_lattice, make_state, metrics


def test_polarisation_of_aligned_opposed_and_evenly_spread_headings():
    assert metrics.polarisation(np.full((1, 10), 2.0))[0] == pytest.approx(1.0)
    assert metrics.polarisation(np.array([[0.0, np.pi]]))[0] == pytest.approx(0.0, abs=1e-15)
    spread = np.linspace(-np.pi, np.pi, 12, endpoint=False)[None]
    assert metrics.polarisation(spread)[0] == pytest.approx(0.0, abs=1e-14)
    # Two robots at right angles: |(1 + i)/2| = 1/sqrt(2).
    assert metrics.polarisation(np.array([[0.0, np.pi / 2]]))[0] == pytest.approx(2**-0.5)


def test_polarisation_is_per_swarm():
    values = metrics.polarisation(np.array([[0.0, 0.0], [0.0, np.pi]]))
    np.testing.assert_allclose(values, [1.0, 0.0], atol=1e-15)


def test_mean_force_magnitude_with_and_without_stiffness():
    forces = np.array([[[3.0, 4.0], [0.0, 0.0], [0.0, -1.0], [6.0, 8.0]]])
    assert metrics.mean_force_magnitude(forces)[0] == pytest.approx((5 + 0 + 1 + 10) / 4)
    assert metrics.mean_force_magnitude(forces, np.array([[2.0]]))[0] == pytest.approx(8.0)
    per_robot = np.array([[1.0, 5.0, 3.0, 0.5]])
    assert metrics.mean_force_magnitude(forces, per_robot)[0] == pytest.approx((5 + 0 + 3 + 5) / 4)


def test_mean_abs_strain_of_a_uniformly_stretched_lattice():
    config = AESFlockConfig(n_robots=16, position_noise=0.0)
    lattice = build_lattice(config)
    assert metrics.mean_abs_strain(lattice.nominal_positions[None], lattice)[0] == pytest.approx(0.0, abs=1e-15)
    # Scaling every position by 1.1 stretches every bond by 10 %.
    assert metrics.mean_abs_strain(1.1 * lattice.nominal_positions[None], lattice)[0] == pytest.approx(0.1)


def test_milling_order_of_a_rotating_ring_and_of_a_translating_one():
    angles = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=-1)[None] * 10 + 3.0
    tangent = (angles + np.pi / 2)[None]
    assert metrics.milling_order(ring, tangent)[0] == pytest.approx(1.0)
    assert metrics.milling_order(ring, np.zeros((1, 20)))[0] == pytest.approx(0.0, abs=1e-14)


def test_radius_of_gyration_of_a_square():
    square = np.array([[[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]]) + 10.0
    assert metrics.radius_of_gyration(square)[0] == pytest.approx(np.sqrt(2.0))


def test_connected_components_and_largest_fraction():
    # Two clusters of 3 and 1 isolated robot; cut-off 7.1.
    positions = np.array([[[0, 0], [5, 0], [10, 0], [100, 0], [105, 0], [110, 0], [500, 500]]], dtype=float)
    count, largest = metrics.connected_components(positions, 7.1)
    assert count[0] == 3
    assert largest[0] == pytest.approx(3 / 7)
    # The edge rule is strict: robots exactly at the cut-off are not connected.
    count, _ = metrics.connected_components(np.array([[[0.0, 0.0], [7.1, 0.0]]]), 7.1)
    assert count[0] == 2


def test_min_pairwise_distance():
    positions = np.array([[[0.0, 0.0], [3.0, 4.0], [10.0, 0.0], [10.0, 0.5]]])
    assert metrics.min_pairwise_distance(positions)[0] == pytest.approx(0.5)


def test_time_to_order():
    series = np.array([0.1, 0.96, 0.5, 0.95, 0.97, 0.99])
    assert metrics.time_to_order(series) == 3  # ordered from step 3 to the end
    assert metrics.time_to_order(np.array([0.99, 0.99])) == 0
    assert metrics.time_to_order(np.array([0.99, 0.5])) == -1  # ends disordered: never ordered
    np.testing.assert_array_equal(metrics.time_to_order(np.stack([series, np.ones(6)])), [3, 0])


def test_bond_strains_are_per_bond():
    config = AESFlockConfig(n_robots=2, position_noise=0.0)
    lattice = build_lattice(config)
    state = make_state(np.array([[[0.0, 0.0], [6.0, 0.0]]]), np.zeros((1, 2)), lattice)
    np.testing.assert_allclose(metrics.bond_strains(state.positions, lattice), [[0.2]])
