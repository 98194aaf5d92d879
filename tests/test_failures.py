"""Robot failures (issue 15): robots that vanish or freeze mid-episode, in every env.

Hand-known cases for the timing, the masks, the metrics and the API forms; the physics of a
vanished robot against the naive reference (tests/reference.py) run on the bonds that remain.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, seed_test
from reference import reference_step

from swarm_marl import AESFlockCentralisedEnv, aes_flock_v0, aes_flock_v1
from swarm_marl.config import AESFlockConfig
from swarm_marl.core import metrics
from swarm_marl.vector import AESFlockRobotVecEnv, AESFlockVectorEnv

HALF = np.full(3, 0.5)


def robots_env(**options):
    return aes_flock_v1.parallel_env(**{"n_robots": 16, "max_cycles": 12, **options})


def step_all(env, action=HALF):
    return env.step({agent: action for agent in env.agents})


# ------------------------------------------------------------------------------ configuration
@pytest.mark.parametrize("field, value", [
    ("failure_fraction", 1.0), ("failure_fraction", -0.1), ("failure_fraction", float("nan")),
    ("failure_fraction", True), ("failure_step", 0), ("failure_step", 1.5), ("failure_mode", "explode"),
])
def test_bad_failure_options_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        AESFlockConfig(**{field: value})


def test_the_draw_fails_round_fraction_times_n_robots_at_the_failure_step():
    assert AESFlockConfig(n_robots=10, failure_fraction=0.25).n_failing == 2  # round(2.5) is Python's: 2
    assert AESFlockConfig(n_robots=10, failure_fraction=0.35).n_failing == 4
    env = robots_env(failure_fraction=0.3, failure_step=4)
    env.reset(seed=3)
    for step in range(1, 6):
        step_all(env)
        assert env.unwrapped.alive.sum() == (16 if step < 4 else 16 - 5), step


@pytest.mark.parametrize("failures, message", [
    ({16: 3}, r"robot 16 is invalid"),
    ({-1: 3}, r"robot -1 is invalid"),
    ({True: 3}, r"robot True is invalid"),
    ({"robot_2": 3}, r"robot 'robot_2' is invalid"),
    ({2: 0}, r"robot 2 has failure step 0"),
    ({5: 2.0}, r"robot 5 has failure step 2.0"),
    ({5: True}, r"robot 5 has failure step True"),
    ([3, 4], r"must be a mapping"),
])
def test_bad_failure_schedules_raise_naming_the_robot_and_change_nothing(failures, message):
    env = robots_env()
    env.reset(seed=0)
    step_all(env)
    positions, state = np.array(env.unwrapped.positions), env.unwrapped.np_random.bit_generator.state
    with pytest.raises(ValueError, match=message):
        env.reset(seed=5, options={"failures": failures})
    np.testing.assert_array_equal(env.unwrapped.positions, positions)
    assert env.unwrapped.np_random.bit_generator.state == state
    with pytest.raises(ValueError, match=message):
        AESFlockCentralisedEnv(n_robots=16).reset(seed=0, options={"failures": failures})


def test_the_vector_envs_take_one_schedule_per_swarm_and_refuse_others():
    vector = AESFlockVectorEnv(2, n_robots=16)
    with pytest.raises(ValueError, match="one mapping per swarm"):
        vector.reset(seed=0, options={"failures": [{1: 2}]})
    with pytest.raises(ValueError, match="sequence of 2 mappings"):
        vector.reset(seed=0, options={"failures": {1: 2}})
    with pytest.raises(ValueError, match=r"\[1\]: robot 99 is invalid"):
        vector.reset(seed=0, options={"failures": [None, {99: 2}]})


@pytest.mark.parametrize("noise", [0.0, 0.05], ids=["fused kernel", "noisy driver"])
def test_the_engine_counts_the_robots_failed_in_each_step_through_partial_resets(noise):
    from swarm_marl.engine import BatchedSwarms

    engine = BatchedSwarms(AESFlockConfig.from_kwargs(n_robots=16, max_cycles=20, heading_noise=noise), 2)
    engine.reset(seeds=[0, 1], failures=[{1: 2, 4: 2, 9: 3}, {0: 3}])
    actions = np.full((2, 3), 0.5)
    counts = []
    for _ in range(3):
        engine.step(actions)
        counts.append(engine.failed_in_last_step)
        assert counts[-1] == engine.newly_failed.sum()
    assert counts == [0, 2, 2]  # step 2: robots 1 and 4 of swarm 0; step 3: robot 9 and swarm 1's robot 0
    engine.reset(np.array([True, False]), failures=[{2: 1, 3: 1}, None])
    assert engine.failed_in_last_step == 1  # swarm 1 keeps its last step's count
    engine.step(actions)
    assert engine.failed_in_last_step == engine.newly_failed.sum() == 2
    engine.step(actions)
    assert engine.failed_in_last_step == 0


# ------------------------------------------------------------------------------ streams
def test_failures_off_or_beyond_the_episode_leave_every_stream_bit_identical():
    """The draw comes after the initial state; a schedule after max_cycles changes nothing at all."""
    noisy = {"sensing_noise": 0.05, "heading_noise": 0.02}
    plain, late, drawn = robots_env(**noisy), robots_env(**noisy), robots_env(**noisy, failure_fraction=0.5)
    plain.reset(seed=11)
    late.reset(seed=11, options={"failures": {3: 13, 4: 10**6}})
    drawn.reset(seed=11)
    np.testing.assert_array_equal(plain.unwrapped.positions, drawn.unwrapped.positions)
    np.testing.assert_array_equal(plain.unwrapped.headings, drawn.unwrapped.headings)
    for _ in range(12):
        expected, got = step_all(plain), step_all(late)
        for returned, again in zip(expected, got):  # observations, rewards, ..., infos
            assert returned.keys() == again.keys()
            for agent, value in returned.items():
                if isinstance(value, dict):
                    assert value.keys() == again[agent].keys()
                    assert all(np.array_equal(value[key], again[agent][key]) for key in value)
                else:
                    np.testing.assert_array_equal(value, again[agent])
    assert not plain.agents and not late.agents


def test_the_failure_draw_is_deterministic_per_seed_and_replaced_by_a_given_schedule():
    def failed(seed, options=None):
        env = robots_env(failure_fraction=0.25, failure_step=2)
        env.reset(seed=seed, options=options)
        step_all(env)
        step_all(env)
        return tuple(np.flatnonzero(~env.unwrapped.alive))

    assert failed(7) == failed(7) and len(failed(7)) == 4
    assert failed(7) != failed(8)
    assert failed(7, {"failures": {3: 2, 9: 1}}) == (3, 9)
    assert failed(7, {"failures": {}}) == ()


# ------------------------------------------------------------------------------ timing and API
@pytest.mark.parametrize("mode", ["vanish", "freeze"])
def test_a_robot_takes_part_in_its_failure_step_and_leaves_after_it(mode):
    env = robots_env(failure_mode=mode)
    env.reset(seed=0, options={"failures": {5: 2}})
    _, _, terminations, _, infos = step_all(env)
    assert "robot_5" in env.agents and infos["robot_5"]["active"] and not any(terminations.values())
    observations, rewards, terminations, _, infos = step_all(env)  # step 2: robot 5's failure step
    assert terminations["robot_5"] and sum(terminations.values()) == 1
    assert not infos["robot_5"]["active"] and all(infos[a]["active"] for a in infos if a != "robot_5")
    assert np.abs(observations["robot_5"]).sum() > 0 and rewards["robot_5"] == rewards["robot_0"]
    assert "robot_5" not in env.agents and len(env.agents) == 15
    assert list(env.unwrapped.alive).count(False) == 1 and not env.unwrapped.alive[5]
    with pytest.raises(ValueError, match=r"unknown \['robot_5'\]"):
        env.step({agent: HALF for agent in env.possible_agents})
    observations, *_ = step_all(env)
    assert "robot_5" not in observations
    with pytest.raises(ValueError, match="read-only"):
        env.unwrapped.alive[0] = False


@pytest.mark.parametrize("mode", ["vanish", "freeze"])
def test_the_masked_form_keeps_every_agent_with_zero_observation_and_reward(mode):
    env = robots_env(failure_mode=mode, failed_agents="mask", reward_mode="local")
    env.reset(seed=0, options={"failures": {5: 2}})
    step_all(env)
    step_all(env)
    assert env.agents == env.possible_agents
    bad = {agent: HALF for agent in env.agents} | {"robot_5": np.full(3, np.nan)}  # ignored, not checked
    observations, rewards, terminations, truncations, infos = env.step(bad)
    assert not observations["robot_5"].any() and rewards["robot_5"] == 0.0 and not infos["robot_5"]["active"]
    assert not any(terminations.values()) and not any(truncations.values())
    assert all(observations[a].any() for a in env.agents if a != "robot_5")
    for _ in range(9):
        *_, terminations, truncations, _ = step_all(env)
    assert all(truncations.values()) and not env.agents


@pytest.mark.parametrize("failed_agents", ["remove", "mask"])
@pytest.mark.parametrize("mode", ["vanish", "freeze"])
def test_pettingzoo_api_and_full_length_seed_tests_pass_with_failures(failed_agents, mode):
    options = {"n_robots": 9, "max_cycles": 25, "failure_fraction": 0.3, "failure_step": 4, "failure_mode": mode,
               "failed_agents": failed_agents}
    parallel_api_test(aes_flock_v1.parallel_env(**options), num_cycles=40)
    api_test(aes_flock_v1.env(**options), num_cycles=40)
    parallel_seed_test(lambda: aes_flock_v0.parallel_env(**options), num_cycles=25)
    seed_test(lambda: aes_flock_v0.env(**options), num_cycles=25)


# ------------------------------------------------------------------------------ physics
def _reference_trajectory(env, positions, headings, bonds, steps, frozen=()):
    positions, headings = [list(map(float, p)) for p in positions], [float(h) for h in headings]
    bounds = env.unwrapped.config.action_bounds
    gains = [tuple(HALF * bounds)] * len(headings)
    config = env.unwrapped.config
    for _ in range(steps):
        new_positions, new_headings = reference_step(positions, headings, gains, bonds, config, np.random.default_rng())
        for i in frozen:
            new_positions[i], new_headings[i] = positions[i], headings[i]
        positions, headings = new_positions, new_headings
    return np.array(positions), np.array(headings)


def test_a_vanished_robot_leaves_the_swarm_the_swarm_built_without_its_bonds():
    env = robots_env(failure_mode="vanish")
    env.reset(seed=2, options={"failures": {6: 1}})
    step_all(env)  # robot 6 takes part in step 1
    start_positions, start_headings = np.array(env.unwrapped.positions), np.array(env.unwrapped.headings)
    for _ in range(6):
        step_all(env)
    lattice = env.unwrapped.lattice
    kept = [(int(i), int(j), float(rest)) for (i, j), rest in zip(lattice.bonds, lattice.rest_lengths) if 6 not in (i, j)]
    expected, expected_headings = _reference_trajectory(env, start_positions, start_headings, kept, 6, frozen=(6,))
    others = np.arange(16) != 6
    np.testing.assert_allclose(env.unwrapped.positions[others], expected[others], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(env.unwrapped.headings[others], expected_headings[others], rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(env.unwrapped.positions[6], start_positions[6])  # out of the physics
    np.testing.assert_array_equal(env.unwrapped.forces[6], 0.0)
    # Its neighbours' slots for it are padding: robot 6 is robot 7's first bonded neighbour below.
    observation = step_all(env)[0]["robot_7"]
    slot = list(lattice.neighbours[7]).index(6)
    assert lattice.slot_mask[7, slot] and not observation[6 * slot: 6 * slot + 6].any()


def test_a_frozen_robot_stays_bonded_but_never_moves_or_turns():
    env = robots_env(failure_mode="freeze")
    env.reset(seed=2, options={"failures": {6: 1}})
    step_all(env)
    start_positions, start_headings = np.array(env.unwrapped.positions), np.array(env.unwrapped.headings)
    for _ in range(6):
        step_all(env)
    lattice = env.unwrapped.lattice
    bonds = [(int(i), int(j), float(rest)) for (i, j), rest in zip(lattice.bonds, lattice.rest_lengths)]
    expected, expected_headings = _reference_trajectory(env, start_positions, start_headings, bonds, 6, frozen=(6,))
    np.testing.assert_allclose(env.unwrapped.positions, expected, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(env.unwrapped.headings, expected_headings, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(env.unwrapped.positions[6], start_positions[6])
    assert np.abs(env.unwrapped._episode.engine.unit_forces[0, 6]).sum() > 0  # still pulled by its bonds
    assert env.unwrapped.forces[6].tolist() == (0.5 * env.unwrapped._episode.engine.unit_forces[0, 6]).tolist()
    observation = step_all(env)[0]["robot_7"]
    slot = list(lattice.neighbours[7]).index(6)
    assert observation[6 * slot] == 1.0


# ------------------------------------------------------------------------------ metrics
def _aligned_start(env, failed_heading=np.pi):
    nominal = np.array(env.unwrapped.lattice.nominal_positions)
    headings = np.zeros(len(nominal))
    headings[[0, 1, 2, 3]] = failed_heading
    return {"positions": nominal, "headings": headings, "failures": {0: 1, 1: 1, 2: 1, 3: 1}}


@pytest.mark.parametrize("mode", ["vanish", "freeze"])
def test_polarisation_is_over_the_moving_robots_and_forces_over_those_in_the_bond_graph(mode):
    """Springs and turning off (k = beta = 0): headings stay; the 4 failing robots point the other way."""
    env = AESFlockCentralisedEnv(n_robots=16, task="v1", failure_mode=mode)
    env.reset(seed=0, options=_aligned_start(env))
    still = np.array([0.0, 0.0, 0.5])
    *_, info = env.step(still)
    assert info["polarisation"] == pytest.approx(abs(12 - 4) / 16, abs=1e-12)  # step 1 includes them
    observation, _, _, _, info = env.step(still)
    assert info["polarisation"] == pytest.approx(1.0, abs=1e-12)  # 12 survivors, all aligned
    unit = env.unwrapped._episode.engine.unit_forces[0]
    forces = np.hypot(unit[:, 0], unit[:, 1])
    counted = np.arange(16) >= 4 if mode == "vanish" else np.ones(16, dtype=bool)
    assert info["mean_force_unit"] == pytest.approx(forces[counted].mean(), rel=1e-12)
    assert (forces[:4] == 0).all() == (mode == "vanish")  # a vanished robot feels no force
    cells = observation.reshape(3, 16)
    assert not cells[:, :4].any() and cells[:2, 4:].any()  # the failed robots' cells are 0
    for channel in (0, 1):  # x and y z-scored over the 12 active robots
        assert cells[channel, 4:].mean() == pytest.approx(0.0, abs=1e-5)
        assert cells[channel, 4:].std() == pytest.approx(1.0, abs=1e-4)


def test_too_few_active_robots_end_the_centralised_episode():
    env = AESFlockCentralisedEnv(n_robots=9)
    _, info = env.reset(seed=0, options={"failures": {i: 3 for i in range(8)}})
    assert info["too_few_active"] is np.False_
    for _ in range(2):
        _, _, terminated, truncated, info = env.step(HALF)
        assert not terminated and not info["too_few_active"]
    _, _, terminated, truncated, info = env.step(HALF)
    assert terminated and not truncated and info["too_few_active"] and not info["diverged"]


def test_survivors_largest_component_fraction_on_a_hand_known_swarm():
    positions = np.array([[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [10.0, 0.0], [11.0, 0.0]]])
    assert metrics.connected_components(positions, 1.5)[1][0] == pytest.approx(3 / 5)
    survivors = np.array([[True, False, True, True, True]])  # the bridge robot 1 is gone
    counts, fractions = metrics.connected_components(positions, 1.5, survivors)
    assert counts[0] == 3 and fractions[0] == pytest.approx(2 / 4)
    assert metrics.connected_components(positions, 1.5, np.zeros((1, 5), dtype=bool))[1][0] == 0.0


def test_recovery_time_on_hand_known_series():
    #            t:  0    1    2    3    4    5    6
    dip = np.array([0.2, 0.9, 1.0, 0.5, 0.8, 0.96, 0.97])  # t_f = 2: psi_pre 1.0, level 0.95
    assert metrics.recovery_time(dip, 2) == 3  # psi(2 + s) >= 0.95 from s = 3 to the end
    assert metrics.recovery_time(np.array([0.0, 1.0, 1.0, 0.96, 0.99]), 1) == 0  # never below the level
    assert metrics.recovery_time(np.array([0.0, 1.0, 1.0, 0.5, 0.99, 0.9]), 1) == -1  # below at the end
    assert metrics.recovery_time(np.array([0.0, 1.0]), 1) == -1  # the episode ended at the failure
    with pytest.raises(ValueError, match="failure_step"):
        metrics.recovery_time(dip, 7)


def test_the_episode_metrics_report_recovery_time_and_failed_robots():
    from swarm_marl.algorithms.references import FixedGains
    from swarm_marl.rollout import EPISODE_METRICS, FAILURE_METRICS, run_episode

    options = {"n_robots": 16, "max_cycles": 40, "task": "v1", "failure_fraction": 0.25, "failure_step": 10}
    for setting in ("centralised", "decentralised"):
        env = aes_flock_v1.parallel_env(n_robots=16) if setting == "decentralised" else AESFlockCentralisedEnv(
            n_robots=16, task="v1")
        policy = FixedGains(setting=setting, model_level=False, record_episodes=False).train(lambda env=env: env, 0,
                                                                                         seed=0)
        result = run_episode(policy, options, seed=3)
        assert set(result.metrics) == set(EPISODE_METRICS) | set(FAILURE_METRICS)
        assert result.metrics["n_failed"] == 4 and result.metrics["length"] == 40
        expected = metrics.recovery_time(result.trace["polarisation"], 10)
        assert result.metrics["recovery_time"] == expected
    assert "recovery_time" not in run_episode(policy, {**options, "failure_fraction": 0.0}, seed=3).metrics


# ------------------------------------------------------------------------------ vector envs
def test_a_vector_swarm_with_failures_equals_the_single_env():
    single = AESFlockCentralisedEnv(n_robots=16, max_cycles=8)
    vector = AESFlockVectorEnv(3, n_robots=16, max_cycles=8)
    schedule = {1: 2, 2: 3, 7: 3}
    expected, _ = single.reset(seed=4, options={"failures": schedule})
    got, _ = vector.reset(seed=[4, 5, 6], options={"failures": [schedule, None, {0: 1}]})
    np.testing.assert_array_equal(got[0], expected)
    for _ in range(7):
        expected, reward, *_ = single.step(HALF)
        got, rewards, *_, infos = vector.step(np.full((3, 3), 0.5))
        np.testing.assert_array_equal(got[0], expected)
        assert rewards[0] == reward and not infos["too_few_active"].any()


def test_the_robot_vec_env_ends_a_failed_robots_sub_episode_then_masks_it():
    env = AESFlockRobotVecEnv(2, n_robots=16, max_cycles=6)
    env.set_options({"failures": [{3: 2}, None]})
    env.reset()
    actions = np.full((32, 3), 0.5)
    _, rewards, dones, infos = env.step(actions)
    assert not dones.any() and infos[3] == {}
    observations, rewards, dones, infos = env.step(actions)  # robot 3's failure step
    assert dones[3] and dones.sum() == 1 and infos[3]["terminal_observation"].any()
    assert not infos[3]["active"] and not observations[3].any()
    for _ in range(3):
        observations, rewards, dones, infos = env.step(actions)
        assert not dones[3] and rewards[3] == 0.0 and not observations[3].any() and infos[3] == {"active": False}
        assert rewards[4] != 0.0 and observations[4].any()
    _, _, dones, _ = env.step(actions)  # max_cycles: the swarms end and reset
    assert dones.all()


# ------------------------------------------------------------------------------ no NaN
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    schedule=st.dictionaries(st.integers(0, 8), st.integers(1, 12), max_size=9),
    mode=st.sampled_from(["vanish", "freeze"]),
    form=st.sampled_from(["remove", "mask"]),
    actions=st.lists(st.floats(-2.0, 3.0), min_size=3, max_size=3),
)
def test_no_nan_under_any_failure_schedule(schedule, mode, form, actions):
    env = aes_flock_v0.parallel_env(n_robots=9, max_cycles=12, failure_mode=mode, failed_agents=form,
                                    reward_mode="local", sensing_noise=0.1)
    observations, infos = env.reset(seed=0, options={"failures": schedule})
    central = AESFlockCentralisedEnv(n_robots=9, max_cycles=12, failure_mode=mode)
    image, _ = central.reset(seed=0, options={"failures": schedule})
    while env.agents:
        observations, rewards, _, _, infos = env.step({agent: np.array(actions) for agent in env.agents})
        for agent in observations:
            assert np.isfinite(observations[agent]).all() and np.isfinite(rewards[agent])
            assert all(np.isfinite(value) for value in infos[agent].values())
        assert np.isfinite(env.state()).all()
    done = False
    while not done:
        image, reward, terminated, truncated, info = central.step(np.array(actions))
        assert np.isfinite(image).all() and np.isfinite(reward) and all(np.isfinite(v) for v in info.values())
        done = terminated or truncated


# ------------------------------------------------------------------------------ rendering
def test_rendering_shows_failed_robots_greyed_and_crossed():
    pytest.importorskip("pygame")
    from swarm_marl.envs.rendering import CROSS_COLOUR, FAILED_COLOUR, ROBOT_COLOUR

    env = AESFlockCentralisedEnv(n_robots=16, render_mode="rgb_array", max_cycles=5)
    env.reset(seed=0, options={"failures": {0: 1, 5: 1, 9: 1}})
    before = env.render()
    env.step(HALF)
    after = env.render()
    def count(frame, colour):
        return int((frame == np.array(colour, dtype=np.uint8)).all(axis=-1).sum())
    assert count(before, FAILED_COLOUR) == 0 and count(before, CROSS_COLOUR) == 0
    assert count(after, FAILED_COLOUR) > 0 and count(after, CROSS_COLOUR) > 0
    assert count(after, ROBOT_COLOUR) < count(before, ROBOT_COLOUR)
    env.close()


def test_swarm_marl_render_shows_a_failure(tmp_path):
    pytest.importorskip("pygame")
    from swarm_marl.algorithms import get_algorithm
    from swarm_marl.benchmark.cli import main
    from swarm_marl.benchmark.render import episode_frames
    from swarm_marl.envs.rendering import FAILED_COLOUR
    options = {"n_robots": 16, "max_cycles": 10, "task": "v1", "failure_fraction": 0.25, "failure_step": 4}
    policy = get_algorithm("fixed_gains", setting="decentralised", model_level=False, record_episodes=False).train(
        lambda: aes_flock_v1.parallel_env(**options), 0, seed=0)
    frames, _ = episode_frames(policy, options, seed=0, every=2)  # steps 0, 2, 4, ...
    grey = [int((frame == np.array(FAILED_COLOUR, dtype=np.uint8)).all(axis=-1).sum()) for frame in frames]
    assert max(grey[:2]) < 10 and min(grey[2:]) > 50, grey  # (the step stamp's anti-aliasing has a few)
    out = tmp_path / "failure.gif"
    assert main(["render", "--algorithm", "fixed_gains", "--hp", 'setting="decentralised"', "--hp", "model_level=false",
                 *(f"--env={key}={value!r}".replace("'", '"') for key, value in options.items()), "--every", "5",
                 "-o", str(out), "--quiet"]) == 0
    assert out.stat().st_size > 0


# ------------------------------------------------------------------------------ harness
def test_every_method_meets_the_same_failures_in_the_held_out_episodes():
    from swarm_marl.benchmark.protocol import initial_states

    options = {"n_robots": 16, "max_cycles": 20, "failure_fraction": 0.25, "failure_step": 7}
    starts = initial_states(options, [1_000_000, 1_000_001])
    assert [len(start["failures"]) for start in starts] == [4, 4] and starts[0]["failures"] != starts[1]["failures"]
    assert set(starts[0]["failures"].values()) == {7}
    for setting in ("centralised", "decentralised"):
        env = AESFlockCentralisedEnv(**options) if setting == "centralised" else aes_flock_v0.parallel_env(**options)
        env.reset(seed=5, options=starts[0])  # another seed: the given schedule, not its own draw
        for _ in range(7):
            env.step(HALF) if setting == "centralised" else step_all(env)
        assert sorted(np.flatnonzero(~env.unwrapped.alive)) == sorted(starts[0]["failures"])
    assert "failures" not in initial_states({"n_robots": 16}, [1_000_000])[0]


def test_the_failures_v1_suite_evaluates_paper_v1s_training_under_both_modes():
    from swarm_marl.benchmark.suites import builtin_suite

    suite, paper = builtin_suite("failures_v1"), builtin_suite("paper_v1")
    assert suite.reuse_training_from == ("paper_v1",) and suite.seeds == paper.seeds and suite.eval_episodes == 10
    assert suite.train == paper.train and suite.env == paper.env
    assert {entry.label for entry in suite.algorithms} <= {entry.label for entry in paper.algorithms}
    scenarios = {scenario.name: dict(scenario.env) for scenario in suite.scenarios}
    failing = {name: env for name, env in scenarios.items() if name != "nominal"}
    assert sorted((env["failure_mode"], env["failure_fraction"]) for env in failing.values()) == sorted(
        (mode, fraction) for mode in ("vanish", "freeze") for fraction in (0.1, 0.3, 0.5))
    assert {env["failure_step"] for env in failing.values()} == {300}
    from swarm_marl.benchmark.plan import plan_runs

    # Every run is one of paper_v1's, training and all: its saved policy is reused, only evaluated.
    paper_keys = {spec.training_key for spec in plan_runs(paper)}
    runs = plan_runs(suite)
    assert len(runs) == 5 * len(suite.algorithms) and {spec.training_key for spec in runs} <= paper_keys
