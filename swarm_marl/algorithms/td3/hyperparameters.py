"""Parameter-shared TD3's settings: one definition for ``td3_shared`` (SB3) and ``td3_shared_batched``.

Both learners subclass :class:`TD3Hyperparameters`. Only ``td3_shared`` has the update cadence and
the number of swarms per run (``train_freq``, ``gradient_steps``, ``n_copies``): SB3 provides them,
and the seed-batched loop is written for one gradient step per environment step of one swarm per
seed (the defaults of ``td3_shared``), its S swarms being S seeds.

Every robot's transition is a training sample, so sizes in samples (``batch_size``,
``buffer_size``) are robot transitions, while ``learning_starts`` counts environment steps (one
control step of a whole swarm), as budgets do everywhere in swarm_marl.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from swarm_marl.algorithms.common.checks import as_int_tuple, check_non_negative, check_non_negative_int, check_positive
from swarm_marl.api import Setting


@dataclass(frozen=True)
class TD3Hyperparameters:
    """Parameter-shared TD3 on per-robot observations: the decentralised counterpart of the paper's DDPG.

    The same FC 200 - FC 200 ReLU head and output-layer initialisation as DDPG's, and SB3's TD3
    defaults for the rest (Adam, tau 0.005, policy delay 2, target smoothing 0.2 clipped at 0.5).
    """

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
    """Replay buffer capacity of a run, in robot transitions (capped at the run's budget)."""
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
    torch_threads: int = 1
    """torch intra-op threads during training."""

    def __post_init__(self) -> None:
        as_int_tuple(self, "hidden")
        check_positive(self, "learning_rate", "batch_size", "gamma", "tau", "buffer_size", "policy_delay", "torch_threads")
        check_non_negative_int(self, "learning_starts")
        check_non_negative(self, "noise_sigma", "target_policy_noise", "target_noise_clip")

    def buffer_capacity(self, total_steps: int, robots: int) -> int:
        """Replay rows of a run of ``total_steps`` steps of ``robots`` robots: ``buffer_size``, capped at
        the budget's robot transitions, at least a batch."""
        return max(self.batch_size, min(self.buffer_size, total_steps * robots))
