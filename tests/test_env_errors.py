"""Bad input gets a clear error, and a rejected call leaves the env usable and unchanged."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import swarm_marl
from swarm_marl import aes_flock_v0
from swarm_marl.envs.centralised import AESFlockCentralisedEnv
from swarm_marl.vector import AESFlockSB3VecEnv, AESFlockVectorEnv


def snapshot(env):
    return env.positions.copy(), env.headings.copy(), env.forces.copy()


def assert_unchanged(env, before):
    for a, b in zip(before, snapshot(env)):
        np.testing.assert_array_equal(a, b)


@pytest.fixture
def parallel():
    env = aes_flock_v0.parallel_env(n_robots=9)
    env.reset(seed=0)
    return env


def good_actions(env):
    return {agent: np.full(3, 0.5, dtype=np.float32) for agent in env.agents}


def test_nan_action_names_the_robot_and_value(parallel):
    before = snapshot(parallel)
    actions = good_actions(parallel)
    actions["robot_4"] = np.array([0.1, np.nan, 0.2])
    with pytest.raises(ValueError, match=r"robot_4.*nan"):
        parallel.step(actions)
    assert_unchanged(parallel, before)
    actions["robot_4"] = np.array([0.1, 0.2, np.inf])
    with pytest.raises(ValueError, match=r"robot_4.*inf"):
        parallel.step(actions)
    parallel.step(good_actions(parallel))  # still usable


def test_missing_and_unknown_agent_keys_are_listed(parallel):
    before = snapshot(parallel)
    actions = good_actions(parallel)
    del actions["robot_2"]
    actions["robot_99"] = np.zeros(3)
    with pytest.raises(ValueError, match=r"missing \['robot_2'\], unknown \['robot_99'\]"):
        parallel.step(actions)
    assert_unchanged(parallel, before)


def test_wrong_action_shape_is_rejected(parallel):
    actions = good_actions(parallel)
    actions["robot_1"] = np.zeros(4)
    with pytest.raises(ValueError, match=r"shape \(3,\).*robot_1"):
        parallel.step(actions)
    with pytest.raises(ValueError, match="dict"):
        parallel.step(np.zeros((9, 3)))


@pytest.mark.parametrize(
    "rows",
    [
        [np.zeros((1, 3))] * 9,  # every row 2-D: stacks to (9, 1, 3), not nine (3,) actions
        [np.zeros((3, 1))] * 9,
        [np.zeros(2), np.zeros(4)] + [np.zeros(3)] * 7,  # ragged rows with the right total length
        [0.5] * 9,
        [np.zeros(3)] * 8 + [np.zeros((1, 3))],
    ],
    ids=["all-1x3", "all-3x1", "ragged", "scalars", "one-1x3"],
)
def test_every_malformed_action_layout_is_rejected_and_leaves_the_env_unchanged(parallel, rows):
    before = snapshot(parallel)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        parallel.step(dict(zip(parallel.agents, rows, strict=True)))
    assert_unchanged(parallel, before)


def test_actions_of_any_numeric_type_step_like_float64_arrays():
    """Lists, float32 and int rows are the same actions as their float64 arrays."""
    rng = np.random.default_rng(3)
    values = rng.integers(0, 2, size=(9, 3))
    layouts = [
        lambda row: row.astype(np.float64),
        lambda row: row.astype(np.float32),
        lambda row: row.astype(np.int64),
        lambda row: row.tolist(),
    ]

    def stepped(layout):
        env = aes_flock_v0.parallel_env(n_robots=9)
        env.reset(seed=0)
        for _ in range(5):
            env.step({agent: layout(values[i]) for i, agent in enumerate(env.agents)})
        return env

    reference = snapshot(stepped(layouts[0]))
    for layout in layouts[1:]:
        assert_unchanged(stepped(layout), reference)  # the same state as the float64 run


def test_out_of_box_actions_are_clipped_and_counted(parallel):
    actions = good_actions(parallel)
    actions["robot_0"] = np.array([-0.5, 1.5, 0.5])
    actions["robot_3"] = np.array([2.0, 0.5, 0.5])
    _, _, _, _, infos = parallel.step(actions)
    assert infos["robot_0"]["n_clipped_actions"] == 3
    # Clipping really happened: robot 0's k became 0, so it feels no force at the applied gains.
    np.testing.assert_array_equal(parallel.forces[0], [0.0, 0.0])


def test_centralised_bad_actions():
    env = AESFlockCentralisedEnv(n_robots=9)
    env.reset(seed=0)
    before = snapshot(env)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([0.5, np.nan, 0.5]))
    assert_unchanged(env, before)
    _, _, _, _, info = env.step(np.array([1.5, 0.5, -1.0]))
    assert info["n_clipped_actions"] == 2
    assert info["mean_gains"] == pytest.approx([1.0, 2.0, 0.0])


def test_step_before_reset_and_after_the_end_raise_reset_needed():
    env = aes_flock_v0.parallel_env(n_robots=4, max_cycles=2)
    with pytest.raises(ResetNeeded):
        env.step({})
    env.reset(seed=0)
    env.step(good_actions(env))
    env.step(good_actions(env))
    with pytest.raises(ResetNeeded):
        env.step({})
    central = AESFlockCentralisedEnv(n_robots=4, max_cycles=1)
    with pytest.raises(ResetNeeded):
        central.step(np.ones(3))
    central.reset(seed=0)
    central.step(np.ones(3))
    with pytest.raises(ResetNeeded):
        central.step(np.ones(3))
    with pytest.raises(ResetNeeded):  # gym.make's order enforcing agrees
        gym.make(swarm_marl.CENTRALISED_ENV_ID).step(np.ones(3))


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"n_robots": 1}, "n_robots"),
        ({"v0": float("nan")}, "v0"),
        ({"v0": -0.1}, "v0"),
        ({"dt": 0.0}, "dt"),
        ({"spacing": float("inf")}, "spacing"),
        ({"cutoff": 4.0}, "cutoff"),
        ({"substeps": 0}, "substeps"),
        ({"preset": "sac"}, "preset"),
        ({"lattice": "cubic"}, "lattice"),
        ({"integrator": "rk4"}, "integrator"),
        ({"sensing_noise": -1.0}, "sensing_noise"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"image_channels": 2}, "image_channels"),
        ({"reward_mode": "selfish"}, "reward_mode"),
        ({"state_format": "chw"}, "state_format"),
        ({"max_speed": 0.0}, "max_speed"),
    ],
)
def test_invalid_configuration_names_the_field_and_range(options, field):
    for factory in (aes_flock_v0.parallel_env, AESFlockCentralisedEnv):
        with pytest.raises(ValueError, match=rf"{field}=.*expected"):
            factory(**options)


@pytest.mark.parametrize(("options", "field"), [({"reward_mode": "local"}, "reward_mode"),
                                             ({"state_format": "flat"}, "state_format"),
                                             ({"state_format": "hwc"}, "state_format")])
def test_centralised_envs_reject_the_per_robot_only_options(options, field):
    for factory in (AESFlockCentralisedEnv, lambda **o: AESFlockVectorEnv(2, **o), lambda **o: AESFlockSB3VecEnv(2, **o)):
        with pytest.raises(ValueError, match=rf"{field}=.*invalid for the centralised env"):
            factory(n_robots=4, **options)
    aes_flock_v0.parallel_env(n_robots=4, **options)


def test_unknown_option_lists_the_accepted_ones():
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['n_robot'\].*n_robots"):
        aes_flock_v0.parallel_env(n_robot=10)
    with pytest.raises(ValueError, match="unknown option"):
        gym.make(swarm_marl.CENTRALISED_ENV_ID, presets="ddpg")


def test_cutoff_that_leaves_robots_without_bonds_fails_at_construction():
    # Nearest neighbours sit exactly one spacing apart on both lattices, so a cut-off at or below
    # the spacing leaves every robot without a bond.
    for lattice in ("square", "hex"):
        with pytest.raises(ValueError, match=r"cutoff=5.0 is invalid.*every robot has a bond"):
            aes_flock_v0.parallel_env(n_robots=5, lattice=lattice, cutoff=5.0)
        env = aes_flock_v0.parallel_env(n_robots=5, lattice=lattice, cutoff=5.0001)
        assert env.lattice.slot_mask.any(axis=1).all()


def test_reset_options_are_validated_and_set_the_exact_state():
    env = aes_flock_v0.parallel_env(n_robots=4)
    positions = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0], [5.0, 5.0]])
    headings = np.array([0.1, 0.2, -0.3, np.pi])
    env.reset(seed=0, options={"positions": positions, "headings": headings})
    np.testing.assert_array_equal(env.positions, positions)
    np.testing.assert_array_equal(env.headings, headings)
    np.testing.assert_allclose(env.forces, 0.0, atol=1e-15)  # the nominal lattice is stress-free
    with pytest.raises(ValueError, match=r"positions.*shape \(4, 2\)"):
        env.reset(options={"positions": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="headings.*finite"):
        env.reset(options={"headings": np.array([0.0, np.nan, 0.0, 0.0])})
    np.testing.assert_array_equal(env.positions, positions)  # a rejected reset changed nothing
    env.reset(seed=0, options={"unrelated": 1})  # other keys are ignored, as PettingZoo's api_test needs


def test_exposed_state_is_read_only():
    env = AESFlockCentralisedEnv(n_robots=4)
    env.reset(seed=0)
    for array in (env.positions, env.headings, env.forces):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0


def test_divergence_ends_the_episode_without_nan():
    # A swarm spread far beyond its lattice's size counts as diverged; the threshold is tiny here.
    env = AESFlockCentralisedEnv(n_robots=9, divergence_factor=1.001, position_noise=0.0)
    spread = env.lattice.nominal_positions * 1.01
    observation, _ = env.reset(seed=0, options={"positions": spread})
    observation, reward, terminated, truncated, info = env.step(np.ones(3))
    assert terminated and not truncated and info["diverged"]
    assert np.isfinite(observation).all() and np.isfinite(reward)
    with pytest.raises(ResetNeeded):
        env.step(np.ones(3))


def test_non_finite_state_keeps_the_last_finite_one():
    # Positions near the float limit overflow to inf in one step: the env keeps the last finite state.
    env = aes_flock_v0.parallel_env(n_robots=4, divergence_factor=1e300)
    huge = np.array([[0.0, 0.0], [1e308, 0.0], [0.0, 5.0], [5.0, 5.0]])
    env.reset(seed=0, options={"positions": huge, "headings": np.zeros(4)})
    before = env.positions.copy()
    observations, rewards, terminations, _, infos = env.step({a: np.ones(3) for a in env.agents})
    assert all(terminations.values()) and infos["robot_0"]["diverged"]
    np.testing.assert_array_equal(env.positions, before)
    assert all(np.isfinite(o).all() for o in observations.values())
    assert all(np.isfinite(r) for r in rewards.values())
