"""The paper's centralised TRPO on sb3-contrib (``trpo``).

It sees the whole swarm as a (3, side, side) float image and chooses one normalised (k, beta, alpha)
in [0, 1]^3 for every robot, with the paper's CNN (:class:`~swarm_marl.algorithms.common.networks.PaperCNN`,
as ``ddpg``'s: conv 3x3 (8 channels) -> conv 2x2 (8 channels) -> flatten -> FC 200 -> FC 200 ->
output, ReLU). Choices where the paper is silent or contradicts itself (each is a field below):

* Mean: sigmoid-bounded (:class:`~swarm_marl.algorithms.common.networks.SigmoidGaussianPolicy`) and
  initial log-std log(0.2) = -1.6: at a mean of 0.5 a sample leaves [0, 1] with probability
  2 P(Z > 2.5) = 1.2%, against 62% for SB3's log-std 0 (``benchmarks/training_speed.py`` measures
  the fraction of action components on the bounds during training).
* Settings (gamma 0.995, "tau" = GAE lambda 0.97, "l2-reg" 1e-3, max KL 0.01, damping 0.1) are the
  defaults of ikostrikov/pytorch-trpo, whose names the paper uses; where sb3-contrib differs, this
  follows that code: the KL bound is on the joint action distribution (sb3-contrib averages its KL
  over action dimensions, so it gets ``target_kl = max_kl / 3``); the L2 penalty is
  ``1e-3 * ||theta_v||^2`` on the value function (Adam ``weight_decay = 2e-3``; only the value
  function's parameters have gradients during sb3-contrib's value steps); 10 conjugate-gradient
  iterations. The value function is fitted by sb3-contrib's Adam epochs (that code uses L-BFGS),
  and has its own copy of the features extractor (``share_features_extractor=False``), so the
  value fit never moves the policy outside the KL step.

Speed (see ``benchmarks/training_speed.py``): torch runs on one thread, and the Fisher-vector
products are computed in closed form (:class:`~swarm_marl.algorithms.trpo.fisher.GaussianFisherTRPOMixin`,
the same matrix). ``n_envs`` > 1 steps that many swarms in parallel with ``n_steps = batch_size //
n_envs``, so each update still uses a batch of 512 transitions, from ``n_envs`` episodes at a time
instead of one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from gymnasium import spaces
from sb3_contrib import TRPO
from torch import nn

from swarm_marl.algorithms.common.checks import as_int_tuple, check_positive
from swarm_marl.algorithms.common.networks import PaperCNN, SigmoidGaussianPolicy
from swarm_marl.algorithms.common.sb3_learner import SB3Learner
from swarm_marl.algorithms.common.sb3_training import EpisodeRecorder, centralised_training_env
from swarm_marl.algorithms.trpo.fisher import GaussianFisherTRPOMixin
from swarm_marl.api import Setting


class FisherTRPO(GaussianFisherTRPOMixin, TRPO):
    """sb3-contrib's TRPO with :class:`~swarm_marl.algorithms.trpo.fisher.GaussianFisherTRPOMixin`'s curvature."""


@dataclass(frozen=True)
class PaperTRPO(SB3Learner[SigmoidGaussianPolicy]):
    """The paper's centralised TRPO: sb3-contrib TRPO, sigmoid-bounded Gaussian, the paper's CNN."""

    name: ClassVar[str] = "trpo"
    #: The paper's CNN needs an image of at least 4 x 4 cells: ceil(sqrt N) >= 4 (read by the benchmark's planner).
    min_robots: ClassVar[int] = 10
    model_class: ClassVar[type[FisherTRPO]] = FisherTRPO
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

    def make_recorder(self, env_options: dict[str, Any]) -> EpisodeRecorder:
        return centralised_training_env(env_options, self.n_envs)

    def model_options(self, recorder: EpisodeRecorder, total_steps: int) -> dict[str, Any]:
        return {
            "learning_rate": self.value_learning_rate,
            "n_steps": self.batch_size // self.n_envs,
            "batch_size": self.value_batch_size,
            "gamma": self.gamma,
            "gae_lambda": self.gae_lambda,
            "cg_max_steps": self.cg_max_steps,
            "cg_damping": self.cg_damping,
            "line_search_max_iter": self.line_search_max_iter,
            "n_critic_updates": self.value_epochs,
            "normalize_advantage": self.normalize_advantage,
            # sb3-contrib averages the KL over the action dimensions too; the paper's max KL
            # (like the TRPO code its settings come from) bounds the KL of the joint distribution.
            "target_kl": self.max_kl / spaces.flatdim(recorder.action_space),
        }

    @property
    def policy_learning_rate(self) -> float:
        """The policy object's optimiser rate: TRPO's policy step is the natural gradient, so this is the value function's."""
        return self.value_learning_rate
