"""The episode engine (swarm_marl.engine.BatchedSwarms): the one implementation of the episode rules.

The single envs run it with B = 1 and the vector envs with B swarms, so a rule tested here holds for
every env; the parity of single and vector envs is in test_vector.py.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from gymnasium.error import ResetNeeded

from swarm_marl import AESFlockCentralisedEnv, aes_flock_v0
from swarm_marl.config import AESFlockConfig
from swarm_marl.core.rewards import REWARD_BOUND, bounded_reward, robot_force_magnitude
from swarm_marl.engine import BatchedSwarms
from swarm_marl.tasks.v0 import reward_terms
from swarm_marl.vector import AESFlockRobotVecEnv, AESFlockSB3VecEnv, AESFlockVectorEnv

# Robot 1 sits at the largest reset position, 1e12, and the speed is near the float limit: one step
# overflows every position to inf, and the force on the kept (last finite) state is about 1e12, so
# the unbounded reward -10 F is far beyond the reward bound.
HUGE = np.array([[0.0, 0.0], [1e12, 0.0], [0.0, 5.0], [5.0, 5.0]])
OVERFLOW = {"n_robots": 4, "divergence_factor": 1e300, "v0": 1e308, "dt": 10.0}


def test_vector_env_never_returns_a_non_finite_reward_for_an_overflowing_swarm() -> None:
    env = AESFlockVectorEnv(2, **OVERFLOW)
    env.reset(seed=0, options={"positions": HUGE, "headings": np.zeros(4)})
    before = env.positions.copy()
    observations, rewards, terminated, truncated, info = env.step(np.ones((2, 3)))
    assert terminated.all() and not truncated.any() and info["diverged"].all()
    np.testing.assert_array_equal(env.positions, before)  # the last finite state is kept
    assert np.isfinite(observations).all()
    assert (info["reward_force"] < -1e6 * REWARD_BOUND).all()  # the raw term is far beyond the bound ...
    np.testing.assert_array_equal(rewards, -REWARD_BOUND)  # ... and the reward is bounded
    np.testing.assert_array_equal(info["reward_total"], rewards)
    # the single env agrees
    single = AESFlockCentralisedEnv(**OVERFLOW)
    single.reset(seed=0, options={"positions": HUGE, "headings": np.zeros(4)})
    assert single.step(np.ones(3))[1] == rewards[0]


@pytest.mark.parametrize("reward_mode", ["team", "local"])
def test_sb3_vec_envs_never_return_a_non_finite_reward(reward_mode: str) -> None:
    robots = AESFlockRobotVecEnv(2, reward_mode=reward_mode, **OVERFLOW)
    robots.reset()
    robots.swarms.reset(positions=HUGE, headings=np.zeros(4))
    _, rewards, dones, _ = robots.step(np.ones((8, 3), dtype=np.float32))
    assert dones.all() and np.isfinite(rewards).all() and (rewards >= -REWARD_BOUND).all()
    if reward_mode == "team":
        centralised = AESFlockSB3VecEnv(2, **OVERFLOW)
        centralised.reset()
        centralised.swarms.reset(positions=HUGE, headings=np.zeros(4))
        _, rewards, dones, _ = centralised.step(np.ones((2, 3), dtype=np.float32))
        assert dones.all() and (rewards == np.float32(-REWARD_BOUND)).all()


def test_bounded_reward_maps_nan_and_inf_into_the_bound() -> None:
    values = np.array([np.nan, np.inf, -np.inf, 2e6, -2e6, 1.5, -0.0])
    np.testing.assert_array_equal(bounded_reward(values), [-1e6, 1e6, -1e6, 1e6, -1e6, 1.5, -0.0])
    assert bounded_reward(values.reshape(7, 1)).shape == (7, 1)
    scalar = bounded_reward(float("nan"))
    assert isinstance(scalar, np.float64) and scalar == -REWARD_BOUND
    assert bounded_reward(3.0) == 3.0


@pytest.mark.parametrize("per_robot_gains", [False, True])
def test_fused_step_rewards_equal_the_core_formula(per_robot_gains: bool) -> None:
    """The compiled step's team and local rewards are rewards.py's functions of its own summary."""
    config = AESFlockConfig(n_robots=16, heading_noise=0.05, preset="trpo", max_cycles=50)
    swarms = BatchedSwarms(config, 3, per_robot_gains=per_robot_gains)
    swarms.seed(4)
    swarms.reset()
    rng = np.random.default_rng(0)
    previous_force = swarms.previous_force.copy()
    previous_robot_force = swarms.previous_robot_force.copy()
    for _ in range(5):
        actions = rng.uniform(-0.1, 1.1, swarms.action_shape)
        outcome = swarms.step(actions, want_local_reward=True)
        results = outcome.results
        clipped = np.clip(actions, 0.0, 1.0)
        mean_action = clipped.mean(axis=1) if per_robot_gains else clipped
        for c, gain in enumerate(("k", "beta", "alpha")):
            np.testing.assert_array_equal(results[f"mean_action_{gain}"], mean_action[:, c])
            np.testing.assert_array_equal(results[f"mean_gain_{gain}"], mean_action[:, c] * config.action_bounds[c])
        terms = reward_terms(results["mean_force"], previous_force, results["polarisation"],
                             mean_action.sum(axis=1) / 3.0, config.reward_preset)
        for key in ("force", "polarisation", "force_change", "action"):
            np.testing.assert_array_equal(results[f"reward_{key}"], terms[key])
        np.testing.assert_array_equal(results["reward_total"], bounded_reward(terms["total"]))
        robot_force = robot_force_magnitude(swarms.unit_forces, swarms.stiffness)
        np.testing.assert_allclose(robot_force.mean(axis=1), results["mean_force"], rtol=1e-13)  # (sum orders differ)
        previous_force = results["mean_force"].copy()
        previous_robot_force[...] = robot_force
        np.testing.assert_array_equal(swarms.previous_robot_force, previous_robot_force)


def test_engine_refuses_to_step_a_swarm_that_has_ended_or_was_never_reset() -> None:
    swarms = BatchedSwarms(AESFlockConfig(n_robots=9, max_cycles=2), 3)
    with pytest.raises(ResetNeeded, match="before calling reset"):
        swarms.step(np.full((3, 3), 0.5))
    swarms.reset(mask=np.array([True, True, False]))
    with pytest.raises(ResetNeeded, match="before calling reset"):
        swarms.step(np.full((3, 3), 0.5))
    live = np.array([True, True, False])
    swarms.step(np.full((3, 3), 0.5), live)
    outcome = swarms.step(np.full((3, 3), 0.5), live)
    np.testing.assert_array_equal(outcome.results["truncated"], live)
    np.testing.assert_array_equal(swarms.ended, live)
    with pytest.raises(ResetNeeded, match="episode has ended"):
        swarms.step(np.full((3, 3), 0.5), live)
    swarms.reset(mask=np.array([True, False, True]))  # swarm 1 stays ended
    swarms.step(np.full((3, 3), 0.5), np.array([True, False, True]))
    with pytest.raises(ResetNeeded, match="episode has ended"):
        swarms.step(np.full((3, 3), 0.5))


def test_a_rejected_reset_draws_nothing_and_changes_nothing() -> None:
    for env in (AESFlockCentralisedEnv(n_robots=4), aes_flock_v0.parallel_env(n_robots=4)):
        env.reset(seed=0)
        env.step(np.ones(3) if isinstance(env, AESFlockCentralisedEnv) else {a: np.ones(3) for a in env.agents})
        before = (env.positions.copy(), env.np_random.bit_generator.state)
        with pytest.raises(ValueError, match="positions"):
            env.reset(options={"positions": np.zeros((3, 2))})
        np.testing.assert_array_equal(env.positions, before[0])
        assert env.np_random.bit_generator.state == before[1]


def test_single_env_views_are_read_only_snapshots() -> None:
    env = AESFlockCentralisedEnv(n_robots=9)
    env.reset(seed=0)
    positions, headings, forces = env.positions, env.headings, env.forces
    frozen = positions.copy(), headings.copy(), forces.copy()
    env.step(np.ones(3))
    for view, copy in zip((positions, headings, forces), frozen):
        np.testing.assert_array_equal(view, copy)  # the engine steps in place; a view handed out does not move
        assert not view.flags.writeable
    assert not np.array_equal(env.positions, frozen[0])


def test_single_envs_hold_a_one_swarm_engine_that_pickles() -> None:
    env = aes_flock_v0.parallel_env(n_robots=9, sensing_noise=0.1)
    env.reset(seed=3)
    engine = env.unwrapped._episode.engine
    assert isinstance(engine, BatchedSwarms) and engine.num_swarms == 1 and engine.per_robot_gains
    assert engine.rngs[0] is env.np_random  # the env's own generator draws every random number
    clone = pickle.loads(pickle.dumps(env))
    actions = {agent: np.full(3, 0.5) for agent in env.agents}
    for a, b in zip(env.step(actions)[0].values(), clone.step(actions)[0].values()):
        np.testing.assert_array_equal(a, b)


def test_every_engine_of_a_task_shares_one_results_dtype_object_even_after_pickling() -> None:
    """Numba's dispatcher types a structured array fast only for a dtype object it has seen: an
    equal but new dtype object made every kernel call of a second env slower (see Task.results_dtype)."""
    v0 = [AESFlockCentralisedEnv(n_robots=9), aes_flock_v0.parallel_env(n_robots=9).unwrapped,
          AESFlockVectorEnv(2, n_robots=9)]
    engines = [env._episode.engine for env in v0[:2]] + [v0[2].swarms]
    clone = pickle.loads(pickle.dumps(v0[0]))
    engines.append(clone._episode.engine)
    assert all(engine.results_dtype is engines[0].results_dtype for engine in engines)
    assert clone._episode._results.dtype is engines[0].results_dtype
    v1 = AESFlockCentralisedEnv(n_robots=9, task="v1")._episode.engine.results_dtype
    assert v1 is not engines[0].results_dtype and v1.names != engines[0].results_dtype.names
    clone.reset(seed=0)
    assert np.isfinite(clone.step(np.full(3, 0.5))[1])  # the re-typed results still fill the infos


def fused_and_general(config: AESFlockConfig, per_robot_gains: bool, seed: int) -> tuple[BatchedSwarms, BatchedSwarms]:
    """Four swarms that step in one compiled call, and the same four on the general path, both reset from ``seed``."""
    fused = BatchedSwarms(config, 4, per_robot_gains=per_robot_gains)
    general = BatchedSwarms(config, 4, per_robot_gains=per_robot_gains, parallel_threshold=1)
    assert fused._fused and not general._fused
    for swarms in (fused, general):
        swarms.seed(seed)
        swarms.reset()
    return fused, general


@pytest.mark.parametrize("per_robot_gains", [False, True])
def test_the_one_call_step_equals_the_three_call_step(per_robot_gains: bool) -> None:
    """Small noise-free batches step in one compiled call; the general path (threads) must agree bit for bit."""
    config = AESFlockConfig(n_robots=16, v0=2.0, divergence_factor=1.5, max_cycles=30)  # some diverge
    fused, general = fused_and_general(config, per_robot_gains, seed=1)
    rng = np.random.default_rng(3)
    for _ in range(40):
        actions = rng.uniform(-0.2, 1.2, fused.action_shape)
        live = ~fused.ended
        a = fused.step(actions, live, per_robot_gains, want_images=True)
        b = general.step(actions, live, per_robot_gains, want_images=True)
        for x, y in zip(a, b):
            if x is not None:
                np.testing.assert_array_equal(x[live], y[live])
        for name in ("positions", "headings", "unit_headings", "unit_forces", "stiffness", "steps", "ended"):
            np.testing.assert_array_equal(getattr(fused, name), getattr(general, name))
        np.testing.assert_array_equal(a.images[live], general.centralised_images()[live])
        if fused.ended.all():
            fused.reset()
            general.reset()


@pytest.mark.parametrize(("per_robot_gains", "mode"), [(False, "vanish"), (True, "vanish"), (False, "freeze"),
                                                       (True, "freeze")])
def test_the_one_call_step_equals_the_three_call_step_with_failures(per_robot_gains: bool, mode: str) -> None:
    """One step path: with failed robots the one-call and the general step agree bit for bit too."""
    config = AESFlockConfig(n_robots=16, max_cycles=30, failure_fraction=0.3, failure_step=3, failure_mode=mode)
    fused, general = fused_and_general(config, per_robot_gains, seed=2)
    rng = np.random.default_rng(4)
    failed = 0
    for _ in range(12):
        actions = rng.uniform(-0.2, 1.2, fused.action_shape)
        a = fused.step(actions, None, per_robot_gains, want_images=True)
        b = general.step(actions, None, per_robot_gains, want_images=True)
        for x, y in zip(a, b):
            if x is not None:
                np.testing.assert_array_equal(x, y)
        for name in ("positions", "headings", "unit_forces", "stiffness", "steps", "alive", "newly_failed"):
            np.testing.assert_array_equal(getattr(fused, name), getattr(general, name))
        assert fused.failed_in_last_step == general.failed_in_last_step
        failed += fused.failed_in_last_step
    assert failed == 4 * round(0.3 * 16)  # (the failures did happen, in step 3)
    assert not fused.alive.all(axis=1).any()


def test_a_task_reads_a_view_of_the_engine_read_only_but_for_what_it_keeps() -> None:
    swarms = BatchedSwarms(AESFlockConfig(n_robots=9), 2)
    swarms.seed(0)
    swarms.reset()
    view = swarms.view
    for name in ("positions", "headings", "unit_headings", "unit_forces", "stiffness", "mean_action", "steps"):
        array = getattr(view, name)
        assert not array.flags.writeable and np.shares_memory(array, getattr(swarms, name if name != "mean_action"
                                                                           else "robot_mean_action")), name
    assert view.ended is swarms.ended and view.memory.force is swarms.previous_force
    assert view.moving is None and view.members == (None, None)  # no failures
    before = view.positions.copy()
    swarms.step(np.full((2, 3), 0.5))
    assert not np.array_equal(view.positions, before)  # in place: the view follows the steps
    assert view.weights == tuple(swarms.config.reward_preset.reward_weights())
    failing = BatchedSwarms(AESFlockConfig(n_robots=9, failure_fraction=0.3, failure_step=1), 2)
    failing.reset()
    assert failing.view.moving is not None and not failing.view.moving.flags.writeable


def test_a_reset_failure_schedule_is_validated_once_and_handed_on() -> None:
    from swarm_marl.engine.validation import FailureSchedule, checked_failures

    schedule = checked_failures([{1: 2}, None], 9, 2)
    assert isinstance(schedule, FailureSchedule) and schedule.steps[1] is None
    assert checked_failures(schedule, 9, 2) is schedule  # not checked (nor copied) again
    with pytest.raises(ValueError, match="schedule of 2 swarm"):
        checked_failures(schedule, 9, 3)
    given, mapped = BatchedSwarms(AESFlockConfig(n_robots=9), 2), BatchedSwarms(AESFlockConfig(n_robots=9), 2)
    given.reset(failures=schedule)
    mapped.reset(failures=[{1: 2}, None])
    np.testing.assert_array_equal(given.failure_steps, mapped.failure_steps)
    assert given.failure_steps[0, 1] == 2


def test_an_unpickled_engine_with_failures_steps_as_the_original() -> None:
    config = AESFlockConfig(n_robots=16, failure_fraction=0.3, failure_step=2, max_cycles=50)
    swarms = BatchedSwarms(config, 2)
    swarms.seed(5)
    swarms.reset()
    swarms.step(np.full((2, 3), 0.5))
    copy = pickle.loads(pickle.dumps(swarms))
    for _ in range(4):
        a = swarms.step(np.full((2, 3), 0.6))
        b = copy.step(np.full((2, 3), 0.6))
        np.testing.assert_array_equal(a.results, b.results)
        np.testing.assert_array_equal(swarms.alive, copy.alive)
    assert not swarms.alive.all()
