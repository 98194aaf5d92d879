"""TorchRL reads every env through its own wrappers: specs check, rollouts replay the env exactly."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from torchrl.envs import GymEnv, GymWrapper, PettingZooWrapper
from torchrl.envs.libs.gym import default_info_dict_reader
from torchrl.envs.utils import check_env_specs

import swarm_marl
from swarm_marl import aes_flock_v0, aes_flock_v1

MODULES = {"v0": aes_flock_v0, "v1": aes_flock_v1}

MAX_CYCLES = 6
OPTIONS = {"n_robots": 9, "max_cycles": MAX_CYCLES}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.mark.parametrize("task", list(MODULES))
@pytest.mark.parametrize("use_mask", [False, True], ids=["no-mask", "mask"])
@pytest.mark.parametrize("state_format", ["image", "flat"])
def test_pettingzoo_wrapper_specs_and_a_rollout_that_replays_the_env(use_mask, state_format, task):
    env = PettingZooWrapper(MODULES[task].parallel_env(state_format=state_format, **OPTIONS), use_mask=use_mask,
                            return_state=True)
    check_env_specs(env, seed=1)
    rollout = env.rollout(50, auto_reset=False, tensordict=env.reset(seed=5), break_when_any_done=True)
    # One group of the N robots; the episode ends by truncation after max_cycles, not earlier.
    assert rollout.batch_size == (MAX_CYCLES,)
    assert rollout["next", "done"].squeeze(-1).tolist() == [False] * (MAX_CYCLES - 1) + [True]
    assert rollout["next", "robot", "truncated"][-1].all() and not rollout["next", "robot", "terminated"].any()
    if use_mask:
        assert rollout["robot", "mask"].all()

    direct = MODULES[task].parallel_env(state_format=state_format, **OPTIONS)
    observations, infos = direct.reset(seed=5)
    np.testing.assert_array_equal(rollout["state"][0].numpy(), direct.state())
    for t in range(MAX_CYCLES):
        actions = dict(zip(direct.agents, rollout["robot", "action"][t].numpy()))
        observations, rewards, _, _, infos = direct.step(actions)
        nxt = rollout["next"][t]
        assert nxt["state"].shape == direct.state_space.shape
        np.testing.assert_array_equal(nxt["state"].numpy(), direct.state())
        np.testing.assert_array_equal(nxt["robot", "observation"].numpy(), np.stack(list(observations.values())))
        np.testing.assert_allclose(nxt["robot", "reward"].squeeze(-1).numpy(), list(rewards.values()), rtol=1e-6)
        np.testing.assert_allclose(nxt["robot", "info", "polarisation"].numpy(),
                                   [info["polarisation"] for info in infos.values()])


@pytest.mark.parametrize("env_id", list(swarm_marl.CENTRALISED_ENV_IDS.values()))
def test_gym_env_by_id_specs_and_rollout(env_id):
    # GymEnv probes the constructor with frameskip and retries without it on "unexpected keyword argument".
    env = GymEnv(env_id, **OPTIONS)
    check_env_specs(env, seed=1)
    rollout = env.rollout(50, break_when_any_done=True)
    assert rollout.batch_size == (MAX_CYCLES,)
    assert rollout["next", "truncated"][-1].item() and not rollout["next", "terminated"].any()
    assert rollout["next", "observation"].shape == (MAX_CYCLES, *env.observation_spec["observation"].shape)


@pytest.mark.parametrize("env_id", list(swarm_marl.CENTRALISED_ENV_IDS.values()))
def test_gym_wrapper_with_the_default_info_reader_carries_every_info_key(env_id):
    env = GymWrapper(gym.make(env_id, **OPTIONS))
    env = env.set_info_dict_reader(default_info_dict_reader())
    check_env_specs(env, seed=1)
    rollout = env.rollout(50, auto_reset=False, tensordict=env.reset(seed=2), break_when_any_done=True)
    assert rollout.batch_size == (MAX_CYCLES,)

    direct = gym.make(env_id, **OPTIONS)
    _, reset_info = direct.reset(seed=2)
    for key, value in reset_info.items():
        np.testing.assert_allclose(rollout[key][0].numpy(), value, err_msg=key)
    for t in range(MAX_CYCLES):
        _, reward, _, _, info = direct.step(rollout["action"][t].numpy())
        assert set(info) == set(reset_info)
        for key, value in info.items():
            np.testing.assert_allclose(rollout["next", key][t].numpy(), value, err_msg=key)
        np.testing.assert_allclose(rollout["next", "reward"][t].item(), reward, rtol=1e-6)


FAILING = {**OPTIONS, "failure_fraction": 0.25, "failure_step": 3}


def test_remove_under_pettingzoo_wrapper_warns_at_the_reset_that_cuts_the_episode_naming_mask():
    env = PettingZooWrapper(aes_flock_v1.parallel_env(**FAILING), use_mask=True)
    with pytest.warns(UserWarning, match='failed_agents="mask"') as caught:
        rollout = env.rollout(10, break_when_any_done=False)  # TorchRL resets at the done of step 3
    assert rollout["next", "done"].squeeze(-1).tolist()[:3] == [False, False, True]  # cut at the failure
    assert len([w for w in caught if "failed_agents" in str(w.message)]) == 1  # once per env

    # TorchRL's recipe for agents that leave (done_on_any=False) sends the failed robots' actions.
    env = PettingZooWrapper(aes_flock_v1.parallel_env(**FAILING), use_mask=True, done_on_any=False)
    with pytest.raises(ValueError, match=r'robot_\d+ failed and left the episode .*needs failed_agents="mask"'):
        env.rollout(10, break_when_any_done=False)


def test_mask_under_pettingzoo_wrapper_keeps_the_episode_and_says_nothing():
    import warnings

    env = PettingZooWrapper(aes_flock_v1.parallel_env(failed_agents="mask", **FAILING), use_mask=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        warnings.filterwarnings("ignore", "PettingZoo in TorchRL is tested", UserWarning)
        rollout = env.rollout(2 * MAX_CYCLES, break_when_any_done=False)
    done = rollout["next", "done"].squeeze(-1).tolist()
    assert done == ([False] * (MAX_CYCLES - 1) + [True]) * 2  # whole episodes, through the failures


def test_a_plain_pettingzoo_loop_under_remove_does_not_warn():
    import warnings

    env = aes_flock_v1.parallel_env(**FAILING)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        for seed in (0, 1):  # the agents left act to the end of each episode, then reset
            env.reset(seed=seed)
            while env.agents:
                env.step({agent: np.full(3, 0.5, dtype=np.float32) for agent in env.agents})
    assert env._episode.alive.sum() == 7  # round(0.25 x 9) robots failed in the last episode
