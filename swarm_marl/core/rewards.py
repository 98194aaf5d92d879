"""What every task's reward is built from: the bound on rewards and the per-robot quantities.

The reward formulas themselves belong to the task versions (:mod:`swarm_marl.tasks`); the bound is
written once, as the compiled scalar function :func:`clip_reward` that the tasks' step kernels
call (with :func:`finite_term` for the terms they report), and applied here to floats or arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_marl.core import _kernels
from swarm_marl.core.lattice import Lattice

#: Rewards handed to learners are clipped into [-REWARD_BOUND, REWARD_BOUND] (NaN -> -REWARD_BOUND).
#: Normal episodes stay far inside (|r| < 100 per step); only a swarm that has blown apart reaches it.
REWARD_BOUND = _kernels.REWARD_BOUND

#: Compiled (callable from the tasks' kernels and from Python): one reward clipped into
#: [-REWARD_BOUND, REWARD_BOUND]; NaN -> -REWARD_BOUND, +-inf -> the bound of its sign.
clip_reward = _kernels._bounded_reward
#: Compiled: a reward term as reported in the infos, itself when finite, else ``clip_reward`` of it.
finite_term = _kernels._finite_term


def bounded_reward(value: Any) -> Any:
    """Clip a reward (float or array) into the finite bound so no inf or NaN reaches a learner.

    NaN becomes -REWARD_BOUND and +-inf the bound of its sign. Returns a float64 scalar for a
    scalar and a new float64 array of the same shape for an array.
    """
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0:
        return np.float64(clip_reward(float(array)))
    return _kernels.bounded_rewards(np.ascontiguousarray(array))


def robot_force_magnitude(unit_forces: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
    """(B, N): |k_i f_i|, each robot's spring-force magnitude at its gain k_i.

    ``unit_forces`` (B, N, 2) at unit stiffness; ``stiffness`` (B, 1) or (B, N), the k applied.
    """
    return np.abs(stiffness) * np.hypot(unit_forces[..., 0], unit_forces[..., 1])


def local_alignment(headings: np.ndarray, lattice: Lattice, counted: np.ndarray | None = None) -> np.ndarray:
    """(B, N): |mean of exp(i theta)| over each robot and its bonded neighbours.

    ``counted`` (B, N) bool, optional: only the neighbours in it are counted (failed robots are
    left out of psi_i); None: all.
    """
    cos, sin = np.cos(headings), np.sin(headings)
    mask = lattice.slot_mask
    if counted is not None:
        mask = mask & counted[:, lattice.neighbours]
    count = 1.0 + mask.sum(axis=-1)
    mean_cos = (cos + (cos[:, lattice.neighbours] * mask).sum(axis=2)) / count
    mean_sin = (sin + (sin[:, lattice.neighbours] * mask).sum(axis=2)) / count
    return np.hypot(mean_cos, mean_sin)
