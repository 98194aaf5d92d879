"""Task v1: v0's dynamics, observations and episode rules, with a reward that springs-off cannot game.

Why: on v0 the force term is F at the k just applied, so k = 0 (springs off) removes the force
penalty; it is the return-optimal policy in the DDPG box and does not flock. v1 measures the force
at unit stiffness, which no gain changes, so only a swarm that holds its lattice together scores.

Reward per control step, on the state after the step:

* team: ``r = -10 F_unit + 3 psi`` with F_unit = (1/N) sum_i |f_i| at k = 1 (``mean_force_unit``)
  and psi the polarisation; no force-change term, no action term;
* local (``reward_mode="local"``): ``r_i = -10 |f_i|_{k=1} + 3 psi_i`` with psi_i the alignment of
  robot i and its bonded neighbours (as v0's local mode).

Every reward is bounded (``core.rewards``). One preset, "v1": an action a in [0, 1]^3 maps to the
gains a * (1, 100, 2), a box that holds the ordering region and both instabilities (see
``docs/tasks.md``). Episode end: v0's (:func:`swarm_marl.tasks.v0.end_episode`).

### Info

The task's keys of every env info (the env manuals' row ``reward_...``), all 0 after ``reset()``:

| Key                 | Type    | Meaning                                                     | At reset |
|---------------------|---------|-------------------------------------------------------------|----------|
| reward_force        | float64 | team force term -10 F_unit (unbounded)                      | 0        |
| reward_polarisation | float64 | team polarisation term 3 psi                                | 0        |
| reward_total        | float64 | the terms' sum, bounded: the step's team reward             | 0        |
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
from numba import njit

from swarm_marl.core import JIT_OPTIONS, clip_reward, finite_term
from swarm_marl.core.rewards import bounded_reward, local_alignment
from swarm_marl.tasks.base import Preset, StepView, Task
from swarm_marl.tasks.v0 import end_episode


class Weights(NamedTuple):
    """The weights of v1's reward, as its compiled reward names them."""

    w_force: float
    w_polarisation: float


@dataclass(frozen=True)
class V1Preset(Preset):
    """Action bounds and the weights of ``-w_force F_unit + w_polarisation psi``."""

    w_force: float = 10.0
    w_polarisation: float = 3.0

    def reward_weights(self) -> Weights:
        return Weights(w_force=float(self.w_force), w_polarisation=float(self.w_polarisation))


PRESETS: Mapping[str, V1Preset] = MappingProxyType({
    "v1": V1Preset("v1", (1.0, 100.0, 2.0), w_force=10.0, w_polarisation=3.0),
})

REWARD_TERMS = ("force", "polarisation")


@njit(**JIT_OPTIONS)
def _finish(results, active, steps, ended, max_cycles, weights):
    """Team reward terms and bounded total of every swarm, then v0's episode end; returns episodes ended."""
    w = Weights(*weights)  # (a plain tuple as the argument: see StepView.weights)
    newly_ended = 0
    for b in range(results.shape[0]):
        row = results[b]
        force_term = -w.w_force * row["mean_force_unit"]
        polarisation_term = w.w_polarisation * row["polarisation"]
        row["reward_force"] = finite_term(force_term)  # (the total is bounded from the raw terms)
        row["reward_polarisation"] = finite_term(polarisation_term)
        row["reward_total"] = clip_reward(force_term + polarisation_term)
        newly_ended += end_episode(results, b, active, steps, ended, max_cycles)
    return newly_ended


class TaskV1(Task):
    """Task v1 (see the module docstring)."""

    name = "v1"
    presets = PRESETS
    default_preset = "v1"
    reward_terms = REWARD_TERMS

    def finish_step(self, results: np.ndarray, active: np.ndarray, view: StepView) -> int:
        return _finish(results, active, view.steps, view.ended, view.max_cycles, view.weights)

    def local_rewards(self, view: StepView, active: np.ndarray) -> np.ndarray:
        w = Weights(*view.weights)
        unit_force = np.hypot(view.unit_forces[..., 0], view.unit_forces[..., 1])
        alignment = local_alignment(view.headings, view.lattice, view.moving)
        return bounded_reward(-w.w_force * unit_force + w.w_polarisation * alignment)


TASK = TaskV1()
