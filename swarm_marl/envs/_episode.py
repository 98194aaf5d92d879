"""One swarm's episode for the single envs: the episode engine with B = 1.

All episode rules (reset options, action checks and clipping, step, divergence, truncation) live in
:class:`swarm_marl.engine.BatchedSwarms` and the task; :class:`SwarmEpisode` holds an engine
with a single swarm, hands it the env's own generator, and turns its results into the single envs'
infos: flat dicts of numpy scalars (float64, int64, bool), the keys of ``task.info_keys()`` at
reset and at every step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from gymnasium.error import ResetNeeded

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import SUMMARY_COLUMNS, dynamics
from swarm_marl.core.lattice import Lattice
from swarm_marl.engine import BatchedSwarms, picklable_state
from swarm_marl.engine.validation import checked_failures, checked_option, readonly, reset_options

if TYPE_CHECKING:  # pygame is imported only when rendering
    from swarm_marl.envs.rendering import SwarmRenderer

_SUMMARY_COLUMNS = SUMMARY_COLUMNS

#: The keys ``reset(options=...)`` of the single envs accepts.
RESET_OPTION_KEYS = ("positions", "headings", "failures")


class StepOutcome(NamedTuple):
    """What one control step produced, for one swarm."""

    reward: np.float64
    """The bounded team reward (``info["reward_total"]``)."""
    local_reward: np.ndarray | None
    """(N,) bounded per-robot rewards when requested, else None."""
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    image: np.ndarray | None
    """(C, side, side) float32 centralised image of the new state when requested, else None."""


class SwarmEpisode:
    """The mutable part of one environment: the engine with one swarm."""

    def __init__(self, config: AESFlockConfig, per_robot_gains: bool, action_names: Sequence[str]) -> None:
        self.config = config
        self.engine = BatchedSwarms(config, 1, per_robot_gains=per_robot_gains, action_names=action_names)
        task = self.engine.task
        self._float_keys = task.float_fields()
        self._results = np.zeros(1, dtype=self.engine.results_dtype)  # refilled by every step
        self._bind_views()
        neutral = self.engine.reset_info_columns()  # (the keys and dtypes; the summary is set per reset)
        self._reset_template = {key: value[0] for key, value in neutral.items()}

    def _bind_views(self) -> None:
        """Views of the results buffer: its float64 block and its flags, read after every step.

        Iterating a float64 array yields numpy float64 scalars, so one ``zip`` builds the info.
        """
        results, dtype = self._results, self._results.dtype
        assert [dtype.fields[key][1] for key in self._float_keys] == [8 * i for i in range(len(self._float_keys))]
        self._floats = results.view(np.uint8)[: 8 * len(self._float_keys)].view(np.float64)
        self._flags = tuple(results[name] for name in ("n_clipped_actions", "diverged", "too_few_active", "terminated",
                                                       "truncated"))

    #: Views of the results buffer (:meth:`_bind_views`): pickling would copy them apart from it, so
    #: they are left out of the pickled state and made again on load (as the engine's own views are).
    _DERIVED = ("_floats", "_flags")

    def __getstate__(self) -> dict[str, Any]:
        return picklable_state(self, self._DERIVED)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        # The engine's shared results dtype (Task.results_dtype), not the equal copy pickling made.
        self._results = self._results.astype(self.engine.results_dtype)
        self._bind_views()

    @property
    def lattice(self) -> Lattice:
        return self.engine.lattice

    @property
    def stiffness(self) -> np.ndarray:
        """The k applied last, (1, 1) or (1, N); unit before the first step."""
        return self.engine.stiffness

    @property
    def steps(self) -> int:
        return int(self.engine.steps[0])

    @property
    def state(self) -> dynamics.SwarmState | None:
        """The current state as a batch of one (the engine's arrays, updated in place), or None before reset."""
        engine = self.engine
        if not engine.has_state[0]:
            return None
        return dynamics.SwarmState(engine.positions, engine.headings, engine.unit_forces)

    # ----------------------------------------------------------------------------------- reset
    def exact_state(self, options: Any) -> dict[str, Any]:
        """The validated reset options: "positions" (N, 2) and "headings" (N,) as (1, ...) arrays,
        "failures" (a mapping robot -> step) as a validated ``FailureSchedule`` of one swarm.

        Raises ``ValueError`` (``TypeError`` for non-numeric values) for options that are not a
        Mapping or None, unknown keys, wrong shapes, non-finite values and positions beyond
        ``MAX_POSITION_MAGNITUDE``; the env calls it before it re-seeds or changes anything.
        """
        options = reset_options(options, RESET_OPTION_KEYS)
        n = self.config.n_robots
        exact: dict[str, Any] = {
            name: checked_option(options.get(name), name, shape, 1, per_swarm=False)
            for name, shape in (("positions", (n, 2)), ("headings", (n,)))
        }
        # Validated here, once: the engine takes the FailureSchedule as it is.
        exact["failures"] = checked_failures(options.get("failures"), n, 1, per_swarm=False)
        return exact

    def reset(self, rng: np.random.Generator, exact: Mapping[str, Any]) -> dict[str, Any]:
        """Start a new episode from :meth:`exact_state`'s options (None: the random start)."""
        engine = self.engine
        engine.rngs[0] = rng
        engine.reset(positions=exact.get("positions"), headings=exact.get("headings"), failures=exact.get("failures"))
        info: dict[str, Any] = dict(self._reset_template)
        info.update(zip(_SUMMARY_COLUMNS, engine.summary()[0]))
        return info

    # ------------------------------------------------------------------------------------ step
    def check_can_step(self) -> None:
        self.engine.check_can_step()

    def step(
        self, actions: np.ndarray, rng: np.random.Generator, want_local_reward: bool = False, want_image: bool = False
    ) -> StepOutcome:
        """One control step with normalised actions (1, 3) or (1, N, 3) (checked and clipped by the engine)."""
        engine = self.engine
        engine.rngs[0] = rng
        outcome = engine.step(actions, None, want_local_reward, want_image, out=self._results)
        info: dict[str, Any] = dict(zip(self._float_keys, self._floats))
        clipped, diverged, too_few, terminated, truncated = self._flags
        info["step"] = engine.steps[0]
        info["n_clipped_actions"] = clipped[0]
        info["diverged"] = diverged[0]
        info["too_few_active"] = too_few[0]
        local, images = outcome.local_reward, outcome.images
        return StepOutcome(info["reward_total"], None if local is None else local[0], bool(terminated[0]),
                           bool(truncated[0]), info, None if images is None else images[0])

    # ---------------------------------------------------------------------------- observations
    def image(self) -> np.ndarray:
        """The centralised observation of the current state, (C, side, side) float32."""
        self._require_state()
        return self.engine.centralised_images()[0]

    def observations(self, rng: np.random.Generator) -> np.ndarray:
        """(N, 6D + 2) float32 per-robot observations; the sensing noise is drawn from ``rng``."""
        engine = self.engine
        engine.rngs[0] = rng
        return engine.local_observations()[0]

    # ------------------------------------------------------------------------ read-only views
    # Copies: the engine steps its arrays in place, and a view handed out must not change later.
    @property
    def positions(self) -> np.ndarray:
        self._require_state()
        return readonly(self.engine.positions[0].copy())

    @property
    def headings(self) -> np.ndarray:
        self._require_state()
        return readonly(self.engine.headings[0].copy())

    @property
    def forces(self) -> np.ndarray:
        """(N, 2) spring forces at the gains applied in the last step (unit stiffness before it)."""
        self._require_state()
        forces = self.engine.stiffness.reshape(-1, 1) * self.engine.unit_forces[0]
        forces.setflags(write=False)
        return forces

    @property
    def alive(self) -> np.ndarray:
        self._require_state()
        return readonly(self.engine.alive[0].copy())

    @property
    def newly_failed(self) -> int:
        """Robots that failed in the last step."""
        return self.engine.failed_in_last_step

    @property
    def failing(self) -> bool:
        """Whether this episode has a failure within ``max_cycles`` (else every robot stays active)."""
        return self.engine._failing

    def _require_state(self) -> None:
        if not self.engine.has_state[0]:
            raise ResetNeeded("The environment has no state before reset()")


class SwarmViewsMixin:
    """What both env classes expose the same way: exact-state views, lazy rendering, pickling.

    The class using it sets ``self._episode``, ``self.render_mode`` and ``self._renderer = None``.
    """

    _episode: SwarmEpisode
    render_mode: str | None
    metadata: dict[str, Any]
    _renderer: SwarmRenderer | None

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) read-only robot positions."""
        return self._episode.positions

    @property
    def headings(self) -> np.ndarray:
        """(N,) read-only headings in (-pi, pi]."""
        return self._episode.headings

    @property
    def forces(self) -> np.ndarray:
        """(N, 2) read-only spring forces at the gains applied in the last step."""
        return self._episode.forces

    @property
    def lattice(self) -> Lattice:
        """The fixed lattice and bond graph."""
        return self._episode.lattice

    @property
    def alive(self) -> np.ndarray:
        """(N,) read-only bool: robots that have not failed (vanished or frozen) in this episode."""
        return self._episode.alive

    def render(self) -> np.ndarray | None:
        """An (H, W, 3) uint8 frame in "rgb_array" mode; draws to a window in "human" mode."""
        if self.render_mode is None:
            from gymnasium.logger import warn

            warn("render() was called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from swarm_marl.envs.rendering import render_swarm  # pygame is imported only here

        self._renderer, frame = render_swarm(self._renderer, self._episode, self.render_mode, self.metadata["render_fps"])
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a window does not pickle; it reopens lazily
        return state
