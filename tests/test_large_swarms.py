"""Large swarms (N = 10^4, 10^5) and the batched driver's bitwise equality with the core's step."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import _kernels, build_lattice, dynamics, initial_state, make_state, metrics
from swarm_marl.core.backends import numba_batched
from swarm_marl.core.observations import centralised_image, local_observations
from swarm_marl.vector import BatchedSwarms


def run_both(config: AESFlockConfig, batch: int, steps: int, per_robot: bool, threshold: int | None) -> None:
    """numba_batched.step_in_place against dynamics.step, bitwise, with random gains and noise."""
    lattice = build_lattice(config)
    stencil = numba_batched.BondStencil(lattice)
    state = initial_state(lattice, config, np.random.default_rng(0), batch)
    positions, headings, cache, forces = numba_batched.in_place_copies(state.positions, state.headings, state.unit_forces)
    active = np.ones(batch, dtype=bool)
    rng = np.random.default_rng(1)
    bounds = np.array([2.0, 5.0, 0.2])
    for _ in range(steps):
        gains = rng.uniform(0, 1, (batch, config.n_robots if per_robot else 1, 3)) * bounds
        noise_rng = np.random.default_rng(rng.integers(2**32))
        state = dynamics.step(state, gains, lattice, config, noise_rng)
        angles, eps = dynamics.draw_step_noise(config, np.random.default_rng(noise_rng.bit_generator.seed_seq),
                                               batch, config.n_robots)
        numba_batched.step_in_place(positions, headings, cache, forces, gains, angles, eps,
                                    dynamics.step_params(config), config.substeps, lattice, stencil, active, threshold)
    np.testing.assert_array_equal(positions, state.positions)
    np.testing.assert_array_equal(headings, state.headings)
    np.testing.assert_array_equal(forces, state.unit_forces)
    np.testing.assert_array_equal(cache[..., 0], np.cos(headings))
    np.testing.assert_array_equal(cache[..., 1], np.sin(headings))


@pytest.mark.parametrize(
    ("options", "batch", "steps", "per_robot", "threshold"),
    [
        ({}, 6, 120, False, None),  # serial, per-swarm fused pass
        ({}, 6, 60, True, 0),  # threads over swarms
        ({"n_robots": 37, "lattice": "hex", "sensing_noise": 0.1, "heading_noise": 0.1, "substeps": 3}, 4, 100, True, None),
        ({"n_robots": 30, "integrator": "explicit", "max_speed": 0.05, "max_turn_rate": 0.2}, 3, 100, False, None),
        ({"n_robots": 9000, "heading_noise": 0.05}, 2, 8, False, 0),  # threads split one swarm's robots
    ],
)
def test_batched_driver_is_bitwise_the_core_step(options, batch, steps, per_robot, threshold) -> None:
    run_both(AESFlockConfig(**options), batch, steps, per_robot, threshold)


def test_bond_storage_is_linear_in_n() -> None:
    small, large = build_lattice(AESFlockConfig(n_robots=10_000)), build_lattice(AESFlockConfig(n_robots=40_000))
    for lattice in (small, large):  # 4 bonds per robot (right, up, two diagonals) less the boundary
        assert 3.9 * lattice.n_robots < lattice.bonds.shape[0] < 4 * lattice.n_robots
    assert large.neighbours.shape == (40_000, 8)
    stencil = numba_batched.BondStencil(large)
    np.testing.assert_array_equal(stencil.offsets, [1, 199, 200, 201])  # side - 1, side, side + 1
    assert np.count_nonzero(stencil.weight) == large.bonds.shape[0]


@pytest.mark.parametrize("n", [10_000, 100_000])
def test_aligned_stress_free_lattice_translates_rigidly(n: int) -> None:
    """At the nominal lattice every force is zero, and an aligned swarm moves as one body at v0."""
    config = AESFlockConfig(n_robots=n)
    swarms = BatchedSwarms(config, 1)
    lattice = swarms.lattice
    heading = 0.7
    swarms.reset(positions=lattice.nominal_positions, headings=np.full(n, heading))
    assert np.abs(swarms.unit_forces).max() < 1e-12
    steps = 5
    for _ in range(steps):
        outcome = swarms.step(np.array([[1.0, 0.5, 1.0]]))
    expected = lattice.nominal_positions + steps * config.v0 * np.array([np.cos(heading), np.sin(heading)])
    np.testing.assert_allclose(swarms.positions[0], expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(swarms.headings[0], heading, rtol=0, atol=1e-12)
    results = outcome.results[0]
    assert results["polarisation"] == pytest.approx(1.0, abs=1e-12)
    assert results["mean_abs_strain"] < 1e-12
    assert not results["terminated"] and not results["truncated"]
    # per-robot observations at N: every bonded slot has zero strain; the image is finite and in bounds
    observations = local_observations(swarms.positions, swarms.headings, swarms.unit_forces, lattice, 0.0, 1.0,
                                      np.random.default_rng(0))
    degree = lattice.slot_mask.sum(axis=1)
    np.testing.assert_array_equal(observations[0, :, 0:48:6].sum(axis=1), degree)
    assert np.abs(observations[0, :, 5:48:6]).max() < 1e-6
    image = centralised_image(swarms.positions, swarms.headings, lattice)
    assert image.shape == (1, 3, lattice.side, lattice.side) and np.isfinite(image).all()


def test_random_start_at_100k_steps_and_observes_like_the_core() -> None:
    config = AESFlockConfig(n_robots=100_000, sensing_noise=0.05, heading_noise=0.05)
    swarms = BatchedSwarms(config, 1)
    swarms.seed(0)
    swarms.reset()
    rng = np.random.default_rng(0)
    state = initial_state(swarms.lattice, config, rng, 1)
    for _ in range(3):
        swarms.step(np.array([[0.8, 0.5, 0.5]]))
        state = dynamics.step(state, np.array([[[0.8, 2.0, 0.05]]]), swarms.lattice, config, rng)
    np.testing.assert_array_equal(swarms.positions, state.positions)
    observations = swarms.local_observations()
    expected = local_observations(state.positions, state.headings, state.unit_forces, swarms.lattice,
                                  config.sensing_noise, config.substep_length, rng)
    np.testing.assert_array_equal(observations, expected)
    fresh = make_state(state.positions, state.headings, swarms.lattice)
    np.testing.assert_array_equal(fresh.unit_forces, swarms.unit_forces)
    assert metrics.polarisation(swarms.headings)[0] == _kernels.polarisation(state.headings)[0]
