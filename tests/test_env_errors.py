"""Bad input gets a clear error, and a rejected call leaves the env usable and unchanged."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import swarm_marl
from swarm_marl import aes_flock_v0, aes_flock_v1
from swarm_marl.engine import validation
from swarm_marl.envs.aes_flock import AESFlockEnv
from swarm_marl.envs.centralised import AESFlockCentralisedEnv
from swarm_marl.vector import AESFlockSB3VecEnv, AESFlockVectorEnv


def snapshot(env):
    return env.positions.copy(), env.headings.copy(), env.forces.copy()


def assert_unchanged(env, before):
    for a, b in zip(before, snapshot(env)):
        np.testing.assert_array_equal(a, b)


@pytest.fixture(params=["v0", "v1"])
def parallel(request):
    """A reset per-robot env of each task (every bad-input test below runs on both)."""
    env = aes_flock_v0.parallel_env(n_robots=9) if request.param == "v0" else aes_flock_v1.parallel_env(n_robots=9)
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
    assert [info["mean_gain_k"], info["mean_gain_beta"], info["mean_gain_alpha"]] == pytest.approx([1.0, 2.0, 0.0])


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
        ({"task": "v2"}, "task"),
        ({"task": "v1", "preset": "ddpg"}, "preset"),
        ({"task": "v1", "preset": "trpo"}, "preset"),
    ],
)
def test_invalid_configuration_names_the_field_and_range(options, field):
    for factory in (AESFlockEnv, AESFlockCentralisedEnv):  # the classes: the v0 module would refuse task="v1" first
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
    env.reset(seed=0, options={"options": 1})  # the probe of PettingZoo's api_test is ignored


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
    # A speed near the float limit moves the robots to inf in one step: the env keeps the last finite state.
    env = aes_flock_v0.parallel_env(n_robots=4, v0=1e308, dt=10.0, divergence_factor=1e300)
    env.reset(seed=0, options={"headings": np.zeros(4)})
    before = env.positions.copy()
    observations, rewards, terminations, _, infos = env.step({a: np.ones(3) for a in env.agents})
    assert all(terminations.values()) and infos["robot_0"]["diverged"]
    np.testing.assert_array_equal(env.positions, before)
    assert all(np.isfinite(o).all() for o in observations.values())
    assert all(np.isfinite(r) for r in rewards.values())


# ------------------------------------------------------------------ rejected calls change nothing
NOISY = {"n_robots": 9, "sensing_noise": 0.2, "heading_noise": 0.05}  # so the generator's state shows
BAD_RESET_OPTIONS = [
    {"positions": np.zeros((3, 2))},
    {"headings": np.array([0.0] * 8 + [np.nan])},
    {"positions": np.full((9, 2), 2e12)},
    {"headings": np.zeros(9, dtype=complex)},
    {"positions": np.zeros((9, 2)), "heading": np.zeros(9)},
    [("positions", np.zeros((9, 2)))],
]
BAD_RESET_IDS = ["shape", "nan", "huge", "complex", "unknown-key", "not-a-dict"]


def parallel_trajectory(env, steps=4):
    rows = []
    for t in range(steps):
        observations, rewards, _, _, _ = env.step({a: np.full(3, 0.1 * (t + 1)) for a in env.agents})
        rows.append((np.stack(list(observations.values())), np.array(list(rewards.values())), env.positions.copy()))
    return rows


def assert_same_trajectories(first, second):
    for row_a, row_b in zip(first, second, strict=True):
        for a, b in zip(row_a, row_b, strict=True):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("options", BAD_RESET_OPTIONS, ids=BAD_RESET_IDS)
def test_rejected_reset_of_the_parallel_env_changes_nothing_not_even_the_generator(options):
    seen, fresh = aes_flock_v0.parallel_env(**NOISY), aes_flock_v0.parallel_env(**NOISY)
    for env in (seen, fresh):
        env.reset(seed=0)
        parallel_trajectory(env, steps=2)
    with pytest.raises((ValueError, TypeError)):
        seen.reset(seed=5, options=options)
    assert_same_trajectories(parallel_trajectory(seen), parallel_trajectory(fresh))


@pytest.mark.parametrize("options", BAD_RESET_OPTIONS, ids=BAD_RESET_IDS)
def test_rejected_reset_of_the_centralised_and_vector_envs_changes_nothing(options):
    def trajectory(env, actions):
        return [tuple(np.copy(v) for v in env.step(actions)[:2]) for _ in range(4)]

    seen, fresh = AESFlockCentralisedEnv(**NOISY), AESFlockCentralisedEnv(**NOISY)
    for env in (seen, fresh):
        env.reset(seed=0)
        env.step(np.full(3, 0.5))
    with pytest.raises((ValueError, TypeError)):
        seen.reset(seed=5, options=options)
    assert_same_trajectories(trajectory(seen, np.full(3, 0.3)), trajectory(fresh, np.full(3, 0.3)))

    seen, fresh = AESFlockVectorEnv(2, **NOISY), AESFlockVectorEnv(2, **NOISY)
    for env in (seen, fresh):
        env.reset(seed=0)
        env.step(np.full((2, 3), 0.5))
    with pytest.raises((ValueError, TypeError)):
        seen.reset(seed=5, options=options)
    assert_same_trajectories(trajectory(seen, np.full((2, 3), 0.3)), trajectory(fresh, np.full((2, 3), 0.3)))


def test_reset_options_must_be_a_dict_of_known_keys():
    env = aes_flock_v0.parallel_env(n_robots=4)
    with pytest.raises(ValueError, match=r"unknown reset option 'position'.*\['positions', 'headings', 'failures'\]"):
        env.reset(seed=0, options={"position": np.zeros((4, 2))})
    with pytest.raises(ValueError, match=r"reset options must be a dict or None, got list"):
        env.reset(seed=0, options=[np.zeros((4, 2))])
    central = AESFlockCentralisedEnv(n_robots=4)
    with pytest.raises(ValueError, match="unknown reset option 'reset_mask'"):  # a vector-env key
        central.reset(seed=0, options={"reset_mask": np.ones(1, dtype=bool)})
    with pytest.raises(ValueError, match="unknown reset option 'seed'"):
        AESFlockVectorEnv(2, n_robots=4).reset(options={"seed": 3})
    env.reset(seed=0, options={})  # empty and None are fine
    central.reset(seed=0, options=None)


def test_reset_positions_beyond_the_documented_magnitude_are_rejected():
    env = AESFlockCentralisedEnv(n_robots=4)
    nominal = env.lattice.nominal_positions
    env.reset(seed=0, options={"positions": nominal + 1e12 - 10.0})  # at the bound: accepted
    with pytest.raises(ValueError, match=r"options\['positions'\] must lie within \|x\|, \|y\| <= 1e\+12"):
        env.reset(seed=0, options={"positions": nominal - 1.1e12})


# -------------------------------------------------------------------------------------- dtypes
NON_NUMERIC = [
    np.array([True, False, True]),
    np.array([0.5, 0.5j, 0.5]),
    np.array(["0.5", "0.5", "0.5"]),
    ["0.5", "0.5", "0.5"],
    np.array([0.5, None, 0.5], dtype=object),
    np.array([0.5, 0.5, 0.5], dtype=object),  # numbers held as objects are refused too
]
NON_NUMERIC_IDS = ["bool", "complex", "str-array", "str-list", "object-none", "object-floats"]


@pytest.mark.parametrize("row", NON_NUMERIC, ids=NON_NUMERIC_IDS)
def test_non_numeric_actions_are_refused_naming_the_agent_not_cast(row, parallel):
    before = snapshot(parallel)
    actions = good_actions(parallel)
    actions["robot_6"] = row
    with pytest.raises(TypeError, match=r"action of robot_6 must be an array of numbers.*dtype"):
        parallel.step(actions)
    assert_unchanged(parallel, before)
    every = {agent: row for agent in parallel.agents}
    with pytest.raises(TypeError, match="action of robot_0 must be an array of numbers"):
        parallel.step(every)
    central = AESFlockCentralisedEnv(n_robots=9)
    central.reset(seed=0)
    with pytest.raises(TypeError, match="action must be an array of numbers"):
        central.step(row)
    vector = AESFlockVectorEnv(2, n_robots=9)
    vector.reset(seed=0)
    with pytest.raises(TypeError, match="actions must be an array of numbers"):
        vector.step(np.stack([row, row]))


def test_int_actions_are_the_same_as_float_ones_in_the_centralised_env():
    by_int, by_float = AESFlockCentralisedEnv(n_robots=9), AESFlockCentralisedEnv(n_robots=9)
    by_int.reset(seed=0)
    by_float.reset(seed=0)
    for action in ([1, 0, 1], [0, 1, 1]):
        observation, reward, _, _, _ = by_int.step(np.array(action, dtype=np.int64))
        expected, expected_reward, _, _, _ = by_float.step(np.array(action, dtype=np.float64))
        np.testing.assert_array_equal(observation, expected)
        assert reward == expected_reward


# ------------------------------------------------------------------------------------ AEC form
def aec_cycle(aec, value):
    for _ in aec.agents:
        aec.step(np.full(3, value, dtype=np.float32))
    return aec.unwrapped.positions.copy(), aec.last()[0].copy()


@pytest.mark.parametrize(
    ("agent_index", "bad", "error"),
    [
        (0, np.array([np.nan, 0.5, 0.5]), ValueError),
        (3, np.array([0.5, 0.5, np.inf]), ValueError),  # the last agent: the ParallelEnv would step here
        (1, np.zeros(4), ValueError),
        (2, np.array([0.5, None, 0.5], dtype=object), TypeError),
        (0, np.array([True, True, False]), TypeError),
    ],
    ids=["nan-first", "inf-last", "shape", "object", "bool"],
)
def test_aec_rejects_a_bad_action_at_its_own_step_and_stays_usable(agent_index, bad, error):
    seen, fresh = aes_flock_v0.env(n_robots=4, sensing_noise=0.1), aes_flock_v0.env(n_robots=4, sensing_noise=0.1)
    for aec in (seen, fresh):
        aec.reset(seed=0)
        aec_cycle(aec, 0.5)
    for _ in range(agent_index):
        seen.step(np.full(3, 0.3, dtype=np.float32))
    agent = seen.agent_selection
    assert agent == f"robot_{agent_index}"
    with pytest.raises(error, match=agent):
        seen.step(bad)
    assert seen.agent_selection == agent  # the same agent's turn again
    for _ in range(agent_index, 4):
        seen.step(np.full(3, 0.3, dtype=np.float32))
    for _ in range(4):
        fresh.step(np.full(3, 0.3, dtype=np.float32))
    for value in (0.2, 0.9):
        for a, b in zip(aec_cycle(seen, value), aec_cycle(fresh, value), strict=True):
            np.testing.assert_array_equal(a, b)


# ------------------------------------------------------------------------- sizes and overflow
def test_huge_swarms_are_refused_before_anything_is_allocated(monkeypatch):
    import tracemalloc

    monkeypatch.delenv(validation.MAX_BYTES_VARIABLE, raising=False)
    monkeypatch.setattr(validation, "_available_memory", lambda: 4 * 10**9)
    tracemalloc.start()
    try:
        for factory in (aes_flock_v0.parallel_env, AESFlockCentralisedEnv, lambda **o: AESFlockVectorEnv(4, **o)):
            with pytest.raises(MemoryError, match=r"n_robots=10000000 .* needs about [\d.]+ GB, more than the "
                               r"available memory \(4 GB\); set SWARM_MARL_MAX_BYTES"):
                factory(n_robots=10**7)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 10**7  # a refusal allocates nothing of the swarm's size (10^7 robots)
    with pytest.raises(ValueError, match="n_robots=1000000000"):  # refused on any machine, also a ValueError
        AESFlockCentralisedEnv(n_robots=10**9)


def test_the_memory_limit_variable_sets_the_limit(monkeypatch):
    monkeypatch.setenv(validation.MAX_BYTES_VARIABLE, "1e5")
    with pytest.raises(MemoryError, match=r"more than the SWARM_MARL_MAX_BYTES=1e5 \(0.0001 GB\)"):
        AESFlockCentralisedEnv(n_robots=400)
    monkeypatch.setenv(validation.MAX_BYTES_VARIABLE, "1e6")
    AESFlockCentralisedEnv(n_robots=400).reset(seed=0)
    monkeypatch.setattr(validation, "_available_memory", lambda: 10**3)  # the variable raises the limit too
    AESFlockCentralisedEnv(n_robots=400).reset(seed=0)
    monkeypatch.setenv(validation.MAX_BYTES_VARIABLE, "lots")
    with pytest.raises(ValueError, match="SWARM_MARL_MAX_BYTES='lots' is invalid"):
        AESFlockCentralisedEnv(n_robots=4)


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"spacing": 1e300, "cutoff": 1.5e300}, "spacing"),
        ({"spacing": 2e11, "cutoff": 3e11}, "spacing"),  # side 10 x 2e11 > 1e12
        ({"position_noise": 1e300}, "position_noise"),
    ],
)
def test_lengths_beyond_the_position_magnitude_name_the_field(options, field):
    for factory in (aes_flock_v0.parallel_env, AESFlockCentralisedEnv):
        with pytest.raises(ValueError, match=rf"{field}=.*expected .*1e\+12"):
            factory(**options)


def numeric_info_values(info):
    """Every number in an info dict, through nested dicts, lists and arrays (vector infos' "_key" masks aside)."""
    if isinstance(info, dict):
        return [v for key, value in info.items() if not str(key).startswith("_") for v in numeric_info_values(value)]
    if isinstance(info, (list, tuple, np.ndarray)):
        return [v for value in info for v in numeric_info_values(value)]
    return [info]


@pytest.mark.parametrize(
    ("options", "positions_scale"),
    [
        ({}, 1e12 / 30),  # huge but allowed reset positions
        ({"v0": 1e300}, 1.0),  # diverging configurations
        ({"dt": 1e300}, 1.0),
        ({"sensing_noise": 1e300}, 1.0),
        ({"v0": 1e300, "divergence_factor": 1e300}, 1.0),
    ],
    ids=["huge-positions", "v0", "dt", "sensing-noise", "v0-no-divergence-end"],
)
def test_every_info_value_is_finite(options, positions_scale):
    central = AESFlockCentralisedEnv(n_robots=9, **options)
    parallel = aes_flock_v0.parallel_env(n_robots=9, reward_mode="local", **options)
    vector = AESFlockVectorEnv(2, n_robots=9, **options)
    reset_options = {"positions": central.lattice.nominal_positions * positions_scale}
    values = numeric_info_values(central.reset(seed=0, options=reset_options)[1])
    values += numeric_info_values(parallel.reset(seed=0, options=reset_options)[1]["robot_0"])
    values += numeric_info_values(vector.reset(seed=0, options=reset_options)[1])
    central_ended = False
    for _ in range(3):
        if not central_ended:
            _, reward, terminated, truncated, info = central.step(np.ones(3))
            values += [reward, *numeric_info_values(info)]
            central_ended = terminated or truncated
        if parallel.agents:
            _, rewards, _, _, infos = parallel.step({a: np.ones(3) for a in parallel.agents})
            values += list(rewards.values()) + numeric_info_values(infos["robot_0"])
        _, rewards, _, _, info = vector.step(np.ones((2, 3)))
        values += [*rewards, *numeric_info_values(info)]
    assert len(values) > 100
    assert np.isfinite(np.asarray(values, dtype=np.float64)).all()
