"""The task's reward, as one formula used for the team reward (B,) and the local one (B, N)."""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_marl.config import RewardPreset
from swarm_marl.core.lattice import Lattice

REWARD_TERMS = ("force", "polarisation", "force_change", "action")
#: Rewards handed to learners are clipped into [-REWARD_BOUND, REWARD_BOUND] (NaN -> -REWARD_BOUND).
#: Normal episodes stay far inside (|r| < 100); only a swarm that has blown apart reaches it.
REWARD_BOUND = 1.0e6


def bounded_reward(value: Any) -> Any:
    """Clip a reward (float or array) into the finite bound so no inf or NaN reaches a learner."""
    return np.clip(np.nan_to_num(value, nan=-REWARD_BOUND), -REWARD_BOUND, REWARD_BOUND)


def reward_terms(force: Any, previous_force: Any, alignment: Any, mean_action: Any, preset: RewardPreset) -> dict[str, Any]:
    """The weighted terms of ``-w_f F + w_psi psi + w_d (F_prev - F) + w_a mean(a)`` and their sum.

    Works elementwise on floats or arrays of any shape: per swarm for the team reward (F the mean force magnitude, psi
    the polarisation), per robot for the local one. Returns ``{"force", "polarisation",
    "force_change", "action", "total"}``.
    """
    terms = {
        "force": -preset.w_force * force,
        "polarisation": preset.w_polarisation * alignment,
        "force_change": preset.w_force_change * (previous_force - force),
        "action": preset.w_action * mean_action,
    }
    terms["total"] = terms["force"] + terms["polarisation"] + terms["force_change"] + terms["action"]
    return terms


def local_alignment(headings: np.ndarray, lattice: Lattice) -> np.ndarray:
    """(B, N): |mean of exp(i theta)| over each robot and its bonded neighbours."""
    cos, sin = np.cos(headings), np.sin(headings)
    mask = lattice.slot_mask
    count = 1.0 + mask.sum(axis=1)
    mean_cos = (cos + (cos[:, lattice.neighbours] * mask).sum(axis=2)) / count
    mean_sin = (sin + (sin[:, lattice.neighbours] * mask).sum(axis=2)) / count
    return np.hypot(mean_cos, mean_sin)
