"""The physics fields of a configuration: everything the simulation core reads, and nothing else.

:class:`swarm_marl.config.AESFlockConfig` is the one public, validated configuration; its
:attr:`~swarm_marl.config.AESFlockConfig.physics` is this frozen subset. The core's functions
(:mod:`swarm_marl.core.dynamics`, :mod:`swarm_marl.core.lattice`) take it, so the task (presets,
rewards, episode rules) cannot leak into the physics.
"""

from __future__ import annotations

from dataclasses import dataclass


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
