"""What a task version is: the part of an environment that is not physics and not the RL API.

The simulation core (:mod:`swarm_marl.core`) moves the robots and measures the swarm; the episode
engine (:mod:`swarm_marl.engine`) applies actions, steps the core, keeps divergent states
finite and counts steps; the env classes turn arrays into the Gymnasium / PettingZoo API. A
:class:`Task` supplies everything else, once, for all of them:

* **presets**: named action bounds (the gains an action of 1 reaches) and reward weights;
* **rewards**: a compiled per-swarm team reward (its named terms and their bounded total) and a
  per-robot local reward;
* **episode end**: which swarms are terminated or truncated after a step;
* **observations**: the per-robot observation and the centralised image, with their spaces.

One step's per-swarm results travel as one numpy structured array of shape (B,) of the task's
:meth:`Task.results_dtype`: the engine's float fields (:data:`ENGINE_FLOAT_FIELDS`), the task's
:meth:`Task.reward_fields`, then :data:`ENGINE_FLAG_FIELDS`; compiled kernels read and write them
by name. The envs' infos are these fields (less ``terminated`` and ``truncated``, which the step
returns) plus ``step`` (:meth:`Task.info_keys`): flat, numeric, the same keys at reset and at
every step.

A task never sees the engine: it reads the swarms through a :class:`StepView`, named arrays that
the engine fills in place (the state after the step, the gains applied, the failure masks, the
step counts), and writes only what the view marks writable (the ended flags and the reward's
memory). So the tasks sit below the config and the engine, on the core alone.

Adding a task version: a module ``swarm_marl/tasks/vN.py`` with a :class:`Task` subclass and one
instance of it, ``TASK``; the registry (:mod:`swarm_marl.tasks.registry`) finds it by its file name
and publishes it under the ids :attr:`Task.ids` derives from its name.
"""

from __future__ import annotations

import abc
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
from gymnasium import spaces

from swarm_marl.core import SUMMARY_COLUMNS, Lattice, observations
from swarm_marl.tasks.ids import TaskIds

#: The float64 step fields every task's results start with, written by the engine: the swarm
#: summary (``swarm_marl.core.SUMMARY_COLUMNS``, on the new state at the gains just applied), the
#: mean clipped normalised action and the gains it maps to.
ENGINE_FLOAT_FIELDS: tuple[str, ...] = (
    *SUMMARY_COLUMNS,
    "mean_action_k", "mean_action_beta", "mean_action_alpha",
    "mean_gain_k", "mean_gain_beta", "mean_gain_alpha",
)
#: The step fields every task's results end with: the number of clipped action components,
#: ``diverged`` (a non-finite or spread-apart swarm) and ``too_few_active`` (fewer than 2 robots
#: left active after the step's failures, ``docs/tasks.md``: the engine terminates the episode),
#: all from the engine, then ``terminated`` and ``truncated`` (task, then engine).
ENGINE_FLAG_FIELDS: tuple[tuple[str, Any], ...] = (
    ("n_clipped_actions", np.int64),
    ("diverged", np.bool_),
    ("too_few_active", np.bool_),
    ("terminated", np.bool_),
    ("truncated", np.bool_),
)


@functools.cache
def _results_dtype(float_fields: tuple[str, ...]) -> np.dtype:
    """The results dtype with these float fields, one object per field list.

    Numba's dispatcher types a structured array quickly only for a dtype object it has already
    seen; an equal but new dtype object cost each kernel call that takes the results about 1.4 us
    more on the 2-core VM, so every engine but the first in a process paid it several times a step
    (``results/performance/README.md``, Robot failures).
    """
    return np.dtype([*((name, np.float64) for name in float_fields), *ENGINE_FLAG_FIELDS], align=True)


@dataclass(frozen=True)
class Preset:
    """What every task's preset has: a name and the gains (k, beta, alpha) an action of 1 reaches."""

    name: str
    action_bounds: tuple[float, float, float]
    """An action a in [0, 1]^3 maps to the gains ``a * action_bounds``."""

    def reward_weights(self) -> tuple[float, ...]:
        """The reward weights as a NamedTuple of floats (its fields named as the preset's), the form
        the task's compiled reward takes them in (default: none)."""
        return ()


