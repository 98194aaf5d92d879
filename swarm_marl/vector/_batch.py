"""Moved: the batched episode engine is :mod:`swarm_marl.envs._engine` (the single envs use it too).

Kept so that ``from swarm_marl.vector._batch import BatchedSwarms`` goes on working.
"""

from swarm_marl.envs._engine import RNG_MODES, BatchedSwarms, SeedLike, swarm_seeds

__all__ = ["RNG_MODES", "BatchedSwarms", "SeedLike", "swarm_seeds"]
