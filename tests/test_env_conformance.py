"""PettingZoo's and Gymnasium's own checkers on every published configuration of both tasks, plus what they miss."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test, seed_test
from pettingzoo.test.state_test import state_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import swarm_marl
from swarm_marl import aes_flock_v0, aes_flock_v1
from swarm_marl.vector import AESFlockVectorEnv

#: Each task's per-robot module and the Gymnasium id of its centralised env.
MODULES = {"v0": aes_flock_v0, "v1": aes_flock_v1}
TASKS = list(MODULES)

CONFIGURATIONS = [
    {"n_robots": 25},
    {"n_robots": 100},
    {"n_robots": 30, "sensing_noise": 0.1, "heading_noise": 0.05},
    {"n_robots": 20, "lattice": "hex", "reward_mode": "local", "image_channels": 4},
]
IDS = ["n25", "n100", "noise-n30", "hex-local-4ch"]
#: Configurations of one task only: v0's second preset.
TASK_CONFIGURATIONS = [("v0", {"n_robots": 25, "preset": "trpo"}), ("v1", {"n_robots": 25, "action_bounds_override": (1, 50, 1.2)})]
ALL = [(task, options) for task in TASKS for options in CONFIGURATIONS] + TASK_CONFIGURATIONS
ALL_IDS = [f"{task}-{name}" for task in TASKS for name in IDS] + ["v0-trpo", "v1-override"]


@pytest.mark.parametrize(("task", "options"), ALL, ids=ALL_IDS)
def test_pettingzoo_parallel_and_aec_api(task, options):
    module = MODULES[task]
    parallel_api_test(module.parallel_env(**options), num_cycles=60)
    api_test(module.env(**options), num_cycles=20)


@pytest.mark.parametrize(("task", "options"), ALL, ids=ALL_IDS)
def test_pettingzoo_seed_tests(task, options):
    module = MODULES[task]
    seed_test(lambda: module.env(**options), num_cycles=10)
    parallel_seed_test(lambda: module.parallel_env(**options), num_cycles=10)


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("options", [CONFIGURATIONS[0], *CONFIGURATIONS[2:]], ids=["n25", "noise-n30", "hex-local-4ch"])
def test_pettingzoo_state_test(task, options):
    state_test(MODULES[task].env(**options), MODULES[task].parallel_env(**options))


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("state_format", ["flat", "hwc"])
def test_pettingzoo_state_test_in_every_state_format(task, state_format):
    options = {"n_robots": 20, "lattice": "hex", "image_channels": 4, "state_format": state_format}
    state_test(MODULES[task].env(**options), MODULES[task].parallel_env(**options))


@pytest.mark.parametrize("task", TASKS)
def test_pettingzoo_max_cycles_test(task):
    max_cycles_test(MODULES[task])


@pytest.mark.parametrize("task", TASKS)
def test_pettingzoo_render_test(task):
    render_test(lambda render_mode=None: MODULES[task].env(n_robots=16, render_mode=render_mode))


@pytest.mark.parametrize(
    ("task", "options"),
    [("v0", {}), ("v0", {"preset": "trpo"}), ("v0", {"n_robots": 30, "image_channels": 4, "sensing_noise": 0.1}),
     ("v1", {}), ("v1", {"n_robots": 30, "image_channels": 4, "sensing_noise": 0.1})],
    ids=["v0-ddpg", "v0-trpo", "v0-4ch", "v1", "v1-4ch"],
)
def test_gymnasium_check_env_passes_without_warnings(task, options):
    env = gym.make(swarm_marl.CENTRALISED_ENV_IDS[task], **options)
    assert env.unwrapped.config.task == task
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("task", TASKS)
def test_sb3_check_env_has_no_errors_only_the_expected_advisories(task):
    env = gym.make(swarm_marl.CENTRALISED_ENV_IDS[task])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env)
    # The paper's own spaces: a small float32 image and a [0, 1] action box. Kept on purpose.
    advisories = [str(w.message) for w in caught]
    assert len(advisories) == 4
    assert all(("image" in text or "36x36" in text or "action space" in text) for text in advisories), advisories


def run_actions(env, seed: int, steps: int, action_seed: int):
    rng = np.random.default_rng(action_seed)
    observations, _ = env.reset(seed=seed)
    trace = [np.stack(list(observations.values()))]
    rewards = []
    for _ in range(steps):
        actions = {agent: rng.random(3).astype(np.float32) for agent in env.agents}
        observations, reward, _, _, _ = env.step(actions)
        if observations:
            trace.append(np.stack(list(observations.values())))
        rewards.append(list(reward.values()))
    return np.array(trace), np.array(rewards), env.positions.copy(), env.headings.copy()


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("options", [{}, {"sensing_noise": 0.1, "heading_noise": 0.05}], ids=["plain", "noise"])
def test_full_length_episodes_are_deterministic_under_a_seed(options, task):
    """parallel_seed_test (PettingZoo <= 1.27) checks a single step; this checks all 1000."""
    module = MODULES[task]
    first = run_actions(module.parallel_env(n_robots=25, **options), seed=5, steps=1000, action_seed=1)
    second = run_actions(module.parallel_env(n_robots=25, **options), seed=5, steps=1000, action_seed=1)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)
    other = run_actions(module.parallel_env(n_robots=25, **options), seed=6, steps=10, action_seed=1)
    assert not np.array_equal(first[0][:11], other[0])


@pytest.mark.parametrize("task", TASKS)
def test_centralised_full_episode_is_deterministic_and_seeds_differ(task):
    def episode(seed):
        env = gym.make(swarm_marl.CENTRALISED_ENV_IDS[task], n_robots=25, heading_noise=0.05)
        observation, _ = env.reset(seed=seed)
        observations, rewards = [observation], []
        action_rng = np.random.default_rng(0)
        truncated = False
        while not truncated:
            observation, reward, terminated, truncated, _ = env.step(action_rng.random(3).astype(np.float32))
            observations.append(observation)
            rewards.append(reward)
            assert not terminated
        return np.array(observations), np.array(rewards)

    first, second = episode(3), episode(3)
    assert len(first[1]) == 1000
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert not np.array_equal(first[0][0], episode(4)[0][0])


def test_pickle_round_trip_continues_identically():
    env = aes_flock_v0.parallel_env(n_robots=25, sensing_noise=0.1, render_mode="rgb_array")
    env.reset(seed=2)
    env.render()  # a live renderer must not stop pickling
    action = {agent: np.full(3, 0.5, dtype=np.float32) for agent in env.agents}
    for _ in range(10):
        env.step(action)
    clone = pickle.loads(pickle.dumps(env))
    a = env.step(action)
    b = clone.step(action)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(a[0][agent], b[0][agent])
        assert a[1][agent] == b[1][agent]
    central = gym.make(swarm_marl.CENTRALISED_ENV_ID, n_robots=25).unwrapped
    central.reset(seed=1)
    copy = pickle.loads(pickle.dumps(central))
    np.testing.assert_array_equal(central.step(np.ones(3))[0], copy.step(np.ones(3))[0])


def test_truncation_empties_agents_in_the_same_step():
    env = aes_flock_v0.parallel_env(n_robots=9, max_cycles=7)
    env.reset(seed=0)
    for _ in range(7):
        assert len(env.agents) == 9
        _, _, terminations, truncations, _ = env.step({agent: np.ones(3) for agent in env.agents})
    assert all(truncations.values()) and not any(terminations.values())
    assert env.agents == []


def test_rgb_array_frames_show_the_swarm():
    env = gym.make(swarm_marl.CENTRALISED_ENV_ID, n_robots=16, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    assert (frame != 255).any(axis=2).mean() > 0.001  # robots and bonds drawn on the white background
    env.close()


def test_nothing_imports_pygame_until_render():
    import subprocess
    import sys

    code = (
        "import sys, numpy as np, swarm_marl; from swarm_marl import aes_flock_v0\n"
        "e = aes_flock_v0.parallel_env(n_robots=9, render_mode='rgb_array'); e.reset(seed=0)\n"
        "e.step({a: np.ones(3) for a in e.agents})\n"
        "assert 'pygame' not in sys.modules, 'pygame imported before render()'\n"
        "assert e.render().shape == (600, 600, 3) and 'pygame' not in sys.modules  # frames are Pillow's\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env={"SDL_VIDEODRIVER": "dummy", **__import__("os").environ})


def test_spaces_are_cached_objects():
    env = aes_flock_v0.parallel_env(n_robots=9)
    assert env.observation_space("robot_3") is env.observation_space("robot_3")
    assert env.action_space("robot_3") is env.action_space("robot_0")


def test_each_id_names_one_env_with_its_task():
    """Gymnasium ids are the centralised envs, PettingZoo ids the per-robot ones; an id's task is fixed."""
    import pettingzoo

    for task, env_id in swarm_marl.CENTRALISED_ENV_IDS.items():
        env = gym.make(env_id)
        assert isinstance(env.unwrapped, swarm_marl.AESFlockCentralisedEnv) and env.unwrapped.config.task == task
        other = "v1" if task == "v0" else "v0"
        with pytest.raises(ValueError, match=rf"task={other!r} is invalid.*expected {task!r}"):
            gym.make(env_id, task=other)
        with pytest.raises(ValueError, match=rf"task={other!r} is invalid.*expected {task!r}"):
            MODULES[task].parallel_env(task=other)
        vector = gym.make_vec(env_id, 3, vectorization_mode="vector_entry_point", n_robots=9)
        assert isinstance(vector, AESFlockVectorEnv) and vector.num_envs == 3
        assert vector.config.task == task and vector.config.n_robots == 9
    for task, env_id in swarm_marl.ROBOTS_ENV_IDS.items():
        env = pettingzoo.make("parallel", env_id, n_robots=9)
        assert isinstance(env, swarm_marl.AESFlockEnv) and env.config.task == task
        assert env.metadata["name"] == f"aes_flock_{task}"
        aec = pettingzoo.make("aec", env_id, n_robots=9)
        assert aec.unwrapped.config.task == task
