"""Many AES swarms as one array operation: batched core, vector environments, batched per-robot API.

* :class:`BatchedSwarms` — the episode engine (:mod:`swarm_marl.engine`, which the single
  envs run with B = 1): B swarms' state (B, N, ...) stepped in place by one kernel call, with
  per-swarm reset, step counts, divergence, bounded rewards and truncation.
* :class:`AESFlockVectorEnv` — Gymnasium ``VectorEnv`` of the centralised task (autoreset mode
  declared in ``metadata``), equal swarm by swarm to ``SyncVectorEnv`` over single envs.
* :class:`AESFlockSB3VecEnv` — the same as an SB3 ``VecEnv`` (SB3 / sb3-contrib train on it).
* :class:`AESFlockRobotVecEnv` — B x N robots as one SB3 ``VecEnv`` for parameter sharing.

Seeds: a vector seed s gives swarm b the seed s + b, so swarm b reproduces a single env reset with
``seed=s + b`` (see :mod:`swarm_marl.engine`).
"""

from __future__ import annotations

from typing import Any

from swarm_marl.engine import BatchedSwarms, swarm_seeds
from swarm_marl.vector.centralised import AESFlockVectorEnv

__all__ = ["AESFlockRobotVecEnv", "AESFlockSB3VecEnv", "AESFlockVectorEnv", "BatchedSwarms", "swarm_seeds"]


def __getattr__(name: str) -> Any:
    # The SB3 adapters import stable_baselines3 (and so torch): loaded only when asked for.
    if name in ("AESFlockSB3VecEnv", "AESFlockRobotVecEnv"):
        from swarm_marl.vector import sb3

        return getattr(sb3, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
