"""The batched path against the single envs it replaces, swarm by swarm.

Seeds: vector seed s gives swarm b the seed s + b, so each swarm must equal a single env reset with
``seed=s + b`` and reset without a seed after each of its episodes (Gymnasium's SyncVectorEnv and
SB3's DummyVecEnv do exactly that). The comparisons allow 1e-12, though the paths are bitwise equal.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from swarm_marl import AESFlockCentralisedEnv, AESFlockEnv
from swarm_marl.config import AESFlockConfig
from swarm_marl.core import build_lattice, dynamics
from swarm_marl.vector import AESFlockRobotVecEnv, AESFlockSB3VecEnv, AESFlockVectorEnv, BatchedSwarms

TOL = 1e-12

# Small swarms, noise on, short episodes (autoresets inside the horizon); one diverging setup so that
# terminations interleave with truncations.
CONFIGS = {
    "noisy": {"n_robots": 25, "sensing_noise": 0.05, "heading_noise": 0.05, "max_cycles": 6},
    "hex_explicit_substeps": {"n_robots": 30, "lattice": "hex", "integrator": "explicit", "substeps": 2, "heading_noise": 0.02,
                                  "preset": "trpo", "image_channels": 4, "max_cycles": 5},
    "diverging": {"n_robots": 16, "v0": 2.0, "divergence_factor": 1.1, "max_cycles": 9},
    "default_n100": {"max_cycles": 4},
    "task_v1": {"task": "v1", "n_robots": 16, "heading_noise": 0.02, "max_cycles": 5},
}


def random_actions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Mostly inside [0, 1], some outside (exercises the clipping count)."""
    return rng.uniform(-0.1, 1.1, size=shape).astype(np.float32)


def close(a, b) -> bool:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= TOL))


def assert_infos_equal(ours: dict, theirs: dict, path: str = "info") -> None:
    """Gymnasium vector infos: same keys and masks; equal values where the mask is set."""
    assert set(ours) == set(theirs), (path, sorted(set(ours) ^ set(theirs)))
    for key, value in theirs.items():
        if key.startswith("_"):
            np.testing.assert_array_equal(ours[key], value, err_msg=f"{path}.{key}")
            continue
        if isinstance(value, dict):
            assert_infos_equal(ours[key], value, f"{path}.{key}")
            continue
        mask = theirs[f"_{key}"]
        if key != "final_obs" and mask.any():
            # SyncVectorEnv makes each key's array from the single env's values (an object array for
            # np.bool_, which it does not count as a number, with None where the mask is unset):
            # equal dtypes mean the single env's infos hold numpy scalars of the vector env's dtypes.
            theirs_dtype = value.dtype if value.dtype != object else np.asarray(list(value[mask])).dtype
            assert ours[key].dtype == theirs_dtype, (path, key, ours[key].dtype, theirs_dtype)
        for b in np.flatnonzero(mask):
            if key == "final_obs":
                assert close(ours[key][b], value[b]), f"{path}.{key}[{b}]"
            else:
                assert close(ours[key][b], value[b]), f"{path}.{key}[{b}]: {ours[key][b]} != {value[b]}"


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_vector_env_equals_sync_vector_env_of_single_envs(name: str, mode: AutoresetMode) -> None:
    options, batch = CONFIGS[name], 3
    ours = AESFlockVectorEnv(batch, autoreset_mode=mode, **options)
    theirs = SyncVectorEnv([lambda: AESFlockCentralisedEnv(**options) for _ in range(batch)], autoreset_mode=mode)
    assert ours.metadata["autoreset_mode"] == mode
    assert ours.single_observation_space == theirs.single_observation_space
    assert ours.single_action_space == theirs.single_action_space
    obs_a, info_a = ours.reset(seed=11)
    obs_b, info_b = theirs.reset(seed=11)
    assert close(obs_a, obs_b)
    assert_infos_equal(info_a, info_b)
    rng = np.random.default_rng(0)
    terminated = truncated = 0
    for _ in range(22):
        actions = random_actions(rng, (batch, 3))
        out_a, out_b = ours.step(actions), theirs.step(actions)
        for x, y in zip(out_a[:4], out_b[:4]):
            assert close(x, y)
        assert out_a[2].dtype == np.bool_ and out_a[3].dtype == np.bool_
        assert_infos_equal(out_a[4], out_b[4])
        assert ours.observation_space.contains(out_a[0])
        terminated, truncated = terminated + int(np.sum(out_a[2])), truncated + int(np.sum(out_a[3]))
    assert terminated + truncated >= batch * 2  # autoresets happened inside the horizon
    if name == "diverging":  # both kinds of episode end, compared with the single envs
        assert terminated > 0 and truncated > 0, (terminated, truncated)


