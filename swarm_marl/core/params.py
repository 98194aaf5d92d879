"""The physics fields of a configuration: everything the simulation core reads, and nothing else.

:class:`swarm_marl.config.AESFlockConfig` is the one public, validated configuration; its
:attr:`~swarm_marl.config.AESFlockConfig.physics` is this frozen subset. The core's functions
(:mod:`swarm_marl.core.dynamics`, :mod:`swarm_marl.core.lattice`) take it, so the task (presets,
rewards, episode rules) cannot leak into the physics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple


@dataclass(frozen=True)
class PhysicsConfig:
    """The model's parameters (validated by :class:`swarm_marl.config.AESFlockConfig`, which builds it)."""

    n_robots: int
    lattice: str
    spacing: float
    cutoff: float
    position_noise: float
    v0: float
    dt: float
    substeps: int
    integrator: str
    sensing_noise: float
    heading_noise: float
    max_speed: float | None
    max_turn_rate: float | None
    divergence_factor: float

    @property
    def substep_length(self) -> float:
        """h = dt / substeps."""
        return self.dt / self.substeps


PHYSICS_FIELDS = tuple(PhysicsConfig.__dataclass_fields__)


class StepParams(NamedTuple):
    """The scalar parameters of the step kernels (``core.dynamics.step_params`` builds them)."""

    h: float
    """The sub-step length dt / substeps."""
    v0: float
    sensing_scale: float
    """D_r / sqrt(h): the magnitude of the sensing-noise vector added to the sensed force."""
    heading_scale: float
    """D_theta sqrt(h): the standard deviation of a sub-step's heading noise."""
    max_speed: float
    """+inf when off."""
    max_turn_rate: float
    """+inf when off."""
    semi_implicit: float
    """1.0 for semi-implicit Euler (move along the new heading), 0.0 for explicit."""
