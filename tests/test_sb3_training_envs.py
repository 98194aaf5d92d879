"""The SB3 learners train on the package's vector envs exactly as they trained on DummyVecEnv / SuperSuit.

Each learner is trained twice from the same seed: on its training env (``AESFlockSB3VecEnv``,
``AESFlockRobotVecEnv``) and on the path it used before, rebuilt here (SB3's ``DummyVecEnv`` over
the factory's single envs; the ParallelEnv through SuperSuit with
:mod:`swarm_marl.integrations.supersuit`'s fixes). The learned parameters must be equal
tensor for tensor (``torch.equal``) and the episode records and progress reports equal value for
value, so that the committed v0 policies and results keep reproducing. Two envs: sensing and heading
noise with episodes cut by the time limit (bootstrapped), and a swarm that diverges (terminated,
not bootstrapped); one and two swarms stepped in parallel.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv

from swarm_marl import AESFlockCentralisedEnv, AESFlockEnv
from swarm_marl.algorithms.common.sb3_training import EpisodeRecorder, shared_training_env
from swarm_marl.algorithms.ddpg.sb3 import PaperDDPG
from swarm_marl.algorithms.ppo.sb3 import SharedPPO
from swarm_marl.algorithms.td3.sb3 import SharedTD3
from swarm_marl.algorithms.trpo.sb3 import PaperTRPO
from swarm_marl.api import TrainingCallback
from swarm_marl.integrations.supersuit import make_shared_vec_env

N = 16
ENVS = {
    # heading and sensing noise (the reset observation draws them too); 2 episodes per swarm cut at 10 steps
    "noisy_truncated": ({"n_robots": N, "max_cycles": 10, "sensing_noise": 0.05, "heading_noise": 0.05}, 20),
    # no springs at speed 2: every episode ends by divergence after 5 steps, 4 per swarm
    "diverging_v1": ({"n_robots": N, "max_cycles": 50, "v0": 2.0, "divergence_factor": 1.5,
                      "action_bounds_override": (0.0, 0.0, 0.0), "task": "v1"}, 20),
}
LEARNERS = {
    "ddpg": PaperDDPG(learning_starts=6, hidden=(32, 32)),
    "ddpg_2_envs": PaperDDPG(learning_starts=6, hidden=(32, 32), n_envs=2, noise="normal"),
    "trpo": PaperTRPO(batch_size=8, hidden=(32, 32), value_batch_size=4, value_epochs=2),
    "trpo_2_envs": PaperTRPO(batch_size=8, n_envs=2, hidden=(32, 32), value_batch_size=4, value_epochs=2),
    "ppo_shared": SharedPPO(n_steps=4, hidden=(16, 16)),
    "ppo_shared_2_copies": SharedPPO(n_steps=4, hidden=(16, 16), n_copies=2),
    "td3_shared": SharedTD3(learning_starts=3, hidden=(32, 32), batch_size=64),
    "td3_shared_2_copies": SharedTD3(learning_starts=3, hidden=(32, 32), batch_size=64, n_copies=2),
}


class _Log(TrainingCallback):
    def __init__(self) -> None:
        self.records: list = []
        self.progress: list[tuple[int, int]] = []

    def on_episode(self, record) -> None:
        self.records.append(record)

    def on_progress(self, steps: int, total_steps: int) -> None:
        self.progress.append((steps, total_steps))


def _train(learner, options: dict, budget: int, old_path: bool, monkeypatch) -> tuple[dict, _Log, EpisodeRecorder]:
    central = learner.setting == "centralised"

    def factory():
        return AESFlockCentralisedEnv(**options) if central else AESFlockEnv(**options)

    made: list[EpisodeRecorder] = []
    build = type(learner).make_recorder

    def recorder(self, env_options):
        if not old_path:
            made.append(build(self, env_options))
        elif central:  # the learners' training env before: SB3's DummyVecEnv over the factory's envs
            made.append(EpisodeRecorder(DummyVecEnv([factory] * self.n_envs)))
        else:  # and the ParallelEnv through SuperSuit
            made.append(EpisodeRecorder(make_shared_vec_env(factory(), self.n_copies), agents_per_swarm=N))
        return made[0]

    with monkeypatch.context() as patch:
        patch.setattr(type(learner), "make_recorder", recorder)
        log = _Log()
        policy = learner.train(factory, budget, seed=7, callback=log)
    return {name: t.detach().clone() for name, t in policy.policy.state_dict().items()}, log, made[0]


@pytest.mark.parametrize("env", list(ENVS))
@pytest.mark.parametrize("name", list(LEARNERS))
def test_training_on_the_vector_envs_equals_training_on_dummy_vec_env_and_supersuit(name: str, env: str,
                                                                                     monkeypatch) -> None:
    learner, (options, steps) = LEARNERS[name], ENVS[env]
    copies = getattr(learner, "n_envs", None) or learner.n_copies
    budget = steps * copies  # the budget counts every swarm's steps
    new_params, new_log, new_recorder = _train(learner, options, budget, False, monkeypatch)
    old_params, old_log, old_recorder = _train(learner, options, budget, True, monkeypatch)
    assert type(new_recorder.venv).__module__ == "swarm_marl.vector.sb3"
    assert type(old_recorder.venv).__name__ in ("DummyVecEnv", "SB3SuperSuitVecEnv")

    assert new_params.keys() == old_params.keys()
    assert [n for n in new_params if not th.equal(new_params[n], old_params[n])] == []
    assert new_log.records == old_log.records and new_log.progress == old_log.progress
    assert (new_recorder.action_components, new_recorder.bound_components) == (
        old_recorder.action_components, old_recorder.bound_components)
    # what the two envs were made to exercise, so that the equality above covers it
    diverged = [record.diverged for record in new_log.records]
    assert len(diverged) >= 2 * copies
    assert all(diverged) if env == "diverging_v1" else not any(diverged)
    assert len({record.episode_return for record in new_log.records}) == len(diverged)


def test_training_refuses_a_wrapped_env_whose_wrapper_it_would_ignore() -> None:
    from gymnasium.wrappers import TransformReward

    def factory():
        return TransformReward(AESFlockCentralisedEnv(n_robots=N, max_cycles=5), lambda reward: 2 * reward)

    with pytest.raises(TypeError, match="wrapped AESFlockCentralisedEnv"):
        PaperTRPO(batch_size=8).train(factory, 8, seed=0)


def test_shared_training_env_records_a_swarm_episode_only_when_every_robot_row_ends() -> None:
    """With robot failures a failed robot's row ends alone (robot 0 here, at step 3); the swarm's
    episode goes on to the time limit."""
    recorder = shared_training_env({"n_robots": N, "max_cycles": 8}, 1)
    recorder.set_options({"failures": [{0: 3}]})
    recorder.seed(0)
    recorder.reset()
    ended_rows = []
    for _ in range(8):
        _, _, dones, _ = recorder.step(np.full((N, 3), 0.5, dtype=np.float32))
        ended_rows.append(int(dones.sum()))
    assert ended_rows[2] == 1 and ended_rows[-1] == N  # the failure, then the swarm's end
    records = recorder.pop_records()
    assert [(record.episode, record.length, record.env_steps) for record in records] == [(0, 8, 8)]


def _parameters(policy) -> dict[str, th.Tensor]:
    return {name: tensor.clone() for name, tensor in policy.policy.state_dict().items()}


@pytest.mark.parametrize(
    ("algorithm", "budget"),
    [(SharedPPO(n_steps=16, hidden=(16, 16)), 48), (SharedTD3(learning_starts=5, hidden=(32, 32), batch_size=64), 25)],
)
def test_same_seed_gives_identical_learned_parameters(algorithm, budget: int) -> None:
    factory = lambda: AESFlockEnv(n_robots=N, max_cycles=20)
    first = _parameters(algorithm.train(factory, budget, seed=5))
    again = _parameters(algorithm.train(factory, budget, seed=5))
    other = _parameters(algorithm.train(factory, budget, seed=6))
    assert first.keys() == again.keys()
    assert all(th.equal(first[name], again[name]) for name in first)
    assert any(not th.equal(first[name], other[name]) for name in first)
