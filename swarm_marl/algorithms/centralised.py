"""The paper's centralised learners: DDPG (SB3) and TRPO (sb3-contrib) on ``swarm_marl/AESFlock-v0``.

Both see the whole swarm as a (3, side, side) float image and choose one normalised (k, beta, alpha)
in [0, 1]^3 for every robot. The networks are the paper's (see :mod:`swarm_marl.algorithms.networks`):
conv 3x3 (8 channels) -> conv 2x2 (8 channels) -> flatten -> FC 200 -> FC 200 -> output, ReLU.
SB3's image assumptions do not apply: the observation is a float32 Box (SB3 treats only uint8
boxes as images), ``normalize_images=False`` is passed anyway, and the features extractor is
:class:`~swarm_marl.algorithms.networks.PaperCNN`, not NatureCNN (whose 8x8 stride-4 filter does
not fit a 10 x 10 image). SB3 advises [-1, 1] action boxes and larger images; the paper's spaces
are kept as they are.

Choices where the paper is silent or contradicts itself (each is a field below, so it can be changed):

* DDPG momentum 0.5: the paper states 0.3 "in both actor and critic networks unless stated
  otherwise" and then, in the DDPG paragraph, 0.5 "for both actor and critic networks in DDPG";
  the specific statement is the "stated otherwise".
* DDPG batch normalisation off: the image is already z-scored per channel at every step (what
  batch norm on the input buys in the DDPG paper, whose inputs had mixed units); with batches of 32
  it makes the actor's training-mode output depend on the batch and differ from its eval-mode
  output, and it adds work to every environment step. ``batch_norm=True`` adds BatchNorm2d after
  both convolutions.
* DDPG exploration: Ornstein-Uhlenbeck noise with the DDPG paper's theta = 0.15, sigma = 0.2 and
  unit time step, added in SB3's [-1, 1] action scale (stationary std 0.38 there, 0.19 in [0, 1]
  units; correlation time about 7 steps) and reset at each episode; the first ``learning_starts``
  steps use uniform random actions (SB3's warm-up).
* DDPG output: SB3's tanh rescaled to the box, a = (tanh(z) + 1) / 2 = sigmoid(2 z).
* DDPG replay buffer: the whole default budget (100 000 transitions); the paper gives no size.
* TRPO mean: sigmoid-bounded (:class:`~swarm_marl.algorithms.networks.SigmoidGaussianPolicy`) and
  initial log-std log(0.2) = -1.6: at a mean of 0.5 a sample leaves [0, 1] with probability
  2 P(Z > 2.5) = 1.2%, against 62% for SB3's log-std 0 (``benchmarks/training_speed.py`` measures
  the fraction of action components on the bounds during training).
* TRPO's settings (gamma 0.995, "tau" = GAE lambda 0.97, "l2-reg" 1e-3, max KL 0.01, damping 0.1)
  are the defaults of ikostrikov/pytorch-trpo, whose names the paper uses; where sb3-contrib
  differs, this follows that code: the KL bound is on the joint action distribution (sb3-contrib
  averages its KL over action dimensions, so it gets ``target_kl = max_kl / 3``); the L2 penalty
  is ``1e-3 * ||theta_v||^2`` on the value function (Adam ``weight_decay = 2e-3``; only the value
  function's parameters have gradients during sb3-contrib's value steps); 10 conjugate-gradient
  iterations. The value function is fitted by sb3-contrib's Adam epochs (that code uses L-BFGS),
  and has its own copy of the features extractor (``share_features_extractor=False``), so the
  value fit never moves the policy outside the KL step.

Speed (see ``benchmarks/training_speed.py``): torch runs on one thread; DDPG uses SB3's update
with less overhead (:class:`~swarm_marl.algorithms.sb3_common.LeanTD3TrainMixin`, same
parameters) and still one gradient step per environment step; TRPO computes its Fisher-vector
products in closed form (:class:`~swarm_marl.algorithms.sb3_common.GaussianFisherTRPOMixin`, the
same matrix). ``n_envs`` > 1 steps that many swarms in parallel with ``n_steps = batch_size //
n_envs``, so each update still uses a batch of 512 transitions, from ``n_envs`` episodes at a
time instead of one (not needed for the paper's budget: the default, 1, already fits).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib import TRPO
from stable_baselines3 import DDPG
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
    VectorizedActionNoise,
)
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

from swarm_marl.algorithms.networks import PaperCNN, PaperTD3Policy, SigmoidGaussianPolicy
from swarm_marl.algorithms.sb3_common import (
    EpisodeRecorder,
    GaussianFisherTRPOMixin,
    LeanTD3TrainMixin,
    SB3Learner,
    as_int_tuple,
    check_positive,
)
from swarm_marl.api import EnvFactory, Setting

NoiseKind = Literal["ou", "normal", "none"]


class LeanDDPG(LeanTD3TrainMixin, DDPG):
    """SB3's DDPG with :class:`~swarm_marl.algorithms.sb3_common.LeanTD3TrainMixin`'s update."""


class FisherTRPO(GaussianFisherTRPOMixin, TRPO):
    """sb3-contrib's TRPO with :class:`~swarm_marl.algorithms.sb3_common.GaussianFisherTRPOMixin`'s curvature."""


def _centralised_vec_env(env_factory: EnvFactory, n_envs: int) -> EpisodeRecorder:
    """``n_envs`` envs from the factory in a DummyVecEnv (stepped in turn, in this process)."""
    return EpisodeRecorder(DummyVecEnv([env_factory] * n_envs))


# ------------------------------------------------------------------------------------- DDPG
@dataclass(frozen=True)
class PaperDDPG(SB3Learner[PaperTD3Policy]):
    """The paper's centralised DDPG: SB3 DDPG with the paper's networks and SGD with momentum."""

    name: ClassVar[str] = "ddpg"
    setting: ClassVar[Setting] = "centralised"
    #: The paper's budget: 100 episodes of 1000 steps.
    default_total_steps: ClassVar[int] = 100_000

    channels: tuple[int, int] = (8, 8)
    """Output channels of the 3x3 and the 2x2 convolution (the paper gives none)."""
    hidden: tuple[int, int] = (200, 200)
    """Widths of the two fully connected layers of the actor and of the critic."""
    batch_norm: bool = False
    """BatchNorm2d after each convolution (the paper mentions batch norm; off, see the module doc)."""
    learning_rate: float = 1e-3
    """SGD learning rate of actor and critic."""
    momentum: float = 0.5
    """SGD momentum of actor and critic (the paper says 0.5 for DDPG, 0.3 elsewhere)."""
    batch_size: int = 32
    """Minibatch size of each gradient step."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.001
    """Soft target-update coefficient."""
    buffer_size: int = 100_000
    """Replay buffer capacity in transitions (capped at the run's budget)."""
    learning_starts: int = 1000
    """Steps of uniform random actions before the first update."""
    noise: NoiseKind = "ou"
    """Exploration noise: "ou" (Ornstein-Uhlenbeck), "normal" (i.i.d. Gaussian) or "none"."""
    noise_sigma: float = 0.2
    """Noise scale in SB3's [-1, 1] action units (half of it in the env's [0, 1] units)."""
    noise_theta: float = 0.15
    """Mean-reversion rate of the OU noise per step (time step 1)."""
    train_freq: int = 1
    """Environment steps (per env) between update phases."""
    gradient_steps: int = 1
    """Gradient steps per update phase; train_freq * n_envs / gradient_steps = 1 is the paper's one update per step."""
    n_envs: int = 1
    """Swarms stepped in parallel."""
    torch_threads: int = 1
    """torch intra-op threads during training (1 was fastest for these networks here)."""

    def __post_init__(self) -> None:
        as_int_tuple(self, "channels", "hidden")
        check_positive(
            self,
            "learning_rate",
            "batch_size",
            "gamma",
            "tau",
            "buffer_size",
            "train_freq",
            "gradient_steps",
            "n_envs",
            "torch_threads",
        )
        if not 0 <= self.momentum < 1:
            raise ValueError(f"momentum={self.momentum!r} is invalid: expected a number in [0, 1)")
        if self.noise not in ("ou", "normal", "none"):
            raise ValueError(f"noise={self.noise!r} is invalid: expected 'ou', 'normal' or 'none'")

    def policy_spec(self) -> tuple[type[PaperTD3Policy], dict[str, Any]]:
        """SB3 policy class and keyword arguments (the same for training and for loading)."""
        return PaperTD3Policy, {
            "net_arch": list(self.hidden),
            "activation_fn": nn.ReLU,
            "features_extractor_class": PaperCNN,
            "features_extractor_kwargs": {"channels": self.channels, "batch_norm": self.batch_norm},
            "normalize_images": False,
            "optimizer_class": th.optim.SGD,
            # foreach: one fused update over all tensors, the same arithmetic as the per-tensor loop.
            "optimizer_kwargs": {"momentum": self.momentum, "foreach": True},
            "n_critics": 1,
            "share_features_extractor": False,
        }

    def action_noise(self, n_envs: int) -> ActionNoise | None:
        """The exploration noise, one independent process per parallel env."""
        if self.noise == "none":
            return None
        zeros, sigma = np.zeros(3), np.full(3, self.noise_sigma)
        if self.noise == "ou":
            base: ActionNoise = OrnsteinUhlenbeckActionNoise(zeros, sigma, theta=self.noise_theta, dt=1.0)
        else:
            base = NormalActionNoise(zeros, sigma)
        return base if n_envs == 1 else VectorizedActionNoise(base, n_envs)

    def make_recorder(self, env_factory: EnvFactory) -> EpisodeRecorder:
        return _centralised_vec_env(env_factory, self.n_envs)

    def make_model(
        self, recorder: EpisodeRecorder, policy_class: type[PaperTD3Policy], policy_kwargs: dict[str, Any], total_steps: int, seed: int
    ) -> LeanDDPG:
        return LeanDDPG(
            policy_class,
            recorder,
            learning_rate=self.learning_rate,
            buffer_size=max(self.batch_size, min(self.buffer_size, total_steps)),
            learning_starts=self.learning_starts,
            batch_size=self.batch_size,
            tau=self.tau,
            gamma=self.gamma,
            train_freq=self.train_freq,
            gradient_steps=self.gradient_steps,
            action_noise=self.action_noise(self.n_envs),
            policy_kwargs=policy_kwargs,
            seed=seed,
            device="cpu",
        )


