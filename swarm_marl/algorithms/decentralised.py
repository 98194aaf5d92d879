"""Decentralised, parameter-shared learners on the per-robot ParallelEnv ``aes_flock_v0``.

Every robot acts from its own (obs_dim,) observation with one shared network, and every robot's
transition is a training sample: the learners train on :class:`~swarm_marl.vector.AESFlockRobotVecEnv`,
an SB3 ``VecEnv`` with one sub-env per robot, equal to the ParallelEnv through SuperSuit
(:mod:`swarm_marl.algorithms.supersuit_adapter`) on which they trained before (see
:mod:`swarm_marl.algorithms.sb3_training`). A policy learned on N robots applies to any N.

* :class:`SharedPPO`: SB3 PPO with a sigmoid-bounded Gaussian head (the same reasoning as the
  centralised TRPO: the box is [0, 1], and SB3's linear mean with log-std 0 sends most samples to
  the bounds).
* :class:`SharedTD3`: SB3 TD3, the off-policy counterpart of the centralised DDPG, with the same
  FC 200 - FC 200 ReLU head and the paper's output-layer initialisation on per-robot inputs, and
  SB3's TD3 update (through the same lean implementation as DDPG, same parameters).

Budgets are in environment steps, one control step of a whole swarm, as everywhere in swarm_marl:
a budget of 100 000 steps of a 100-robot swarm gives the learner 10 million robot transitions.
Options that SB3 counts in sub-env transitions (``learning_starts``, ``buffer_size``) are given
here in environment steps and robot transitions as their docs say.

Not included: a centralised-critic (MAPPO-style) variant that trains on ``state()``: BenchMARL's
MAPPO through ``swarm_marl.integrations.benchmarl`` is the way to one (README, "Use it from your
library").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from stable_baselines3 import PPO, TD3
from stable_baselines3.common.torch_layers import FlattenExtractor
from torch import nn

from swarm_marl.algorithms.networks import PaperTD3Policy, SigmoidGaussianPolicy
from swarm_marl.algorithms.sb3_learner import SB3Learner
from swarm_marl.algorithms.sb3_td3 import LeanTD3TrainMixin
from swarm_marl.algorithms.sb3_training import BatchedNormalNoise, EpisodeRecorder, shared_training_env
from swarm_marl.algorithms.train_checks import as_int_tuple, check_positive
from swarm_marl.api import Setting

_ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}


class LeanTD3(LeanTD3TrainMixin, TD3):
    """SB3's TD3 with :class:`~swarm_marl.algorithms.sb3_td3.LeanTD3TrainMixin`'s update."""


def _check_activation(activation: str) -> None:
    if activation not in _ACTIVATIONS:
        raise ValueError(f"activation={activation!r} is invalid: expected one of {tuple(_ACTIVATIONS)}")


# -------------------------------------------------------------------------------------- PPO
@dataclass(frozen=True)
class SharedPPO(SB3Learner[SigmoidGaussianPolicy]):
    """Parameter-shared PPO (SB3) on per-robot observations."""

    name: ClassVar[str] = "ppo_shared"
    setting: ClassVar[Setting] = "decentralised"
    #: The same budget as the centralised DDPG: 100 episodes of 1000 steps.
    default_total_steps: ClassVar[int] = 100_000

    hidden: tuple[int, ...] = (64, 64)
    """Widths of the hidden layers of the policy and of the value network (separate networks)."""
    activation: str = "tanh"
    """Hidden-layer activation: "tanh" or "relu"."""
    learning_rate: float = 3e-4
    """Adam learning rate."""
    n_steps: int = 128
    """Environment steps per rollout (each gives one transition per robot and swarm)."""
    n_minibatches: int = 4
    """Minibatches per pass over a rollout (of n_steps * N * n_copies robot transitions)."""
    n_epochs: int = 5
    """Passes over each rollout."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_range: float = 0.2
    """PPO clipping of the probability ratio."""
    ent_coef: float = 0.0
    """Entropy bonus coefficient."""
    vf_coef: float = 0.5
    """Value-loss coefficient."""
    max_grad_norm: float = 0.5
    """Gradient-norm clipping."""
    log_std_init: float = -1.6
    """Initial log standard deviation of the Gaussian (std 0.2 in [0, 1] action units)."""
    n_copies: int = 1
    """Swarms stepped in parallel (each adds N robots to every rollout step)."""
    torch_threads: int = 1
    """torch intra-op threads during training."""

    def __post_init__(self) -> None:
        as_int_tuple(self, "hidden")
        check_positive(
            self,
            "learning_rate",
            "n_steps",
            "n_minibatches",
            "n_epochs",
            "gamma",
            "clip_range",
            "n_copies",
            "torch_threads",
        )
        _check_activation(self.activation)

    def policy_spec(self) -> tuple[type[SigmoidGaussianPolicy], dict[str, Any]]:
        """SB3 policy class and keyword arguments (the same for training and for loading)."""
        return SigmoidGaussianPolicy, {
            "net_arch": {"pi": list(self.hidden), "vf": list(self.hidden)},
            "activation_fn": _ACTIVATIONS[self.activation],
            "log_std_init": self.log_std_init,
            "optimizer_kwargs": {"foreach": True},  # one fused Adam update, the same arithmetic
        }

    def make_recorder(self, env_options: dict[str, Any]) -> EpisodeRecorder:
        return shared_training_env(env_options, self.n_copies)

    def make_model(
        self, recorder: EpisodeRecorder, policy_class: type[SigmoidGaussianPolicy], policy_kwargs: dict[str, Any], total_steps: int, seed: int
    ) -> PPO:
        return PPO(
            policy_class,
            recorder,
            learning_rate=self.learning_rate,
            n_steps=self.n_steps,
            batch_size=max(1, self.n_steps * recorder.num_envs // self.n_minibatches),
            n_epochs=self.n_epochs,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            clip_range=self.clip_range,
            ent_coef=self.ent_coef,
            vf_coef=self.vf_coef,
            max_grad_norm=self.max_grad_norm,
            policy_kwargs=policy_kwargs,
            seed=seed,
            device="cpu",
        )


# -------------------------------------------------------------------------------------- TD3
@dataclass(frozen=True)
class SharedTD3(SB3Learner[PaperTD3Policy]):
    """Parameter-shared TD3 (SB3) on per-robot observations: the counterpart of centralised DDPG."""

    name: ClassVar[str] = "td3_shared"
    setting: ClassVar[Setting] = "decentralised"
    #: The same budget as the centralised DDPG: 100 episodes of 1000 steps.
    default_total_steps: ClassVar[int] = 100_000

    hidden: tuple[int, ...] = (200, 200)
    """Widths of the hidden layers of the actor and of the critics (the paper's FC part)."""
    learning_rate: float = 1e-3
    """Adam learning rate of actor and critics."""
    batch_size: int = 256
    """Minibatch size in robot transitions."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.005
    """Soft target-update coefficient."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity in robot transitions (capped at the run's budget)."""
    learning_starts: int = 1000
    """Environment steps of uniform random actions before the first update."""
    noise_sigma: float = 0.1
    """Std of the Gaussian exploration noise per robot, in SB3's [-1, 1] action units."""
    policy_delay: int = 2
    """Critic updates per actor (and target) update."""
    target_policy_noise: float = 0.2
    """Std of the target-policy smoothing noise, in SB3's [-1, 1] action units."""
    target_noise_clip: float = 0.5
    """Clip of the target-policy smoothing noise."""
    train_freq: int = 1
    """Environment steps between update phases."""
    gradient_steps: int = 1
    """Gradient steps per update phase."""
    n_copies: int = 1
    """Swarms stepped in parallel."""
    torch_threads: int = 1
    """torch intra-op threads during training."""

    def __post_init__(self) -> None:
        as_int_tuple(self, "hidden")
        check_positive(
            self,
            "learning_rate",
            "batch_size",
            "gamma",
            "tau",
            "buffer_size",
            "policy_delay",
            "train_freq",
            "gradient_steps",
            "n_copies",
            "torch_threads",
        )

    def policy_spec(self) -> tuple[type[PaperTD3Policy], dict[str, Any]]:
        """SB3 policy class and keyword arguments (the same for training and for loading)."""
        return PaperTD3Policy, {
            "net_arch": list(self.hidden),
            "activation_fn": nn.ReLU,
            "features_extractor_class": FlattenExtractor,
            "n_critics": 2,
            "share_features_extractor": False,
            "optimizer_kwargs": {"foreach": True},  # one fused Adam update, the same arithmetic
        }

    def make_recorder(self, env_options: dict[str, Any]) -> EpisodeRecorder:
        return shared_training_env(env_options, self.n_copies)

    def make_model(
        self, recorder: EpisodeRecorder, policy_class: type[PaperTD3Policy], policy_kwargs: dict[str, Any], total_steps: int, seed: int
    ) -> LeanTD3:
        # Every robot is an SB3 "env": the buffer and warm-up count robot transitions.
        n_envs = recorder.num_envs
        return LeanTD3(
            policy_class,
            recorder,
            learning_rate=self.learning_rate,
            buffer_size=max(self.batch_size, min(self.buffer_size, total_steps * n_envs)),
            learning_starts=self.learning_starts * n_envs,
            batch_size=self.batch_size,
            tau=self.tau,
            gamma=self.gamma,
            train_freq=self.train_freq,
            gradient_steps=self.gradient_steps,
            action_noise=BatchedNormalNoise(n_envs, 3, self.noise_sigma),
            policy_delay=self.policy_delay,
            target_policy_noise=self.target_policy_noise,
            target_noise_clip=self.target_noise_clip,
            policy_kwargs=policy_kwargs,
            seed=seed,
            device="cpu",
        )
