"""Cases whose answer is known by hand: single bonds, rigid translation, symmetries."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_marl import aes_flock_v0
from swarm_marl.config import AESFlockConfig
from swarm_marl.core import build_lattice, initial_state, make_state, metrics, step, unit_spring_forces
from swarm_marl.core.observations import centralised_image, local_observations
from swarm_marl.envs.centralised import AESFlockCentralisedEnv


def two_robot_lattice():
    config = AESFlockConfig(n_robots=2, position_noise=0.0)
    return config, build_lattice(config)


def test_one_stretched_bond_pulls_its_robots_together_along_the_bond():
    _config, lattice = two_robot_lattice()
    # Rest length 5, stretched to 7 along x: |f| = (k / l)(d - l) = (1/5) * 2 = 0.4 towards the other.
    state = make_state(np.array([[[0.0, 0.0], [7.0, 0.0]]]), np.zeros((1, 2)), lattice)
    np.testing.assert_allclose(state.unit_forces[0], [[0.4, 0.0], [-0.4, 0.0]], atol=1e-15)
    # A compressed bond pushes them apart.
    state = make_state(np.array([[[0.0, 0.0], [0.0, 4.0]]]), np.zeros((1, 2)), lattice)
    np.testing.assert_allclose(state.unit_forces[0], [[0.0, -0.2], [0.0, 0.2]], atol=1e-15)


def test_stretched_bond_moves_robots_facing_each_other_closer():
    config, lattice = two_robot_lattice()
    state = make_state(np.array([[[0.0, 0.0], [7.0, 0.0]]]), np.array([[0.0, np.pi]]), lattice)
    after = step(state, np.array([1.0, 1.0, 0.1]), lattice, config, np.random.default_rng(0))
    # Force along each heading is +0.4: each robot advances h (v0 + alpha 0.4) = 0.06 towards the other.
    np.testing.assert_allclose(after.positions[0], [[0.06, 0.0], [6.94, 0.0]], atol=1e-12)
    np.testing.assert_allclose(after.headings[0], [0.0, np.pi], atol=1e-12)  # no torque along the bond


def test_force_across_the_heading_turns_the_robot():
    config, lattice = two_robot_lattice()
    # Robot 0 points along +x, its neighbour is stretched away along +y: force (0, 0.4) is to its left.
    state = make_state(np.array([[[0.0, 0.0], [0.0, 7.0]]]), np.array([[0.0, 0.0]]), lattice)
    after = step(state, np.array([1.0, 2.0, 0.0]), lattice, config, np.random.default_rng(0))
    assert after.headings[0, 0] == pytest.approx(2.0 * 0.4)  # h * beta * (g . n_perp)


@pytest.mark.parametrize("kind", ["square", "hex"])
def test_aligned_stress_free_lattice_translates_rigidly_at_v0(kind):
    config = AESFlockConfig(n_robots=49, lattice=kind, position_noise=0.0)
    lattice = build_lattice(config)
    heading = 0.7
    state = make_state(lattice.nominal_positions[None], np.full((1, 49), heading), lattice)
    assert np.abs(state.unit_forces).max() < 1e-12
    gains = np.array([1.0, 4.0, 0.1])
    for _ in range(200):
        state = step(state, gains, lattice, config, np.random.default_rng(0))
    shift = 200 * config.v0 * np.array([np.cos(heading), np.sin(heading)])
    np.testing.assert_allclose(state.positions[0], lattice.nominal_positions + shift, atol=1e-10)
    assert metrics.polarisation(state.headings)[0] == pytest.approx(1.0, abs=1e-12)
    assert metrics.mean_abs_strain(state.positions, lattice)[0] < 1e-12


def test_with_equal_gains_the_forces_sum_to_zero():
    config = AESFlockConfig(n_robots=64, position_noise=1.5)
    lattice = build_lattice(config)
    state = initial_state(lattice, config, np.random.default_rng(2), batch_size=4)
    assert np.abs(state.unit_forces.sum(axis=1)).max() < 1e-12
    for _ in range(20):
        state = step(state, np.array([0.7, 2.0, 0.05]), lattice, config, np.random.default_rng(1))
    assert np.abs(state.unit_forces.sum(axis=1)).max() < 1e-12


def rotation(angle: float) -> np.ndarray:
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


def test_forces_are_unchanged_by_translation_and_rotate_with_the_swarm():
    config = AESFlockConfig(n_robots=36, position_noise=1.0)
    lattice = build_lattice(config)
    positions = initial_state(lattice, config, np.random.default_rng(4)).positions
    forces = unit_spring_forces(positions, lattice)
    np.testing.assert_allclose(unit_spring_forces(positions + [123.4, -56.7], lattice), forces, atol=1e-11)
    turn = rotation(0.9)
    np.testing.assert_allclose(unit_spring_forces(positions @ turn.T, lattice), forces @ turn.T, atol=1e-12)


def test_per_robot_observations_are_invariant_to_translation_and_rotation():
    config = AESFlockConfig(n_robots=36, position_noise=1.0)
    lattice = build_lattice(config)
    state = initial_state(lattice, config, np.random.default_rng(4))
    angle = 1.3
    moved = make_state(state.positions @ rotation(angle).T + [40.0, -7.0], state.headings + angle, lattice)

    def observe(s):
        return local_observations(s.positions, s.headings, s.unit_forces, lattice, 0.0, 1.0, np.random.default_rng(0))

    np.testing.assert_allclose(observe(moved), observe(state), atol=1e-5)


def test_centralised_observation_is_invariant_to_translation():
    config = AESFlockConfig(n_robots=100)
    lattice = build_lattice(config)
    state = initial_state(lattice, config, np.random.default_rng(8))
    image = centralised_image(state.positions, state.headings, lattice)
    shifted = centralised_image(state.positions + [500.0, -300.0], state.headings, lattice)
    np.testing.assert_allclose(shifted, image, atol=1e-5)


def test_envs_report_the_same_physics_for_the_same_seed_and_gains():
    """Both adapters drive the one core: the same seed and gains give the same trajectory."""
    central = AESFlockCentralisedEnv(n_robots=25)
    per_robot = aes_flock_v0.parallel_env(n_robots=25)
    central.reset(seed=9)
    per_robot.reset(seed=9)
    action = np.array([0.4, 0.3, 0.8], dtype=np.float32)
    for _ in range(50):
        _, reward, *_ = central.step(action)
        _, rewards, *_ = per_robot.step({agent: action for agent in per_robot.agents})
    np.testing.assert_array_equal(central.positions, per_robot.positions)
    assert rewards["robot_0"] == reward
