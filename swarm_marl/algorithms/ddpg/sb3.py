"""The paper's centralised DDPG on Stable-Baselines3 (``ddpg``).

It sees the whole swarm as a (3, side, side) float image and chooses one normalised (k, beta, alpha)
in [0, 1]^3 for every robot. The networks are the paper's (see
:mod:`swarm_marl.algorithms.common.networks`): conv 3x3 (8 channels) -> conv 2x2 (8 channels) ->
flatten -> FC 200 -> FC 200 -> output, ReLU. SB3's image assumptions do not apply: the observation
is a float32 Box (SB3 treats only uint8 boxes as images), ``normalize_images=False`` is passed
anyway, and the features extractor is :class:`~swarm_marl.algorithms.common.networks.PaperCNN`,
not NatureCNN (whose 8x8 stride-4 filter does not fit a 10 x 10 image). SB3 advises [-1, 1] action
boxes and larger images; the paper's spaces are kept as they are. The hyperparameters and the
choices behind them are :class:`~swarm_marl.algorithms.ddpg.hyperparameters.DDPGHyperparameters`.

Batch normalisation is off by default: the image is already z-scored per channel at every step
(what batch norm on the input buys in the DDPG paper, whose inputs had mixed units); with batches
of 32 it makes the actor's training-mode output depend on the batch and differ from its eval-mode
output, and it adds work to every environment step. ``batch_norm=True`` adds BatchNorm2d after both
convolutions.

Speed (see ``benchmarks/training_speed.py``): torch runs on one thread, and the update is SB3's
with less overhead (:class:`~swarm_marl.algorithms.td3.lean_update.LeanTD3TrainMixin`, same
parameters), still one gradient step per environment step. ``n_envs`` > 1 steps that many swarms
in parallel (not needed for the paper's budget: the default, 1, already fits).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
    VectorizedActionNoise,
)
from torch import nn

from swarm_marl.algorithms.common.checks import check_positive
from swarm_marl.algorithms.common.networks import PaperCNN, PaperTD3Policy
from swarm_marl.algorithms.common.sb3_learner import SB3Learner
from swarm_marl.algorithms.common.sb3_training import EpisodeRecorder, centralised_training_env
from swarm_marl.algorithms.ddpg.hyperparameters import DDPGHyperparameters
from swarm_marl.algorithms.td3.lean_update import LeanTD3TrainMixin


class LeanDDPG(LeanTD3TrainMixin, DDPG):
    """SB3's DDPG with :class:`~swarm_marl.algorithms.td3.lean_update.LeanTD3TrainMixin`'s update."""


@dataclass(frozen=True)
class PaperDDPG(DDPGHyperparameters, SB3Learner[PaperTD3Policy]):
    """The paper's centralised DDPG: SB3 DDPG with the paper's networks and SGD with momentum."""

    name: ClassVar[str] = "ddpg"
    #: The paper's CNN needs an image of at least 4 x 4 cells: ceil(sqrt N) >= 4 (read by the benchmark's planner).
    min_robots: ClassVar[int] = 10
    model_class: ClassVar[type[LeanDDPG]] = LeanDDPG

    batch_norm: bool = False
    """BatchNorm2d after each convolution (the paper mentions batch norm; off, see the module doc)."""
    train_freq: int = 1
    """Environment steps (per env) between update phases."""
    gradient_steps: int = 1
    """Gradient steps per update phase; train_freq * n_envs / gradient_steps = 1 is the paper's one update per step."""
    n_envs: int = 1
    """Swarms stepped in parallel."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive(self, "train_freq", "gradient_steps", "n_envs")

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

    def make_recorder(self, env_options: dict[str, Any]) -> EpisodeRecorder:
        return centralised_training_env(env_options, self.n_envs)

    def model_options(self, recorder: EpisodeRecorder, total_steps: int) -> dict[str, Any]:
        return {
            "learning_rate": self.learning_rate,
            "buffer_size": self.buffer_capacity(total_steps),
            "learning_starts": self.learning_starts,
            "batch_size": self.batch_size,
            "tau": self.tau,
            "gamma": self.gamma,
            "train_freq": self.train_freq,
            "gradient_steps": self.gradient_steps,
            "action_noise": self.action_noise(self.n_envs),
        }
