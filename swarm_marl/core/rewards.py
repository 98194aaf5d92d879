"""The task's reward, as one formula used for the team reward (B,) and the local one (B, N).

The formula and the bound are written once, as the compiled scalar functions
``_kernels._reward_terms`` and ``_kernels._bounded_reward``: the episode engine's fused step calls
them per swarm, and the functions below apply them to floats or arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_marl.config import RewardPreset
from swarm_marl.core import _kernels
from swarm_marl.core.lattice import Lattice

REWARD_TERMS = ("force", "polarisation", "force_change", "action")
#: Rewards handed to learners are clipped into [-REWARD_BOUND, REWARD_BOUND] (NaN -> -REWARD_BOUND).
#: Normal episodes stay far inside (|r| < 100); only a swarm that has blown apart reaches it.
REWARD_BOUND = _kernels.REWARD_BOUND


def bounded_reward(value: Any) -> Any:
    """Clip a reward (float or array) into the finite bound so no inf or NaN reaches a learner.

    NaN becomes -REWARD_BOUND and +-inf the bound of its sign. Returns a float64 scalar for a
    scalar and a new float64 array of the same shape for an array.
    """
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0:
        return np.float64(_kernels._bounded_reward(float(array)))
    return _kernels.bounded_rewards(np.ascontiguousarray(array))


def reward_terms(force: Any, previous_force: Any, alignment: Any, mean_action: Any, preset: RewardPreset) -> dict[str, Any]:
    """The weighted terms of ``-w_f F + w_psi psi + w_d (F_prev - F) + w_a mean(a)`` and their sum.

    Works elementwise on floats or arrays of any shape: per swarm for the team reward (F the mean force magnitude, psi
    the polarisation), per robot for the local one. Returns ``{"force", "polarisation",
    "force_change", "action", "total"}`` (not bounded; see :func:`bounded_reward`).
    """
    values = _kernels._reward_terms.py_func(force, previous_force, alignment, mean_action, preset.w_force,
                                            preset.w_polarisation, preset.w_force_change, preset.w_action)
    return dict(zip((*REWARD_TERMS, "total"), values))


def robot_force_magnitude(unit_forces: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
    """(B, N): |k_i f_i|, each robot's spring-force magnitude at its gain k_i (the local reward's F).

    ``unit_forces`` (B, N, 2) at unit stiffness; ``stiffness`` (B, 1) or (B, N), the k applied.
    """
    return np.abs(stiffness) * np.hypot(unit_forces[..., 0], unit_forces[..., 1])


def local_alignment(headings: np.ndarray, lattice: Lattice) -> np.ndarray:
    """(B, N): |mean of exp(i theta)| over each robot and its bonded neighbours."""
    cos, sin = np.cos(headings), np.sin(headings)
    mask = lattice.slot_mask
    count = 1.0 + mask.sum(axis=1)
    mean_cos = (cos + (cos[:, lattice.neighbours] * mask).sum(axis=2)) / count
    mean_sin = (sin + (sin[:, lattice.neighbours] * mask).sum(axis=2)) / count
    return np.hypot(mean_cos, mean_sin)
