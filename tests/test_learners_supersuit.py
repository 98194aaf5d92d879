"""The SuperSuit -> SB3 adapter: seeding works and reproduces runs, time limits reach SB3 as such.

With SuperSuit 3.11 and SB3 2.9, ``PPO(..., seed=s)`` on SuperSuit's own wrapper raises
``'ConcatVecEnv' object has no attribute 'seed'`` and time-limit truncations arrive as plain
terminations; :mod:`swarm_marl.integrations.supersuit` fixes both (and keeps the last
step's infos), and these tests hold it to that.
"""

from __future__ import annotations

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnvWrapper

from swarm_marl import aes_flock_v0
from swarm_marl.algorithms.common.networks import SigmoidGaussianPolicy
from swarm_marl.integrations.supersuit import make_shared_vec_env

N = 16
TRUNCATING = {"n_robots": N, "max_cycles": 5}
#: Robots that fly apart at speed 2 with no springs: diverged (terminated) after 5 steps.
DIVERGING = {
    "n_robots": N,
    "max_cycles": 50,
    "v0": 2.0,
    "divergence_factor": 1.5,
    "action_bounds_override": (0.0, 0.0, 0.0),
}


def _rollout(options: dict, seed: int | None, steps: int, copies: int = 2) -> tuple[list[np.ndarray], list[list[dict]]]:
    venv = make_shared_vec_env(aes_flock_v0.parallel_env(**options), copies)
    if seed is not None:
        venv.seed(seed)
    observations, infos = [venv.reset()], []
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs, _, _, info = venv.step(rng.random((venv.num_envs, 3), dtype=np.float32))
        observations.append(obs)
        infos.append(info)
    return observations, infos


def test_seeded_resets_reproduce_every_episode_and_differ_between_seeds() -> None:
    first, _ = _rollout(TRUNCATING, seed=123, steps=12)  # spans three episodes (auto-resets)
    again, _ = _rollout(TRUNCATING, seed=123, steps=12)
    other, _ = _rollout(TRUNCATING, seed=124, steps=12)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[0], other[0])
    # Copy i of the swarm starts from seed + i: copy 1 of seed 123 is copy 0 of seed 124.
    np.testing.assert_array_equal(first[0][N:], other[0][:N])
    # And the first observation is exactly the ParallelEnv's own reset from that seed.
    direct, _ = aes_flock_v0.parallel_env(**TRUNCATING).reset(seed=123)
    np.testing.assert_array_equal(first[0][:N], np.stack([direct[f"robot_{i}"] for i in range(N)]))


def test_time_limit_is_flagged_with_the_terminal_observation_and_last_infos() -> None:
    venv = make_shared_vec_env(aes_flock_v0.parallel_env(**TRUNCATING), 2)
    venv.seed(7)
    venv.reset()
    assert venv.reset_infos[0]["step"] == 0  # SB3's reset infos, unwrapped
    direct = aes_flock_v0.parallel_env(**TRUNCATING)
    direct.reset(seed=7)
    actions = np.full((2 * N, 3), 0.6, dtype=np.float32)
    for step in range(1, 6):
        observations, _, dones, infos = venv.step(actions)
        expected, *_ = direct.step({f"robot_{i}": actions[i] for i in range(N)})
        if step < 5:
            assert not dones.any() and not any("TimeLimit.truncated" in info for info in infos)
    assert dones.all()
    assert all(info["TimeLimit.truncated"] is True for info in infos)
    assert all(info["step"] == 5 for info in infos)  # the last step's infos, not the next reset's
    assert all(info["reset_info"]["step"] == 0 for info in infos)
    terminal = np.stack([infos[i]["terminal_observation"] for i in range(N)])
    np.testing.assert_array_equal(terminal, np.stack([expected[f"robot_{i}"] for i in range(N)]))
    assert not np.array_equal(observations[:N], terminal)  # the returned observation is the new episode's


def test_termination_is_not_flagged_as_truncation() -> None:
    _, infos = _rollout(DIVERGING, seed=0, steps=5, copies=1)
    last = infos[-1]
    assert all(info["diverged"] for info in last)
    assert all(info["TimeLimit.truncated"] is False for info in last)
    assert all("terminal_observation" in info for info in last)


class _RawRewards(VecEnvWrapper):
    """Keeps the rewards and infos that the env gave, before SB3 touches them."""

    def __init__(self, venv):
        super().__init__(venv)
        self.rewards, self.infos = [], []

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        observations, rewards, dones, infos = self.venv.step_wait()
        self.rewards.append(rewards.copy())
        self.infos.append(infos)
        return observations, rewards, dones, infos


def test_sb3_ppo_bootstraps_from_the_terminal_value_at_the_time_limit() -> None:
    venv = _RawRewards(make_shared_vec_env(aes_flock_v0.parallel_env(**TRUNCATING), 1))
    model = PPO(SigmoidGaussianPolicy, venv, n_steps=8, batch_size=64, seed=0, device="cpu")  # seed= used to raise
    _, callback = model._setup_learn(8 * venv.num_envs, None)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=8)
    raw = np.stack(venv.rewards)
    buffered = model.rollout_buffer.rewards
    end = 4  # the fifth step ends the episode by truncation
    with th.no_grad():
        terminal = np.stack([info["terminal_observation"] for info in venv.infos[end]])
        values = model.policy.predict_values(th.as_tensor(terminal)).numpy().ravel()
    np.testing.assert_allclose(buffered[end], raw[end] + model.gamma * values, rtol=1e-5)
    np.testing.assert_array_equal(np.delete(buffered, end, axis=0), np.delete(raw, end, axis=0))
    assert model.rollout_buffer.episode_starts[end + 1].all()