def test_vector_env_partial_reset_and_exact_state() -> None:
    options = CONFIGS["noisy"]
    env = AESFlockVectorEnv(4, **options)
    env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(3):
        env.step(random_actions(rng, (4, 3)))
    before = env.positions.copy()
    mask = np.array([False, True, False, False])
    obs, info = env.reset(seed=[None, 42, None, None], options={"reset_mask": mask})
    np.testing.assert_array_equal(info["_step"], mask)
    single = AESFlockCentralisedEnv(**options)
    single_obs, _ = single.reset(seed=42)
    assert close(obs[1], single_obs)
    np.testing.assert_array_equal(env.positions[[0, 2, 3]], before[[0, 2, 3]])  # the others untouched
    # exact state, as the single env's reset options
    lattice = build_lattice(AESFlockConfig.from_kwargs(**options))
    positions = lattice.nominal_positions + 0.25
    headings = np.linspace(-1.0, 1.0, lattice.n_robots)
    obs, _ = env.reset(seed=0, options={"positions": positions, "headings": headings})
    single_obs, _ = single.reset(seed=0, options={"positions": positions, "headings": headings})
    for b in range(4):
        np.testing.assert_array_equal(env.positions[b], positions)
        assert close(obs[b], single_obs)
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.zeros(4, dtype=bool)})


def test_vector_env_rejects_bad_actions_without_changing_state() -> None:
    env = AESFlockVectorEnv(3, n_robots=25)
    with pytest.raises(ResetNeeded):
        env.step(np.zeros((3, 3)))
    env.reset(seed=0)
    before = env.positions.copy()
    bad = np.full((3, 3), 0.5)
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="swarm 2"):
        env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((2, 3)))
    np.testing.assert_array_equal(env.positions, before)
    _, _, _, _, info = env.step(np.full((3, 3), 2.0))  # finite values outside the box are clipped
    np.testing.assert_array_equal(info["n_clipped_actions"], [3, 3, 3])


def test_sb3_vec_env_equals_dummy_vec_env_of_single_envs() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    options, batch = dict(CONFIGS["diverging"], max_cycles=5), 3
    ours = AESFlockSB3VecEnv(batch, **options)
    theirs = DummyVecEnv([lambda: AESFlockCentralisedEnv(**options) for _ in range(batch)])
    ours.seed(5)
    theirs.seed(5)
    assert close(ours.reset(), theirs.reset())
    rng = np.random.default_rng(2)
    kinds = set()
    for _ in range(16):
        actions = random_actions(rng, (batch, 3))
        obs_a, rew_a, done_a, infos_a = ours.step(actions)
        obs_b, rew_b, done_b, infos_b = theirs.step(actions)
        assert close(obs_a, obs_b) and close(rew_a, rew_b) and rew_a.dtype == rew_b.dtype
        np.testing.assert_array_equal(done_a, done_b)
        for a, b in zip(infos_a, infos_b):
            assert set(a) == set(b)
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            if "terminal_observation" in b:
                assert close(a["terminal_observation"], b["terminal_observation"])
                kinds.add("truncated" if b["TimeLimit.truncated"] else "terminated")
            for key, value in b.items():
                if key not in ("terminal_observation", "TimeLimit.truncated"):
                    assert close(a[key], value) and type(a[key]) is type(value), key
        for a, b in zip(ours.reset_infos, theirs.reset_infos):
            assert a.keys() == b.keys() and all(close(a[k], b[k]) for k in b)
    assert kinds == {"truncated", "terminated"}


