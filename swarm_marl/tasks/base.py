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

Adding a task version: a module ``swarm_marl/tasks/vN.py`` with a :class:`Task` subclass and one
instance of it, ``TASK``; the registry (:mod:`swarm_marl.tasks.registry`) finds it by its file name
and publishes it under the ids :attr:`Task.ids` derives from its name.
"""

from __future__ import annotations

import abc
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from gymnasium import spaces

from swarm_marl.core import _kernels
from swarm_marl.core.lattice import Lattice
from swarm_marl.core.observations import (
    ZSCORE_EPSILON,
    image_bound,
    local_observation_bounds,
    local_observations_with_noise,
)
from swarm_marl.tasks.ids import TaskIds

if TYPE_CHECKING:
    from swarm_marl.engine import BatchedSwarms

#: The float64 step fields every task's results start with, written by the engine: the swarm
#: summary (``_kernels.SUMMARY_COLUMNS``, on the new state at the gains just applied), the mean
#: clipped normalised action and the gains it maps to.
ENGINE_FLOAT_FIELDS: tuple[str, ...] = (
    *_kernels.SUMMARY_COLUMNS,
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

    def kernel_weights(self) -> tuple[float, ...]:
        """The reward weights, in the order the task's compiled reward takes them."""
        return ()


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
    def finish_step(self, results: np.ndarray, active: np.ndarray, engine: BatchedSwarms) -> int:
        """After the engine's part of a step: fill the reward fields and the episode flags.

        ``results`` (B,) holds the engine's fields of the step; ``active`` (B,) the swarms that
        stepped. Marks their ended episodes in ``engine.ended`` and returns how many ended. Rows of
        inactive swarms are computed but meaningless; their flags are False.
        """

    @abc.abstractmethod
    def local_rewards(self, engine: BatchedSwarms, active: np.ndarray) -> np.ndarray:
        """(B, N) bounded per-robot rewards of the step just taken (``reward_mode="local"``)."""

    def reset_memory(self, engine: BatchedSwarms, index: np.ndarray) -> None:
        """Set what the reward remembers between steps for the swarms just reset (default: nothing)."""

    # ------------------------------------------------------------------------ observations
    def local_observation_space(self, lattice: Lattice) -> spaces.Box:
        """One robot's observation space (the same object is reused by the envs)."""
        low, high = local_observation_bounds(lattice.max_degree)
        return spaces.Box(low, high, dtype=np.float32)

    def action_space(self) -> spaces.Box:
        """One swarm's (centralised) or one robot's (decentralised) action space: normalised gains
        (k, beta, alpha) in [0, 1]^3, times the preset's bounds. A new object per call, so that
        seeding one env's space never moves another's sampler."""
        return spaces.Box(0.0, 1.0, shape=(3,), dtype=np.float32)

    def image_space(self, n_robots: int, channels: int, side: int) -> spaces.Box:
        """The centralised observation / global state space, (C, side, side)."""
        bound = image_bound(n_robots)
        return spaces.Box(-bound, bound, shape=(channels, side, side), dtype=np.float32)

    def local_observations(self, engine: BatchedSwarms, noise_angles: np.ndarray | None) -> np.ndarray:
        """(B, N, obs) float32 per-robot observations; ``noise_angles`` (B, N) drawn by the engine or None."""
        return local_observations_with_noise(engine.positions, engine.headings, engine.unit_forces, engine.lattice,
                                             engine.noise_scale, noise_angles, engine.unit_headings,
                                             engine.present_mask, engine.moving_mask)

    def centralised_images(self, engine: BatchedSwarms) -> np.ndarray:
        """(B, C, side, side) float32 centralised images of every swarm."""
        config, lattice = engine.config, engine.lattice
        flat = _kernels.centralised_image(engine.positions, engine.headings, config.image_channels, lattice.side**2,
                                          ZSCORE_EPSILON, image_bound(config.n_robots), *engine.moving_members)
        return flat.reshape(engine.num_swarms, config.image_channels, lattice.side, lattice.side)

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
