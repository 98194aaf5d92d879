"""The paper's networks as Stable-Baselines3 building blocks.

"Learning to Flock with Policy Gradients" (Sec. IV) describes one shape for every network: a conv
layer with a 3x3 filter, then a conv layer with a 2x2 filter, flatten, FC 200, FC 200, output; ReLU
everywhere but the (linear) output; the critic receives the action after the convolutions. It gives
no channel counts. For a 10 x 10 input the two convolutions leave 7 x 7 cells; ``PaperCNN``
defaults to 8 channels in both layers: 3x10x10 -> 8x8x8 -> 8x7x7 = 392 features, about twice the
width of the FC layer after it, and more filters than the 3 input channels. (16 channels in the
second layer would double the features to 784 and slow every DDPG update.)

How each piece maps onto SB3:

* :class:`PaperCNN` is the features extractor (conv 3x3, ReLU, conv 2x2, ReLU, flatten). SB3 puts
  ``net_arch=[200, 200]`` on top of it; SB3's ``ContinuousCritic`` concatenates the action with the
  extracted features, which is exactly "the action joins the critic after the convolutions".
* :class:`PaperTD3Policy` is SB3's TD3/DDPG policy with the paper's final-layer initialisation
  (uniform +-3e-3 for the actor's output layer, +-3e-4 for the critic's). The other layers keep
  PyTorch's default, uniform(+-1/sqrt(fan_in)), which is the paper's (and the DDPG paper's) rule.
  SB3's actor ends in tanh and SB3 maps [-1, 1] affinely onto the [0, 1] box, so the action is
  (tanh(z) + 1) / 2 = sigmoid(2 z): the paper's sigmoid output, with the pre-activation scaled by 2.
* :class:`SigmoidGaussianPolicy` is SB3's ``ActorCriticPolicy`` (for TRPO and PPO) whose Gaussian
  mean is sigmoid(z), inside the [0, 1] box as in the paper, instead of an unbounded linear output.
  The Gaussian is still clipped to the box when acting, so the initial log-std is chosen so that few
  samples are clipped (see ``PaperTRPO.log_std_init``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution, Distribution
from stable_baselines3.common.policies import ActorCriticPolicy, BaseModel
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.td3.policies import TD3Policy
from torch import nn

if TYPE_CHECKING:  # the mixin is only ever mixed into SB3 policies
    from stable_baselines3.common.policies import BasePolicy as _PolicyBase
else:
    _PolicyBase = object

#: Output-layer initialisation scales of the paper (uniform on [-scale, scale]).
ACTOR_FINAL_INIT = 3e-3
CRITIC_FINAL_INIT = 3e-4


class PaperCNN(BaseFeaturesExtractor):
    """Conv 3x3 -> ReLU -> conv 2x2 -> ReLU -> flatten, on a float (C, H, W) image (no /255 scaling).

    ``batch_norm=True`` adds BatchNorm2d after each convolution (the paper mentions batch
    normalisation; the project's default is off, see ``DDPGHyperparameters.batch_norm``).
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        channels: tuple[int, int] = (8, 8),
        batch_norm: bool = False,
    ) -> None:
        if len(observation_space.shape) != 3:
            raise ValueError(f"PaperCNN needs a (C, H, W) observation space, got shape {observation_space.shape}")
        in_channels, height, width = observation_space.shape
        if height < 4 or width < 4:
            raise ValueError(f"PaperCNN needs an image of at least 4 x 4 cells, got {height} x {width}")
        c1, c2 = (int(c) for c in channels)
        features_dim = c2 * (height - 3) * (width - 3)
        super().__init__(observation_space, features_dim)
        layers: list[nn.Module] = [nn.Conv2d(in_channels, c1, kernel_size=3)]
        if batch_norm:
            layers.append(nn.BatchNorm2d(c1))
        layers += [nn.ReLU(), nn.Conv2d(c1, c2, kernel_size=2)]
        if batch_norm:
            layers.append(nn.BatchNorm2d(c2))
        layers += [nn.ReLU(), nn.Flatten()]
        self.cnn = nn.Sequential(*layers)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.cnn(observations)


