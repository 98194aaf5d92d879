"""The AES simulation core: pure array functions over explicit state, batch axis first.

No RL API and no renderer is imported here; the environments in :mod:`swarm_marl.envs` are thin
adapters over these functions.
"""

from swarm_marl.core import metrics
from swarm_marl.core.dynamics import (
    SwarmState,
    initial_state,
    is_diverged,
    make_state,
    step,
    unit_spring_forces,
    wrap_angle,
)
from swarm_marl.core.lattice import Lattice, build_lattice

__all__ = [
    "Lattice",
    "SwarmState",
    "build_lattice",
    "initial_state",
    "is_diverged",
    "make_state",
    "metrics",
    "step",
    "unit_spring_forces",
    "wrap_angle",
]
