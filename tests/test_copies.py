"""Copies keep their failures (issue 24): pickle, deepcopy and cloudpickle round trips of every env flavour.

A copy made before the first reset, right after a reset, or mid-episode (before and after robots have
failed) must go on exactly as the original: the same observations, rewards, flags, infos and alive
masks, the failures included (the drawn ones, from ``failure_fraction`` / ``failure_step``, and an
exact reset-option schedule), across automatic resets of the vector envs too. Small swarms, short
episodes.
"""

from __future__ import annotations

import copy
import pickle

import cloudpickle
import numpy as np
import pytest

from swarm_marl import AESFlockCentralisedEnv, aes_flock_v0
from swarm_marl.vector import AESFlockRobotVecEnv, AESFlockSB3VecEnv, AESFlockVectorEnv

#: Drawn failures at step 3 (3 of 9 robots) and sensing noise, so the generators' states matter too.
OPTIONS = {"n_robots": 9, "max_cycles": 7, "failure_fraction": 0.3, "failure_step": 3, "sensing_noise": 0.05}
SCHEDULE = {1: 5, 4: 2}
SEED = 11
STEPS = 10  # past max_cycles: the vector envs reset on their own and draw the next episode's failures
COPIERS = {
    "pickle": lambda env: pickle.loads(pickle.dumps(env)),
    "deepcopy": copy.deepcopy,
    "cloudpickle": lambda env: cloudpickle.loads(cloudpickle.dumps(env)),
}
#: When the copy is taken: before the first reset, right after it, after 1 step (no robot failed
#: yet), after 3 steps (the drawn failures just happened) and after 5 (every failure has happened).
WHEN = (None, 0, 1, 3, 5)


