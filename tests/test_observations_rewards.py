"""Observation layouts and the reward formulas, checked entry by entry on small hand-made swarms."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_marl import aes_flock_v0
from swarm_marl.config import PRESETS, AESFlockConfig
from swarm_marl.core import build_lattice
from swarm_marl.core.observations import centralised_image
from swarm_marl.envs.centralised import AESFlockCentralisedEnv


def test_local_observation_layout_for_a_two_robot_swarm():
    env = aes_flock_v0.parallel_env(n_robots=2)
    # Robot 0 at the origin facing +y; robot 1 at (6, 0) facing -x: a bond stretched by 20 %.
    observations, _ = env.reset(
        seed=0, options={"positions": np.array([[0.0, 0.0], [6.0, 0.0]]), "headings": np.array([np.pi / 2, np.pi])}
    )
    degree = env.lattice.max_degree
    assert degree == 1
    first = observations["robot_0"]
    # Neighbour at (6, 0): in robot 0's frame (forward = +y, left = -x) it is 0 forward, -6 left.
    np.testing.assert_allclose(first[:6], [1.0, 0.0, -6.0, np.cos(np.pi / 2), np.sin(np.pi / 2), 0.2], atol=1e-6)
    # Unit-stiffness force on robot 0: (1/5)(6 - 5) = 0.2 towards +x = 0.2 to its right (left = -0.2).
    np.testing.assert_allclose(first[6:], [0.0, -0.2], atol=1e-6)
    second = observations["robot_1"]
    # Robot 1 faces -x: robot 0 at (-6, 0) relative is 6 forward; heading difference -pi/2.
    np.testing.assert_allclose(second[:6], [1.0, 6.0, 0.0, 0.0, -1.0, 0.2], atol=1e-6)
    np.testing.assert_allclose(second[6:], [0.2, 0.0], atol=1e-6)


def test_padding_slots_are_zero_and_flagged():
    env = aes_flock_v0.parallel_env(n_robots=9)
    observations, _ = env.reset(seed=1)
    corner = observations["robot_0"].reshape(-1)[: 6 * 8].reshape(8, 6)
    assert corner[:, 0].sum() == 3  # a corner of the 3x3 grid has 3 bonds (right, up, diagonal)
    np.testing.assert_array_equal(corner[3:], 0.0)
    centre = observations["robot_4"][: 6 * 8].reshape(8, 6)
    assert centre[:, 0].sum() == 8


def test_centralised_image_is_channelwise_zscored_in_lattice_cells():
    config = AESFlockConfig(n_robots=7)  # side 3, two empty cells
    lattice = build_lattice(config)
    rng = np.random.default_rng(0)
    positions = rng.normal(0, 10, (1, 7, 2))
    headings = rng.uniform(-np.pi, np.pi, (1, 7))
    image = centralised_image(positions, headings, lattice)
    assert image.shape == (1, 3, 3, 3) and image.dtype == np.float32
    for channel, values in enumerate([positions[0, :, 0], positions[0, :, 1], headings[0]]):
        expected = (values - values.mean()) / (values.std() + 1e-6)
        np.testing.assert_allclose(image[0, channel].reshape(-1)[:7], expected, rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(image[0, channel].reshape(-1)[7:], 0.0)
    four = centralised_image(positions, headings, lattice, channels=4)
    np.testing.assert_allclose(four[0, 2].reshape(-1)[:7], np.cos(headings[0]), atol=1e-6)
    np.testing.assert_allclose(four[0, 3].reshape(-1)[:7], np.sin(headings[0]), atol=1e-6)


@pytest.mark.parametrize("preset", ["ddpg", "trpo"])
def test_team_reward_follows_the_documented_formula(preset):
    env = AESFlockCentralisedEnv(n_robots=16, preset=preset)
    _, info = env.reset(seed=3)
    weights = PRESETS[preset]
    previous_force = info["mean_force"]  # at unit stiffness before the first step
    assert previous_force == info["mean_force_unit"]
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = rng.random(3)
        _, reward, _, _, info = env.step(action)
        gains = action * np.array(weights.action_bounds)
        # F at the applied k equals k times F at unit stiffness when all robots share k.
        assert info["mean_force"] == pytest.approx(gains[0] * info["mean_force_unit"], rel=1e-12)
        expected = (
            -weights.w_force * info["mean_force"]
            + weights.w_polarisation * info["polarisation"]
            + weights.w_force_change * (previous_force - info["mean_force"])
            + weights.w_action * action.mean()
        )
        assert reward == pytest.approx(expected, rel=1e-12, abs=1e-12)
        terms = ("reward_force", "reward_polarisation", "reward_force_change", "reward_action")
        assert sum(info[k] for k in terms) == pytest.approx(reward) and info["reward_total"] == reward
        previous_force = info["mean_force"]


def test_local_reward_uses_each_robots_own_force_and_neighbourhood():
    env = aes_flock_v0.parallel_env(n_robots=2, reward_mode="local")
    env.reset(seed=0, options={"positions": np.array([[0.0, 0.0], [7.0, 0.0]]), "headings": np.array([0.0, 0.0])})
    actions = {"robot_0": np.array([1.0, 0.0, 0.0]), "robot_1": np.array([0.0, 0.0, 0.0])}
    _, rewards, _, _, _ = env.step(actions)
    # No motion (beta = alpha = 0 except v0): robot 0 has k = 1, |f| = 0.4 before and after at unit
    # stiffness; robot 1 has k = 0 so its force term is 0. Both see alignment 1.
    forces = np.linalg.norm(env.forces, axis=1)
    assert forces[1] == 0.0 and forces[0] == pytest.approx(0.4, rel=1e-3)
    w = PRESETS["ddpg"]
    expected_0 = -w.w_force * forces[0] + w.w_polarisation * 1.0 + w.w_force_change * (0.4 - forces[0])
    assert rewards["robot_0"] == pytest.approx(expected_0)
    assert rewards["robot_1"] == pytest.approx(w.w_polarisation + w.w_force_change * 0.4)


def test_team_rewards_are_shared_by_every_robot():
    env = aes_flock_v0.parallel_env(n_robots=9)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    _, rewards, _, _, infos = env.step({agent: rng.random(3) for agent in env.agents})
    assert len(set(rewards.values())) == 1
    assert rewards["robot_0"] == infos["robot_0"]["reward_total"]
