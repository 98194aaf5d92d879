"""``aes_flock_v1``: the per-robot AES flocking env on task v1, PettingZoo-style factories.

    from swarm_marl import aes_flock_v1
    par = aes_flock_v1.parallel_env(n_robots=100)   # ParallelEnv, one agent per robot
    aec = aes_flock_v1.env(n_robots=100)            # AEC form (PettingZoo's parallel_to_aec wrapper)

The full documentation is the docstring of :mod:`swarm_marl.envs.aes_flock`.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from swarm_marl._registration import with_task
from swarm_marl.envs.aes_flock import AESFlockAECEnv, AESFlockEnv
from swarm_marl.envs.aes_flock import __doc__ as _env_doc

__doc__ = _env_doc


def parallel_env(render_mode: str | None = None, **options: Any) -> AESFlockEnv:
    """The per-robot ParallelEnv on task v1; ``options`` are fields of :class:`swarm_marl.config.AESFlockConfig`."""
    return AESFlockEnv(render_mode=render_mode, **with_task("v1", options, "aes_flock_v1"))


def raw_env(render_mode: str | None = None, **options: Any) -> AECEnv:
    """The AEC form: :class:`AESFlockAECEnv` (``parallel_to_aec``'s wrapper, checking each action at
    its agent's step) inside PettingZoo's ``OrderEnforcingWrapper``, as ``parallel_to_aec`` builds it."""
    return OrderEnforcingWrapper(AESFlockAECEnv(parallel_env(render_mode=render_mode, **options)))


def env(render_mode: str | None = None, **options: Any) -> AECEnv:
    """The AEC form, as PettingZoo's ``env()`` factories give it."""
    return raw_env(render_mode=render_mode, **options)


__all__ = ["AESFlockAECEnv", "AESFlockEnv", "env", "parallel_env", "raw_env"]
