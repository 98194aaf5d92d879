"""Task v0: the reward, presets and episode rules of "Learning to Flock with Policy Gradients".

Presets (gains at action 1, reward weights):

* "ddpg": bounds (k, beta, alpha) = (1, 4, 0.1); ``r = -10 F + 3 psi + 0.5 (F_prev - F)``;
* "trpo": bounds (2, 5, 0.1); ``r = -3 F + 0.1 psi + 0.2 mean(a)``.

F is the mean spring-force magnitude (1/N) sum_i |k f_i| on the state after the step, at the k
just applied; psi the polarisation after the step; F_prev the previous step's F (after a reset:
the reset state's F at k = 1); mean(a) the mean of the clipped normalised action's 3 components.
Local mode: robot i gets the same formula on its own force |k_i f_i|, its previous force and the
alignment of itself and its bonded neighbours. Every reward is bounded (``core.rewards``).

Episode end: terminated when the engine finds the swarm diverged or left with fewer than 2 active
robots (robot failures); truncated after ``max_cycles`` steps unless terminated. Observations: the core's (:class:`swarm_marl.tasks.base.Task`'s defaults).
The full specification is in ``docs/tasks.md``.

### Info

The task's keys of every env info (the env manuals' row ``reward_...``), all 0 after ``reset()``:

| Key                 | Type    | Meaning                                                     | At reset |
|---------------------|---------|-------------------------------------------------------------|----------|
| reward_force        | float64 | team force term -w_f F (unbounded)                          | 0        |
| reward_polarisation | float64 | team polarisation term w_psi psi                            | 0        |
| reward_force_change | float64 | w_d (F_prev - F)                                            | 0        |
| reward_action       | float64 | w_a mean(a)                                                 | 0        |
| reward_total        | float64 | the terms' sum, bounded: the step's team reward             | 0        |
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from swarm_marl.core import JIT_OPTIONS, clip_reward, finite_term, metrics
from swarm_marl.core.rewards import bounded_reward, local_alignment, robot_force_magnitude
from swarm_marl.tasks.base import Preset, StepView, Task


class Weights(NamedTuple):
    """The weights of v0's reward, as its compiled reward names them."""

    w_force: float
    w_polarisation: float
    w_force_change: float
    w_action: float


@dataclass(frozen=True)
class RewardPreset(Preset):
    """Action bounds and the weights of ``-w_force F + w_polarisation psi + w_force_change (F_prev - F)
    + w_action mean(a)``."""

    w_force: float = 0.0
    w_polarisation: float = 0.0
    w_force_change: float = 0.0
    w_action: float = 0.0

    def reward_weights(self) -> Weights:
        return Weights(w_force=float(self.w_force), w_polarisation=float(self.w_polarisation),
                       w_force_change=float(self.w_force_change), w_action=float(self.w_action))


PRESETS: Mapping[str, RewardPreset] = MappingProxyType({
    "ddpg": RewardPreset("ddpg", (1.0, 4.0, 0.1), w_force=10.0, w_polarisation=3.0, w_force_change=0.5, w_action=0.0),
    "trpo": RewardPreset("trpo", (2.0, 5.0, 0.1), w_force=3.0, w_polarisation=0.1, w_force_change=0.0, w_action=0.2),
})

REWARD_TERMS = ("force", "polarisation", "force_change", "action")


# ------------------------------------------------------------------------------ compiled rules
@njit(**JIT_OPTIONS)
def _terms(force, previous_force, alignment, mean_action, w_force, w_polarisation, w_force_change, w_action):
    """The weighted terms of -w_f F + w_psi psi + w_d (F_prev - F) + w_a mean(a) and their total.

    Pure arithmetic: compiled for the step kernel, and evaluated elementwise on arrays as
    ``_terms.py_func`` by :func:`reward_terms`, so the formula is written once.
    """
    force_term = -w_force * force
    polarisation_term = w_polarisation * alignment
    change_term = w_force_change * (previous_force - force)
    action_term = w_action * mean_action
    return force_term, polarisation_term, change_term, action_term, force_term + polarisation_term + change_term + action_term