@pytest.mark.parametrize("task", ["v0", "v1"])
@pytest.mark.parametrize("reward_mode", ["team", "local"])
def test_robot_vec_env_equals_parallel_envs(reward_mode: str, task: str) -> None:
    options = {"n_robots": 20, "sensing_noise": 0.1, "heading_noise": 0.05, "max_cycles": 4, "reward_mode": reward_mode,
               "task": task}
    swarms, n = 3, 20
    ours = AESFlockRobotVecEnv(swarms, **options)
    assert ours.num_envs == swarms * n
    envs = [AESFlockEnv(**options) for _ in range(swarms)]
    ours.seed(9)
    obs_a = ours.reset()
    obs_b = np.concatenate([np.stack(list(env.reset(seed=9 + b)[0].values())) for b, env in enumerate(envs)])
    assert close(obs_a, obs_b)
    assert ours.observation_space == envs[0].observation_space("robot_0")
    rng = np.random.default_rng(4)
    for _ in range(10):
        actions = random_actions(rng, (swarms * n, 3))
        obs_a, rew_a, done_a, infos_a = ours.step(actions)
        for b, env in enumerate(envs):
            rows = slice(b * n, (b + 1) * n)
            obs, rew, term, trunc, _ = env.step(dict(zip(env.agents, actions[rows])))
            obs = np.stack(list(obs.values()))
            done = term["robot_0"] or trunc["robot_0"]
            assert close(rew_a[rows], np.array(list(rew.values()), dtype=np.float32))
            assert all(done_a[rows] == done)
            if done:
                assert close(np.stack([infos_a[k]["terminal_observation"] for k in range(b * n, (b + 1) * n)]), obs)
                assert infos_a[b * n]["TimeLimit.truncated"] == (trunc["robot_0"] and not term["robot_0"])
                obs = np.stack(list(env.reset()[0].values()))
            assert close(obs_a[rows], obs)


def test_batched_swarms_shared_rng_equals_core_step_on_a_batch() -> None:
    """rng_mode="shared" draws the batch's noise as one dynamics.step call on the whole batch does."""
    config = AESFlockConfig(n_robots=36, sensing_noise=0.1, heading_noise=0.1, substeps=2)
    swarms = BatchedSwarms(config, 5, rng_mode="shared")
    swarms.seed(7)
    swarms.reset()
    rng = np.random.default_rng(7)
    state = dynamics.initial_state(swarms.lattice, config, rng, 5)
    np.testing.assert_array_equal(swarms.positions, state.positions)
    actions = np.random.default_rng(0).uniform(0, 1, (100, 5, 3))
    for t in range(100):
        swarms.step(actions[t])
        state = dynamics.step(state, actions[t][:, None, :] * config.action_bounds, swarms.lattice, config, rng)
        np.testing.assert_array_equal(swarms.positions, state.positions)
        np.testing.assert_array_equal(swarms.headings, state.headings)
        np.testing.assert_array_equal(swarms.unit_forces, state.unit_forces)


def test_sb3_and_sb3_contrib_train_on_the_vec_envs() -> None:
    from sb3_contrib import TRPO
    from stable_baselines3 import PPO, TD3
    from stable_baselines3.common.vec_env import VecMonitor

    centralised = VecMonitor(AESFlockSB3VecEnv(4, n_robots=16, max_cycles=20))
    PPO("MlpPolicy", centralised, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu").learn(64)
    TD3("MlpPolicy", centralised, learning_starts=8, train_freq=4, gradient_steps=1, buffer_size=500, seed=0,
        device="cpu").learn(48)
    TRPO("MlpPolicy", centralised, n_steps=16, batch_size=32, seed=0, device="cpu").learn(64)
    assert len(centralised.episode_returns) > 0

    robots = VecMonitor(AESFlockRobotVecEnv(2, n_robots=16, max_cycles=10, reward_mode="local"))
    model = PPO("MlpPolicy", robots, n_steps=8, batch_size=64, n_epochs=1, seed=0, device="cpu").learn(2 * 16 * 16)
    assert model.num_timesteps >= 2 * 16 * 16
