"""Parameter-shared TD3 on Stable-Baselines3 (``td3_shared``), on the per-robot ParallelEnv ``aes_flock_v0``.

Every robot acts from its own observation with one shared network, and every robot's transition is
a training sample (the training env: :func:`~swarm_marl.algorithms.common.sb3_training.shared_training_env`).
Options that SB3 counts in sub-env transitions (``learning_starts``, ``buffer_size``) are given
here in environment steps and robot transitions as their docs say. The off-policy counterpart of
the centralised DDPG, with the same FC 200 - FC 200 ReLU head and the paper's output-layer
initialisation on per-robot inputs, and SB3's TD3 update (through the same lean implementation as
DDPG, same parameters); the hyperparameters are
:class:`~swarm_marl.algorithms.td3.hyperparameters.TD3Hyperparameters`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from stable_baselines3 import TD3
from stable_baselines3.common.torch_layers import FlattenExtractor
from torch import nn

from swarm_marl.algorithms.common.checks import check_positive
from swarm_marl.algorithms.common.networks import PaperTD3Policy
from swarm_marl.algorithms.common.sb3_learner import SB3Learner
from swarm_marl.algorithms.common.sb3_training import BatchedNormalNoise, EpisodeRecorder, shared_training_env
from swarm_marl.algorithms.td3.hyperparameters import TD3Hyperparameters
from swarm_marl.algorithms.td3.lean_update import LeanTD3TrainMixin


class LeanTD3(LeanTD3TrainMixin, TD3):
    """SB3's TD3 with :class:`~swarm_marl.algorithms.td3.lean_update.LeanTD3TrainMixin`'s update."""


@dataclass(frozen=True)
class SharedTD3(TD3Hyperparameters, SB3Learner[PaperTD3Policy]):
    """Parameter-shared TD3 (SB3) on per-robot observations: the counterpart of centralised DDPG."""

    name: ClassVar[str] = "td3_shared"
    model_class: ClassVar[type[LeanTD3]] = LeanTD3

    train_freq: int = 1
    """Environment steps between update phases."""
    gradient_steps: int = 1
    """Gradient steps per update phase."""
    n_copies: int = 1
    """Swarms stepped in parallel."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive(self, "train_freq", "gradient_steps", "n_copies")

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

    def model_options(self, recorder: EpisodeRecorder, total_steps: int) -> dict[str, Any]:
        # Every robot is an SB3 "env": the buffer and warm-up count robot transitions.
        n_envs = recorder.num_envs
        return {
            "learning_rate": self.learning_rate,
            "buffer_size": self.buffer_capacity(total_steps, n_envs),
            "learning_starts": self.learning_starts * n_envs,
            "batch_size": self.batch_size,
            "tau": self.tau,
            "gamma": self.gamma,
            "train_freq": self.train_freq,
            "gradient_steps": self.gradient_steps,
            "action_noise": BatchedNormalNoise(n_envs, 3, self.noise_sigma),
            "policy_delay": self.policy_delay,
            "target_policy_noise": self.target_policy_noise,
            "target_noise_clip": self.target_noise_clip,
        }