def last_linear(module: nn.Module) -> nn.Linear:
    """The last ``nn.Linear`` of a module (the output layer of an SB3 MLP head)."""
    linears = [m for m in module.modules() if isinstance(m, nn.Linear)]
    if not linears:
        raise ValueError(f"{type(module).__name__} has no Linear layer")
    return linears[-1]


def uniform_init_(layer: nn.Linear, scale: float) -> None:
    """Weights and bias uniform on [-scale, scale], in place (optimizers keep their references)."""
    with th.no_grad():
        nn.init.uniform_(layer.weight, -scale, scale)
        nn.init.uniform_(layer.bias, -scale, scale)


class CachedTrainingModeMixin(_PolicyBase):
    """For an SB3 policy: ``set_training_mode`` walks the modules only when that can change anything.

    SB3 calls it at every ``predict`` and every ``train`` call (twice per step of an off-policy
    learner that updates every step), and ``Module.train`` recurses over every submodule (a few
    percent of a DDPG step here). Without batch norm or dropout no layer behaves
    differently in the two modes, so only the flag is recorded; otherwise the modules are set when
    their flags differ from the requested mode.
    """

    _MODE_LAYERS = (
        nn.modules.batchnorm._BatchNorm,
        nn.Dropout,
        nn.Dropout1d,
        nn.Dropout2d,
        nn.Dropout3d,
        nn.AlphaDropout,
    )

    def set_training_mode(self, mode: bool) -> None:
        if getattr(self, "_mode_matters", None) is None:
            self._mode_matters = any(isinstance(module, self._MODE_LAYERS) for module in self.modules())
        if not self._mode_matters:
            self.training = mode
        elif any(module.training is not mode for module in self._mode_modules()):
            super().set_training_mode(mode)

    def _mode_modules(self) -> list[nn.Module]:
        return [self]


class PaperTD3Policy(CachedTrainingModeMixin, TD3Policy):
    """SB3's TD3/DDPG policy with the paper's output-layer initialisation (targets copied after it)."""

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        uniform_init_(last_linear(self.actor.mu), ACTOR_FINAL_INIT)
        for q_network in self.critic.q_networks:
            uniform_init_(last_linear(q_network), CRITIC_FINAL_INIT)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())

    def _mode_modules(self) -> list[nn.Module]:
        return [self, self.actor, self.critic]  # SB3 keeps the targets in eval mode


class SigmoidGaussianPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` whose diagonal-Gaussian mean is sigmoid(action_net(latent)), in (0, 1).

    Only for a Box action space of [0, 1] (the envs' normalised gains). The deterministic action is
    the mean, so a trained policy's actions are strictly inside the box and never clipped.
    ``sigmoid_mean=False`` keeps SB3's linear mean (for comparison: the same class, so the same
    Fisher-vector product code serves both).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        *args: Any,
        sigmoid_mean: bool = True,
        **kwargs: Any,
    ) -> None:
        if not isinstance(action_space, spaces.Box) or not (
            (action_space.low == 0).all() and (action_space.high == 1).all()
        ):
            raise ValueError(f"SigmoidGaussianPolicy needs a Box(0, 1) action space, got {action_space}")
        if kwargs.get("use_sde", False):
            raise ValueError("SigmoidGaussianPolicy does not support gSDE")
        self.sigmoid_mean = sigmoid_mean
        super().__init__(observation_space, action_space, *args, **kwargs)
        assert isinstance(self.action_dist, DiagGaussianDistribution)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "sigmoid_mean": self.sigmoid_mean}

    def _mean_from_latent(self, latent_pi: th.Tensor) -> th.Tensor:
        mean = self.action_net(latent_pi)
        return th.sigmoid(mean) if self.sigmoid_mean else mean

    def action_mean(self, obs: th.Tensor) -> th.Tensor:
        """The Gaussian's mean (B, action_dim): the deterministic action."""
        features = BaseModel.extract_features(self, obs, self.pi_features_extractor)  # as get_distribution does
        return self._mean_from_latent(self.mlp_extractor.forward_actor(features))

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor) -> Distribution:
        return self.action_dist.proba_distribution(self._mean_from_latent(latent_pi), self.log_std)
