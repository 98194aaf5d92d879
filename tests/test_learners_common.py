"""The shared SB3 pieces: the lean updates match SB3's own, episode records match run_episode."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch as th

import swarm_marl
from swarm_marl import aes_flock_v0
from swarm_marl.algorithms.common.networks import PaperCNN, PaperTD3Policy, SigmoidGaussianPolicy
from swarm_marl.algorithms.common.sb3_training import EpisodeRecorder
from swarm_marl.algorithms.common.threads import torch_threads
from swarm_marl.algorithms.ddpg.sb3 import LeanDDPG, PaperDDPG
from swarm_marl.algorithms.references import ConstantPolicy
from swarm_marl.algorithms.td3.sb3 import LeanTD3, SharedTD3
from swarm_marl.algorithms.trpo.fisher import _GaussianFisher
from swarm_marl.algorithms.trpo.sb3 import FisherTRPO, PaperTRPO
from swarm_marl.integrations.supersuit import make_shared_vec_env
from swarm_marl.rollout import run_episode

SMALL = {"n_robots": 16, "max_cycles": 30}


def _collected(model_class, policy_spec, env, **kwargs):
    """A model whose replay buffer holds 200 transitions and which has not been updated yet."""
    policy_class, policy_kwargs = policy_spec
    model = model_class(
        policy_class,
        env,
        learning_starts=10_000,
        buffer_size=2_000,
        policy_kwargs=policy_kwargs,
        seed=3,
        device="cpu",
        **kwargs,
    )
    model.learn(200 * env.num_envs)
    return model


def _state(model) -> dict[str, th.Tensor]:
    return {name: tensor.clone() for name, tensor in model.policy.state_dict().items()}


@pytest.mark.parametrize("kind", ["ddpg", "td3"])
def test_lean_td3_update_equals_sb3s_update(kind: str) -> None:
    from stable_baselines3 import TD3

    if kind == "ddpg":
        # Batch norm on, so that the copy of running statistics is covered too.
        spec = PaperDDPG(batch_norm=True).policy_spec()
        env = swarm_marl.AESFlockCentralisedEnv(**SMALL)
        from stable_baselines3.common.vec_env import DummyVecEnv

        lean = _collected(LeanDDPG, spec, DummyVecEnv([lambda: env]), batch_size=32, tau=0.001)
    else:
        spec = SharedTD3().policy_spec()
        lean = _collected(LeanTD3, spec, make_shared_vec_env(aes_flock_v0.parallel_env(**SMALL)), batch_size=64)
    reference = copy.deepcopy(lean)
    before = _state(lean)
    with torch_threads(1):
        np.random.seed(11)
        th.manual_seed(11)
        lean.train(gradient_steps=6, batch_size=lean.batch_size)
        np.random.seed(11)
        th.manual_seed(11)
        TD3.train(reference, gradient_steps=6, batch_size=reference.batch_size)
    after, expected = _state(lean), _state(reference)
    assert after.keys() == expected.keys()
    changed = [name for name in after if not th.equal(after[name], before[name])]
    assert any("critic_target" in name for name in changed) and any("actor." in name for name in changed)
    for name in after:
        assert th.allclose(after[name], expected[name], rtol=1e-5, atol=1e-7), name
    assert lean._n_updates == reference._n_updates == 6


def test_fisher_vector_product_equals_sb3_contribs() -> None:
    from sb3_contrib import TRPO
    from stable_baselines3.common.distributions import kl_divergence
    from stable_baselines3.common.vec_env import DummyVecEnv

    policy_class, policy_kwargs = PaperTRPO().policy_spec()
    env = DummyVecEnv([lambda: swarm_marl.AESFlockCentralisedEnv(**SMALL)] * 2)
    model = FisherTRPO(policy_class, env, n_steps=32, batch_size=32, policy_kwargs=policy_kwargs, seed=0, device="cpu")
    policy = model.policy
    with th.no_grad():
        policy.log_std.add_(th.tensor([0.3, -0.2, 0.1]))  # unequal stds, so each weight is checked
    observations = th.randn(64, *env.observation_space.shape)
    with th.no_grad():
        old = copy.copy(policy.get_distribution(observations))
    distribution = policy.get_distribution(observations)
    kl = kl_divergence(distribution, old).mean()
    objective = distribution.log_prob(th.rand(64, 3)).mean()
    params, _, grad_kl, _ = model._compute_actor_grad(kl, objective)
    fisher = _GaussianFisher(policy, params, observations)
    for vector in (th.randn_like(grad_kl), th.randn_like(grad_kl)):
        expected = TRPO.hessian_vector_product(model, params, grad_kl, vector)
        got = fisher.product(vector) + model.cg_damping * vector
        assert ((got - expected).norm() / expected.norm()).item() < 1e-5
    # The parameter swap leaves the policy's parameters as they were (real Parameters, with grads).
    assert all(isinstance(p, th.nn.Parameter) and p.requires_grad for p in policy.parameters())


def test_paper_networks_have_the_papers_shape_and_initialisation() -> None:
    env = swarm_marl.AESFlockCentralisedEnv()
    policy_class, kwargs = PaperDDPG().policy_spec()
    assert policy_class is PaperTD3Policy
    from stable_baselines3.common.utils import ConstantSchedule

    policy = PaperTD3Policy(env.observation_space, env.action_space, ConstantSchedule(1e-3), **kwargs)
    convs = [m for m in policy.actor.features_extractor.modules() if isinstance(m, th.nn.Conv2d)]
    assert [c.kernel_size for c in convs] == [(3, 3), (2, 2)]
    assert policy.actor.features_extractor.features_dim == 8 * 7 * 7
    linears = [m for m in policy.actor.mu if isinstance(m, th.nn.Linear)]
    assert [l.out_features for l in linears] == [200, 200, 3]
    assert linears[-1].weight.abs().max() <= 3e-3 and linears[-1].weight.abs().max() > 1e-3
    critic_linears = [m for m in policy.critic.q_networks[0] if isinstance(m, th.nn.Linear)]
    assert critic_linears[0].in_features == 8 * 7 * 7 + 3  # the action joins after the convolutions
    assert critic_linears[-1].weight.abs().max() <= 3e-4
    assert th.equal(policy.actor_target.mu[-2].weight, linears[-1].weight)  # targets copied after the init
    assert isinstance(policy.actor.optimizer, th.optim.SGD) and policy.actor.optimizer.defaults["momentum"] == 0.5


def test_sigmoid_gaussian_mean_lies_inside_the_box() -> None:
    env = swarm_marl.AESFlockCentralisedEnv(**SMALL)
    from stable_baselines3.common.utils import ConstantSchedule

    _, kwargs = PaperTRPO().policy_spec()
    policy = SigmoidGaussianPolicy(env.observation_space, env.action_space, ConstantSchedule(1e-3), **kwargs)
    with th.no_grad():
        policy.action_net.bias.fill_(50.0)
        mean = policy.action_mean(th.randn(5, *env.observation_space.shape))
    assert ((mean > 0) & (mean <= 1)).all()
    assert th.allclose(policy.log_std, th.full((3,), -1.6))
    with pytest.raises(ValueError, match="Box\\(0, 1\\)"):
        from gymnasium import spaces

        SigmoidGaussianPolicy(env.observation_space, spaces.Box(-1, 1, (3,)), ConstantSchedule(1e-3), **kwargs)
    with pytest.raises(ValueError, match="4 x 4"):
        from gymnasium import spaces

        PaperCNN(spaces.Box(-1, 1, (3, 3, 3)))


def _constant_run(setting: str, action: float, seed: int) -> dict[str, float]:
    policy = ConstantPolicy((action,) * 3, setting, algorithm="constant", hyperparameters={}, env_options=SMALL)
    result = run_episode(policy, SMALL, seed)
    return {**result.metrics, "mean_force": float(np.mean(result.trace["mean_force"][1:]))}


@pytest.mark.parametrize("setting", ["centralised", "decentralised"])
def test_episode_records_match_run_episode(setting: str) -> None:
    if setting == "centralised":
        from stable_baselines3.common.vec_env import DummyVecEnv

        venv = DummyVecEnv([lambda: swarm_marl.AESFlockCentralisedEnv(**SMALL)] * 2)
        recorder = EpisodeRecorder(venv)
    else:
        recorder = EpisodeRecorder(make_shared_vec_env(aes_flock_v0.parallel_env(**SMALL), 2), agents_per_swarm=16)
    recorder.seed(500)
    recorder.reset()
    actions = np.full((recorder.num_envs, 3), 0.7, dtype=np.float32)
    for _ in range(SMALL["max_cycles"] + 5):
        recorder.step(actions)
    records = recorder.pop_records()
    assert [r.episode for r in records] == [0, 1]
    assert all(r.env_steps == 2 * SMALL["max_cycles"] and r.length == SMALL["max_cycles"] for r in records)
    for swarm, record in enumerate(records):
        expected = _constant_run(setting, 0.7, 500 + swarm)
        assert record.episode_return == pytest.approx(expected["return"], rel=1e-5)
        assert record.final_polarisation == pytest.approx(expected["final_polarisation"], rel=1e-9)
        assert record.mean_force == pytest.approx(expected["mean_force"], rel=1e-9)
        assert not record.diverged
    assert recorder.env_steps == 2 * (SMALL["max_cycles"] + 5)
    assert recorder.bound_components == 0 and recorder.action_components == actions.size * (SMALL["max_cycles"] + 5)
    assert recorder.pop_records() == []


def test_torch_threads_restores_the_thread_count() -> None:
    before = th.get_num_threads()
    with torch_threads(1):
        assert th.get_num_threads() == 1
    assert th.get_num_threads() == before