class RewardMemory(NamedTuple):
    """What a reward remembers between steps, one entry per swarm (writable: the task keeps it)."""

    force: np.ndarray
    """(B,) float64: the swarm's F after the last step (after a reset: what the task sets)."""
    robot_force: np.ndarray
    """(B, N) float64: each robot's force after the last step, for the local reward."""


class StepView(NamedTuple):
    """B swarms as a task reads them: the engine's arrays, updated in place by every step and reset.

    Arrays are read-only except ``ended`` and ``memory``, the two things a task writes. A swarm's
    row holds the state after its last step (or its reset); inactive swarms' rows are meaningless
    to a step's results.
    """

    positions: np.ndarray
    """(B, N, 2) float64."""
    headings: np.ndarray
    """(B, N) float64, in (-pi, pi]."""
    unit_headings: np.ndarray
    """(B, N, 2) float64: cos and sin of the headings (bitwise ``np.cos``, ``np.sin`` of them)."""
    unit_forces: np.ndarray
    """(B, N, 2) float64: the spring forces at unit stiffness."""
    stiffness: np.ndarray
    """(B, 1) or (B, N) float64: the k applied in the last step (1 after a reset)."""
    mean_action: np.ndarray
    """(B, 1) or (B, N) float64: each gain set's mean clipped normalised action in the last step
    (0 for a failed robot, whose action is ignored)."""
    steps: np.ndarray
    """(B,) int64: steps taken in the current episodes."""
    moving: np.ndarray | None
    """(B, N) bool: the robots that took part in the last step (or will in the next); None: all (no
    failure in these episodes)."""
    present: np.ndarray | None
    """(B, N) bool: the robots in the bond graph (failure mode "vanish": the moving ones); None: all."""
    members: tuple[np.ndarray, np.ndarray] | tuple[None, None]
    """The moving robots as (index (B, N), count (B,)) int64 (see ``core.observations.centralised_image``),
    or (None, None) without failures."""
    lattice: Lattice
    preset: Preset
    weights: tuple[float, ...]
    """``preset.reward_weights()`` as a plain tuple: the form a compiled reward takes as an argument
    (numba types a plain tuple in C, a NamedTuple in Python, about 1.5 us a call); the kernel names
    them again with the preset's NamedTuple (``Weights(*weights)``)."""
    max_cycles: int
    noise_scale: float
    """D_r / sqrt(h), the magnitude of the sensing noise added to an observed force (0: off)."""
    image_channels: int
    ended: np.ndarray
    """(B,) bool, writable: the task marks the episodes that its step ended."""
    memory: RewardMemory