@njit(**JIT_OPTIONS)
def end_episode(results, b, active, steps, ended, max_cycles):
    """The episode end of swarm b: terminated = diverged or too few active robots (``too_few_active``,
    robot failures); truncated after ``max_cycles`` steps unless terminated.

    Both flags are False for an inactive swarm (the engine leaves its ``diverged`` and
    ``too_few_active`` False). Marks an active swarm's ended episode in ``ended``; returns 1 if it
    ended now, else 0.
    """
    row = results[b]
    terminated = row["diverged"] or row["too_few_active"]
    truncated = active[b] and steps[b] >= max_cycles and not terminated
    row["terminated"] = terminated
    row["truncated"] = truncated
    if active[b] and (terminated or truncated):
        ended[b] = True
        return 1
    return 0


@njit(**JIT_OPTIONS)
def _finish(results, active, steps, previous_force, ended, max_cycles, weights):
    """Team reward terms and bounded total of every swarm, then the episode end; returns episodes ended."""
    w = Weights(*weights)  # (a plain tuple as the argument: see StepView.weights)
    newly_ended = 0
    for b in range(results.shape[0]):
        row = results[b]
        force = row["mean_force"]
        mean_action = (((0.0 + row["mean_action_k"]) + row["mean_action_beta"]) + row["mean_action_alpha"]) / 3.0
        force_term, polarisation_term, change_term, action_term, total = _terms(
            force, previous_force[b], row["polarisation"], mean_action, w.w_force, w.w_polarisation, w.w_force_change,
            w.w_action)
        row["reward_force"] = finite_term(force_term)  # (the total is bounded from the raw terms)
        row["reward_polarisation"] = finite_term(polarisation_term)
        row["reward_force_change"] = finite_term(change_term)
        row["reward_action"] = finite_term(action_term)
        row["reward_total"] = clip_reward(total)
        newly_ended += end_episode(results, b, active, steps, ended, max_cycles)
        if active[b]:
            previous_force[b] = force
    return newly_ended


def reward_terms(force: Any, previous_force: Any, alignment: Any, mean_action: Any, preset: RewardPreset) -> dict[str, Any]:
    """The weighted terms (elementwise on floats or arrays) and their unbounded ``"total"``.

    Per swarm for the team reward (F the mean force magnitude, psi the polarisation), per robot
    for the local one. Returns ``{"force", "polarisation", "force_change", "action", "total"}``.
    """
    w = preset.reward_weights()
    values = _terms.py_func(force, previous_force, alignment, mean_action, w.w_force, w.w_polarisation,
                            w.w_force_change, w.w_action)
    return dict(zip((*REWARD_TERMS, "total"), values))


class TaskV0(Task):
    """Task v0 (see the module docstring)."""

    name = "v0"
    presets = PRESETS
    default_preset = "ddpg"
    reward_terms = REWARD_TERMS

    def finish_step(self, results: np.ndarray, active: np.ndarray, view: StepView) -> int:
        return _finish(results, active, view.steps, view.memory.force, view.ended, view.max_cycles, view.weights)

    def local_rewards(self, view: StepView, active: np.ndarray) -> np.ndarray:
        preset = view.preset
        assert isinstance(preset, RewardPreset)  # every v0 preset is
        robot_force = robot_force_magnitude(view.unit_forces, view.stiffness)
        alignment = local_alignment(view.headings, view.lattice, view.moving)
        terms = reward_terms(robot_force, view.memory.robot_force, alignment, view.mean_action, preset)
        view.memory.robot_force[active] = robot_force[active]
        return bounded_reward(terms["total"])

    def reset_memory(self, view: StepView, index: np.ndarray) -> None:
        # F_prev before the first step: the reset state's F at unit stiffness (k = 1 after a reset).
        view.memory.force[index] = metrics.swarm_summary(view.positions[index], view.headings[index],
                                                         view.unit_forces[index], view.stiffness[index],
                                                         view.lattice)[:, 1]
        unit = np.ones((len(index), 1))
        view.memory.robot_force[index] = robot_force_magnitude(view.unit_forces[index], unit)


TASK = TaskV0()