# ------------------------------------------------------------------------------------- TRPO
@dataclass(frozen=True)
class PaperTRPO(SB3Learner[SigmoidGaussianPolicy]):
    """The paper's centralised TRPO: sb3-contrib TRPO, sigmoid-bounded Gaussian, the paper's CNN."""

    name: ClassVar[str] = "trpo"
    setting: ClassVar[Setting] = "centralised"
    #: The paper's budget: 270 episodes of 1000 steps.
    default_total_steps: ClassVar[int] = 270_000

    channels: tuple[int, int] = (8, 8)
    """Output channels of the 3x3 and the 2x2 convolution (the paper gives none)."""
    hidden: tuple[int, int] = (200, 200)
    """Widths of the two fully connected layers of the policy and of the value function."""
    gamma: float = 0.995
    """Discount factor."""
    gae_lambda: float = 0.97
    """GAE lambda."""
    max_kl: float = 0.01
    """Maximum mean KL divergence between the old and new joint (3-D) action distributions per update."""
    batch_size: int = 512
    """Transitions per policy update, over all parallel envs (n_steps * n_envs)."""
    n_envs: int = 1
    """Swarms stepped in parallel; must divide batch_size (more is faster per env step, and each batch
    then comes from that many episodes)."""
    value_l2: float = 1e-3
    """L2 penalty value_l2 * ||theta_v||^2 added to the value loss (Adam weight_decay = 2 * value_l2)."""
    value_learning_rate: float = 1e-3
    """Adam learning rate of the value function."""
    value_epochs: int = 10
    """Passes over the batch to fit the value function after each policy update."""
    value_batch_size: int = 128
    """Minibatch size of the value-function fit."""
    cg_max_steps: int = 10
    """Conjugate-gradient iterations for the natural-gradient direction."""
    cg_damping: float = 0.1
    """Damping added to the Fisher-vector product."""
    line_search_max_iter: int = 10
    """Backtracking steps of the line search."""
    normalize_advantage: bool = True
    """Standardise advantages within each batch."""
    sigmoid_mean: bool = True
    """Bound the Gaussian mean with a sigmoid (the paper's output); False: SB3's linear mean."""
    log_std_init: float = -1.6
    """Initial log standard deviation of the Gaussian (std 0.2 in [0, 1] action units)."""
    torch_threads: int = 1
    """torch intra-op threads during training."""

    def __post_init__(self) -> None:
        as_int_tuple(self, "channels", "hidden")
        check_positive(
            self,
            "gamma",
            "max_kl",
            "batch_size",
            "n_envs",
            "value_learning_rate",
            "value_epochs",
            "value_batch_size",
            "cg_max_steps",
            "line_search_max_iter",
            "torch_threads",
        )
        if self.batch_size % self.n_envs:
            raise ValueError(f"n_envs={self.n_envs} must divide batch_size={self.batch_size}")
        if not 0 <= self.gae_lambda <= 1:
            raise ValueError(f"gae_lambda={self.gae_lambda!r} is invalid: expected a number in [0, 1]")

    def policy_spec(self) -> tuple[type[SigmoidGaussianPolicy], dict[str, Any]]:
        """SB3 policy class and keyword arguments (the same for training and for loading)."""
        return SigmoidGaussianPolicy, {
            "sigmoid_mean": self.sigmoid_mean,
            "net_arch": {"pi": list(self.hidden), "vf": list(self.hidden)},
            "activation_fn": nn.ReLU,
            "features_extractor_class": PaperCNN,
            "features_extractor_kwargs": {"channels": self.channels},
            "normalize_images": False,
            "share_features_extractor": False,
            "log_std_init": self.log_std_init,
            "optimizer_kwargs": {"weight_decay": 2.0 * self.value_l2, "foreach": True},
        }

    def make_recorder(self, env_factory: EnvFactory) -> EpisodeRecorder:
        return _centralised_vec_env(env_factory, self.n_envs)

    def make_model(
        self, recorder: EpisodeRecorder, policy_class: type[SigmoidGaussianPolicy], policy_kwargs: dict[str, Any], total_steps: int, seed: int
    ) -> FisherTRPO:
        return FisherTRPO(
            policy_class,
            recorder,
            learning_rate=self.value_learning_rate,
            n_steps=self.batch_size // self.n_envs,
            batch_size=self.value_batch_size,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            cg_max_steps=self.cg_max_steps,
            cg_damping=self.cg_damping,
            line_search_max_iter=self.line_search_max_iter,
            n_critic_updates=self.value_epochs,
            normalize_advantage=self.normalize_advantage,
            # sb3-contrib averages the KL over the action dimensions too; the paper's max KL
            # (like the TRPO code its settings come from) bounds the KL of the joint distribution.
            target_kl=self.max_kl / spaces.flatdim(recorder.action_space),
            policy_kwargs=policy_kwargs,
            seed=seed,
            device="cpu",
        )

    @property
    def policy_learning_rate(self) -> float:
        """The policy object's optimiser rate: TRPO's policy step is the natural gradient, so this is the value function's."""
        return self.value_learning_rate
