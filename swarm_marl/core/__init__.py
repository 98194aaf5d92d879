"""The AES simulation core: pure array functions over explicit state, batch axis first.

No RL API and no renderer is imported here; the environments in :mod:`swarm_marl.envs` are thin
adapters over these functions. The names below (and the public modules ``dynamics``, ``lattice``,
``metrics``, ``observations``, ``rewards``, ``params``) are the core's API; the task versions
(:mod:`swarm_marl.tasks`) build on nothing else. ``_kernels`` and ``backends`` are the compiled
loops behind it, for the episode engine.
"""

from swarm_marl.core import _kernels, metrics, observations, rewards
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
from swarm_marl.core.metrics import METRIC_BOUND, SUMMARY_COLUMNS
from swarm_marl.core.params import PhysicsConfig
from swarm_marl.core.rewards import REWARD_BOUND, clip_reward, finite_term

#: The numba compile options of every kernel of the package (``numba.njit(**JIT_OPTIONS)``): cached,
#: nogil, numpy's error model; a task's compiled reward uses them too.
JIT_OPTIONS = _kernels._JIT

__all__ = [
    "JIT_OPTIONS",
    "METRIC_BOUND",
    "REWARD_BOUND",
    "SUMMARY_COLUMNS",
    "Lattice",
    "PhysicsConfig",
    "SwarmState",
    "build_lattice",
    "clip_reward",
    "finite_term",
    "initial_state",
    "is_diverged",
    "make_state",
    "metrics",
    "observations",
    "rewards",
    "step",
    "unit_spring_forces",
    "wrap_angle",
]