def assert_same(a, b, where="") -> None:
    """Equal, recursively, arrays bit for bit (NaN equal to NaN) and of the same dtype."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), where
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, (np.ndarray, np.generic)):
        assert isinstance(b, (np.ndarray, np.generic)) and a.dtype == b.dtype, where
        if a.dtype == object:
            assert_same(a.tolist(), b.tolist(), where)
        else:
            assert np.array_equal(a, b, equal_nan=True), where
    else:
        assert a == b, where


def actions(step: int, shape: tuple[int, ...]) -> np.ndarray:
    """The same actions for original and copy, varying with the step."""
    return np.random.default_rng(step).uniform(0.0, 1.0, size=shape)


# ------------------------------------------------------------------------ the flavours
class ParallelDriver:
    def __init__(self, failed_agents: str) -> None:
        self.failed_agents = failed_agents

    def make(self):
        return aes_flock_v0.parallel_env(failed_agents=self.failed_agents, **OPTIONS)

    def reset(self, env):
        return env.reset(seed=SEED, options={"failures": SCHEDULE})

    def step(self, env, t):
        if not env.agents:
            return self.reset(env)
        rows = actions(t, (9, 3))
        return env.step({agent: rows[int(agent.split("_")[1])] for agent in env.agents})

    def alive(self, env):
        return env.unwrapped.alive.copy(), list(env.agents)


class CentralisedDriver:
    def make(self):
        return AESFlockCentralisedEnv(**OPTIONS)

    def reset(self, env):
        return env.reset(seed=SEED, options={"failures": SCHEDULE})

    def step(self, env, t):
        if env._episode.engine.ended[0]:
            return self.reset(env)
        return env.step(actions(t, (3,)))

    def alive(self, env):
        return env.alive.copy()


class VectorDriver:
    def make(self):
        return AESFlockVectorEnv(2, **OPTIONS)

    def reset(self, env):
        return env.reset(seed=SEED, options={"failures": [SCHEDULE, None]})

    def step(self, env, t):
        return env.step(actions(t, (2, 3)))

    def alive(self, env):
        return env.swarms.alive.copy()


class SB3Driver:
    def __init__(self, cls, rows: int) -> None:
        self.cls, self.rows = cls, rows

    def make(self):
        return self.cls(2, **OPTIONS)

    def reset(self, env):
        env.seed(SEED)
        env.set_options([{"failures": [SCHEDULE, None]}] * env.num_envs)
        return env.reset(), env.reset_infos

    def step(self, env, t):
        return env.step(actions(t, (self.rows, 3)))

    def alive(self, env):
        return env.swarms.alive.copy()


DRIVERS = {
    "parallel-remove": ParallelDriver("remove"),
    "parallel-mask": ParallelDriver("mask"),
    "centralised": CentralisedDriver(),
    "vector": VectorDriver(),
    "robot-vec": SB3Driver(AESFlockRobotVecEnv, 18),
    "sb3-vec": SB3Driver(AESFlockSB3VecEnv, 2),
}


def trajectory(driver, env, start: int, reset: bool):
    """Every return and alive mask from step ``start`` to STEPS (a reset first when asked)."""
    record = [driver.reset(env), driver.alive(env)] if reset else []
    for t in range(start, STEPS):
        record += [driver.step(env, t), driver.alive(env)]
    return record


def alive_masks(driver, env):
    """The alive masks along a fresh run of ``env``: the failures that happen in it."""
    record = trajectory(driver, env, 0, reset=True)
    masks = record[1::2]
    return [mask[0] if isinstance(mask, tuple) else mask for mask in masks]


@pytest.mark.parametrize("copier", list(COPIERS))
@pytest.mark.parametrize("flavour", list(DRIVERS))
def test_a_copy_goes_on_as_the_original_failures_included(flavour, copier):
    driver, copy_of = DRIVERS[flavour], COPIERS[copier]
    for when in WHEN:
        original = driver.make()
        if when is not None:
            driver.reset(original)
            for t in range(when):
                driver.step(original, t)
        clone = copy_of(original)
        start = 0 if when is None else when
        expected = trajectory(driver, original, start, reset=when is None)
        got = trajectory(driver, clone, start, reset=when is None)
        assert_same(expected, got, f"{flavour}, {copier}, copied at {when}")


@pytest.mark.parametrize("flavour", list(DRIVERS))
def test_the_runs_compared_have_failures_to_keep(flavour):
    # The comparison above means something only if robots fail in it: the schedule's and the draw's.
    driver = DRIVERS[flavour]
    masks = alive_masks(driver, driver.make())
    first = masks[0][0] if masks[0].ndim == 2 else masks[0]
    assert first.all()
    after = [mask[0] if mask.ndim == 2 else mask for mask in masks]
    assert not after[2][4] and after[2][1]  # the schedule: robot 4 fails at step 2 ...
    assert not after[5][1]  # ... and robot 1 at step 5
    if masks[0].ndim == 2:  # vector envs: the second swarm draws its 3 failures at step 3
        assert [int(mask[1].sum()) for mask in masks[:5]] == [9, 9, 9, 6, 6]


def arrays_of(root) -> dict[str, np.ndarray]:
    """Every array reachable from ``root`` through the package's objects and plain containers, by path."""
    found: dict[str, np.ndarray] = {}
    seen: set[int] = set()

    def walk(value, path: str) -> None:
        if id(value) in seen:
            return
        seen.add(id(value))
        if isinstance(value, np.ndarray):
            found[path] = value
        elif isinstance(value, dict):
            for key, item in value.items():
                walk(item, f"{path}[{key!r}]")
        elif isinstance(value, (list, tuple)):
            for i, item in enumerate(value):
                walk(item, f"{path}[{i}]")
        elif type(value).__module__.startswith("swarm_marl") and hasattr(value, "__dict__"):
            for key, item in vars(value).items():
                walk(item, f"{path}.{key}")

    walk(root, "env")
    return found


def shared_pairs(root) -> set[tuple[str, str]]:
    """The pairs of those arrays that share memory (views of one another or of one base)."""
    found = arrays_of(root)
    paths = sorted(found)
    return {(a, b) for i, a in enumerate(paths) for b in paths[i + 1:] if np.shares_memory(found[a], found[b])}


@pytest.mark.parametrize("flavour", list(DRIVERS))
def test_a_round_trip_keeps_which_arrays_share_memory(flavour):
    # The engine's masks, kernel argument groups and task view are views of its owning arrays; a copy
    # whose views were copied apart would step arrays that no mask or kernel reads.
    driver = DRIVERS[flavour]
    original = driver.make()
    driver.reset(original)
    for t in range(4):
        driver.step(original, t)
    pairs = shared_pairs(original)
    assert any("_alive" in a or "_alive" in b for a, b in pairs)  # the alive mask is a view of the masks
    for copy_of in COPIERS.values():
        assert shared_pairs(copy_of(original)) == pairs


def test_robots_fail_in_make_shared_vec_env_copies():
    from swarm_marl.integrations.supersuit import make_shared_vec_env

    env = aes_flock_v0.parallel_env(failed_agents="mask", **{**OPTIONS, "sensing_noise": 0.0})
    venv = make_shared_vec_env(env, 2)
    venv.seed(SEED)
    venv.reset()
    inactive = []
    for t in range(5):
        _, _, _, infos = venv.step(actions(t, (18, 3)))
        inactive.append(sum(not info["active"] for info in infos))
    assert inactive == [0, 0, 6, 6, 6]  # 3 of 9 robots in each of the 2 copies fail at step 3
