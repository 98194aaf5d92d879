"""Parameter-shared PPO on Stable-Baselines3 (``ppo_shared``), on the per-robot ParallelEnv ``aes_flock_v0``.

Every robot acts from its own observation with one shared network, and every robot's transition is
a training sample (the training env: :func:`~swarm_marl.algorithms.common.sb3_training.shared_training_env`).

The Gaussian head is sigmoid-bounded, for the same reason as the centralised TRPO's: the box is
[0, 1], and SB3's linear mean with log-std 0 sends most samples to the bounds.

Not included: a centralised-critic (MAPPO-style) variant that trains on ``state()``: BenchMARL's
MAPPO through ``swarm_marl.integrations.benchmarl`` is the way to one (docs/integrations.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from stable_baselines3 import PPO
from torch import nn

from swarm_marl.algorithms.common.checks import as_int_tuple, check_positive
from swarm_marl.algorithms.common.networks import SigmoidGaussianPolicy
from swarm_marl.algorithms.common.sb3_learner import SB3Learner
from swarm_marl.algorithms.common.sb3_training import EpisodeRecorder, shared_training_env
from swarm_marl.api import Setting

_ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}


def _check_activation(activation: str) -> None:
    if activation not in _ACTIVATIONS:
        raise ValueError(f"activation={activation!r} is invalid: expected one of {tuple(_ACTIVATIONS)}")


@dataclass(frozen=True)
class SharedPPO(SB3Learner[SigmoidGaussianPolicy]):
    """Parameter-shared PPO (SB3) on per-robot observations."""

    name: ClassVar[str] = "ppo_shared"
    model_class: ClassVar[type[PPO]] = PPO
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

    def model_options(self, recorder: EpisodeRecorder, total_steps: int) -> dict[str, Any]:
        return {
            "learning_rate": self.learning_rate,
            "n_steps": self.n_steps,
            "batch_size": max(1, self.n_steps * recorder.num_envs // self.n_minibatches),
            "n_epochs": self.n_epochs,
            "gamma": self.gamma,
            "gae_lambda": self.gae_lambda,
            "clip_range": self.clip_range,
            "ent_coef": self.ent_coef,
            "vf_coef": self.vf_coef,
            "max_grad_norm": self.max_grad_norm,
        }
