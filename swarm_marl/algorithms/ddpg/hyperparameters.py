"""The paper's DDPG settings: one definition for ``ddpg`` (SB3) and ``ddpg_batched`` (seed-batched).

Both learners subclass :class:`DDPGHyperparameters`, so a default or a rule changed here changes
both. What only one of them has is declared on that learner, with the reason:

* ``ddpg`` adds ``batch_norm`` and the update cadence (``train_freq``, ``gradient_steps``,
  ``n_envs``): SB3 provides them; the seed-batched loop is written for the paper's one gradient step
  per environment step of one swarm, without batch norm (the default of ``ddpg`` too).
* ``ddpg_batched`` holds ``hidden`` to two widths: its stacked networks are written out layer by
  layer for the paper's two FC layers, where SB3 builds any ``net_arch``.

Choices where the paper is silent or contradicts itself:

* momentum 0.5: the paper states 0.3 "in both actor and critic networks unless stated otherwise"
  and then, in the DDPG paragraph, 0.5 "for both actor and critic networks in DDPG"; the specific
  statement is the "stated otherwise".
* exploration: Ornstein-Uhlenbeck noise with the DDPG paper's theta = 0.15, sigma = 0.2 and unit
  time step, added in SB3's [-1, 1] action scale (stationary std 0.38 there, 0.19 in [0, 1] units;
  correlation time about 7 steps) and reset at each episode; the first ``learning_starts`` steps
  use uniform random actions (SB3's warm-up).
* output: SB3's tanh rescaled to the box, a = (tanh(z) + 1) / 2 = sigmoid(2 z).
* replay buffer: the whole default budget (100 000 transitions); the paper gives no size.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from swarm_marl.algorithms.common.checks import as_int_tuple, check_non_negative_int, check_positive
from swarm_marl.api import Setting

NoiseKind = Literal["ou", "normal", "none"]
NOISE_KINDS: tuple[NoiseKind, ...] = ("ou", "normal", "none")


@dataclass(frozen=True)
class DDPGHyperparameters:
    """The paper's centralised DDPG: its networks, SGD with momentum, OU exploration (see the module doc)."""

    setting: ClassVar[Setting] = "centralised"
    #: The paper's budget: 100 episodes of 1000 steps.
    default_total_steps: ClassVar[int] = 100_000

    channels: tuple[int, int] = (8, 8)
    """Output channels of the 3x3 and the 2x2 convolution (the paper gives none)."""
    hidden: tuple[int, ...] = (200, 200)
    """Widths of the fully connected layers of the actor and of the critic (the paper's: two of 200)."""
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
    """Replay buffer capacity of a run, in transitions (capped at the run's budget)."""
    learning_starts: int = 1000
    """Steps of uniform random actions before the first update."""
    noise: NoiseKind = "ou"
    """Exploration noise: "ou" (Ornstein-Uhlenbeck), "normal" (i.i.d. Gaussian) or "none"."""
    noise_sigma: float = 0.2
    """Noise scale in SB3's [-1, 1] action units (half of it in the env's [0, 1] units)."""
    noise_theta: float = 0.15
    """Mean-reversion rate of the OU noise per step (time step 1)."""
    torch_threads: int = 1
    """torch intra-op threads during training (1 was fastest for these networks here)."""

    def __post_init__(self) -> None:
        as_int_tuple(self, "channels", "hidden")
        check_positive(self, "learning_rate", "batch_size", "gamma", "tau", "buffer_size", "torch_threads")
        check_non_negative_int(self, "learning_starts")
        if len(self.channels) != 2:
            raise ValueError(f"channels={self.channels} is invalid: expected two widths (the 3x3 and the 2x2 convolution)")
        if not 0 <= self.momentum < 1:
            raise ValueError(f"momentum={self.momentum!r} is invalid: expected a number in [0, 1)")
        if self.noise not in NOISE_KINDS:
            raise ValueError(f"noise={self.noise!r} is invalid: expected 'ou', 'normal' or 'none'")

    def buffer_capacity(self, total_steps: int) -> int:
        """Replay rows of a run of ``total_steps`` steps: ``buffer_size``, capped at the budget, at least a batch."""
        return max(self.batch_size, min(self.buffer_size, total_steps))