class Task(abc.ABC):
    """One task version (see the module docstring). Instances are stateless singletons."""

    name: ClassVar[str]
    """The version, e.g. "v0"; the value of ``AESFlockConfig.task``."""
    presets: ClassVar[Mapping[str, Preset]]
    default_preset: ClassVar[str]
    reward_terms: ClassVar[tuple[str, ...]]
    """Names of the weighted team-reward terms; the results and infos hold ``reward_<term>`` and
    ``reward_total`` (their sum, bounded)."""

    # ------------------------------------------------------------------------ presets
    def preset(self, name: str) -> Preset:
        """The preset called ``name``; ``ValueError`` naming the task's own presets otherwise."""
        if name in self.presets:
            return self.presets[name]
        from swarm_marl.tasks import TASKS

        owners = [task.name for task in TASKS.values() if name in task.presets]
        where = f"; {name!r} belongs to task {owners[0]}" if owners else ""
        raise ValueError(f"preset={name!r} is invalid for task {self.name!r}: expected one of {tuple(self.presets)}"
                         f"{where}")

    # ------------------------------------------------------------------------ results
    def reward_fields(self) -> tuple[str, ...]:
        """The task's fields of the step results: ``reward_<term>`` ..., then ``reward_total``."""
        return (*(f"reward_{term}" for term in self.reward_terms), "reward_total")

    def float_fields(self) -> tuple[str, ...]:
        """The float64 fields of the results, in order: the engine's, then the task's rewards."""
        return (*ENGINE_FLOAT_FIELDS, *self.reward_fields())

    def results_dtype(self) -> np.dtype:
        """The structured dtype of one swarm's step results (see the module docstring).

        Aligned, float fields first: they are one contiguous float64 block (the single envs read
        their infos through a float64 view of it). One dtype object per task, shared by every
        engine (:func:`_results_dtype`).
        """
        return _results_dtype(self.float_fields())

    def info_keys(self) -> tuple[str, ...]:
        """The keys of every env info, reset and step alike, in order (documented in the env manuals)."""
        return (*self.float_fields(), "step", "n_clipped_actions", "diverged", "too_few_active")

    # ------------------------------------------------------------------------ rewards and episode end
    @abc.abstractmethod
    def finish_step(self, results: np.ndarray, active: np.ndarray, view: StepView) -> int:
        """After the engine's part of a step: fill the reward fields and the episode flags.

        ``results`` (B,) holds the engine's fields of the step; ``active`` (B,) the swarms that
        stepped. Marks their ended episodes in ``view.ended`` and returns how many ended. Rows of
        inactive swarms are computed but meaningless; their flags are False.
        """

    @abc.abstractmethod
    def local_rewards(self, view: StepView, active: np.ndarray) -> np.ndarray:
        """(B, N) bounded per-robot rewards of the step just taken (``reward_mode="local"``)."""

    def reset_memory(self, view: StepView, index: np.ndarray) -> None:
        """Set what the reward remembers between steps (``view.memory``) for the swarms just reset
        (default: nothing)."""

    # ------------------------------------------------------------------------ observations
    def local_observation_space(self, lattice: Lattice) -> spaces.Box:
        """One robot's observation space (the same object is reused by the envs)."""
        low, high = observations.local_observation_bounds(lattice.max_degree)
        return spaces.Box(low, high, dtype=np.float32)

    def action_space(self) -> spaces.Box:
        """One swarm's (centralised) or one robot's (decentralised) action space: normalised gains
        (k, beta, alpha) in [0, 1]^3, times the preset's bounds. A new object per call, so that
        seeding one env's space never moves another's sampler."""
        return spaces.Box(0.0, 1.0, shape=(3,), dtype=np.float32)

    def image_space(self, n_robots: int, channels: int, side: int) -> spaces.Box:
        """The centralised observation / global state space, (C, side, side)."""
        bound = observations.image_bound(n_robots)
        return spaces.Box(-bound, bound, shape=(channels, side, side), dtype=np.float32)

    def local_observations(self, view: StepView, noise_angles: np.ndarray | None) -> np.ndarray:
        """(B, N, obs) float32 per-robot observations; ``noise_angles`` (B, N) drawn by the engine or None."""
        return observations.local_observations_with_noise(view.positions, view.headings, view.unit_forces,
                                                          view.lattice, view.noise_scale, noise_angles,
                                                          view.unit_headings, view.present, view.moving)

    def centralised_images(self, view: StepView) -> np.ndarray:
        """(B, C, side, side) float32 centralised images of every swarm (failed robots' cells zero)."""
        members = None if view.members[0] is None else view.members
        return observations.centralised_image(view.positions, view.headings, view.lattice, view.image_channels,
                                              members)

    # ------------------------------------------------------------------------ published ids
    @property
    def ids(self) -> TaskIds:
        """The module, Gymnasium, PettingZoo, BenchMARL and marl-eval names this task is published
        under, derived from ``name`` (:meth:`TaskIds.of`)."""
        return TaskIds.of(self.name)

    def __repr__(self) -> str:
        return f"<task {self.name}>"

    def __reduce__(self) -> str | tuple[Any, ...]:
        # A task pickles as a reference to its registered instance.
        from swarm_marl.tasks import get_task

        return (get_task, (self.name,))
