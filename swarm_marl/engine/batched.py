"""The episode engine: B swarms' episodes as one set of arrays, the only implementation of the episode rules.

Every environment is an adapter over :class:`BatchedSwarms`: the single envs
(:mod:`swarm_marl.envs.aes_flock`, :mod:`swarm_marl.envs.centralised`) hold one with B = 1, the vector
envs (:mod:`swarm_marl.vector`) one with B swarms, and the batched static-gain search
(:func:`swarm_marl.algorithms.references.static_action_episodes`) one per batch of episodes. The
rules written here, once:

* **reset**: the random start (``core.dynamics.initial_state``: jitter, then headings) or an exact
  state (``positions`` (N, 2), ``headings`` (N,), validated by :mod:`swarm_marl.engine.validation` before anything is
  drawn); the gains applied last are unit (k = 1); the task then sets what its reward remembers
  (``reset_memory``);
* **actions**: a NaN or infinite action raises ``ValueError`` naming its owner, a non-numeric one
  (bool, complex, strings, objects) ``TypeError``, before anything changes; finite ones are
  clipped into [0, 1] and counted; gains = action x the preset's bounds;
* **step**: the in-place batched driver (``core.backends.numba_batched``, bitwise equal to
  ``core.dynamics.step``); then divergence (a non-finite state or a radius of gyration above
  ``divergence_factor`` x the lattice's), and a non-finite state is replaced by the last finite one
  so no NaN reaches an observation or a reward; then the swarm summary on the new state at the k
  just applied; stepping an ended swarm (or one never reset) raises ``gymnasium.error.ResetNeeded``.

What is not physics and not bookkeeping belongs to the task (:mod:`swarm_marl.tasks`, chosen by
``config.task``): the rewards, which swarms are terminated or truncated, the observations. The core
receives only ``config.physics``. One step's per-swarm results are one structured array (B,) of
the task's ``results_dtype``, written by name by the engine's kernels and then the task's.

The engine's part of a step is one path for every configuration (:mod:`swarm_marl.engine.kernels`):
prepare (action check and clip, the last finite state, the robots failed in the previous step
leave), the core's driver, finish (divergence, keep-last-finite, step count, gains applied,
summary, the robots whose failure step it is). Failed robots are masks in those phases; while no
failure is due the failure state is None and every failure branch compiles away. For small
noise-free batches the three phases are one compiled call (``kernels.advance_serial``) and the
task's (rewards, episode flags) one more, so a B = 1 env pays a few kernel calls per step, not
dozens of numpy calls.

Randomness and seeds. ``rng_mode="per_swarm"`` (default): swarm b owns a ``np.random.Generator``
``rngs[b]``, made exactly as a single env makes its own, ``gymnasium.utils.seeding.np_random(seed_b)``,
and draws from it what a single env draws, in the same order (reset: jitter, headings, then the
observation noise of the per-robot env; step: sensing-noise angles, heading noise, observation
noise). A single env puts its own ``np_random`` in ``rngs[0]``. A vector seed ``s`` gives swarm b the
seed ``s + b``, as Gymnasium's ``SyncVectorEnv`` and SB3's ``DummyVecEnv`` do; so swarm b equals a
single env reset with ``seed=s + b`` and reset without a seed after each of its episodes, bit for
bit. The price, only when noise is on, is one small generator call per swarm and step.
``rng_mode="shared"``: one generator draws the noise of all swarms in one call, (substeps, B, N);
reproducible under the vector seed, but not equal to single envs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import _kernels, dynamics
from swarm_marl.core.backends import numba_batched
from swarm_marl.core.lattice import Lattice, build_lattice
from swarm_marl.core.observations import image_bound, sensing_noise_scale
from swarm_marl.engine import kernels
from swarm_marl.engine.kernels import BONDS, COUNT, MEMBERS, NEVER, NEWLY, NEXT, EngineArrays, FailureState, StepRules
from swarm_marl.engine.validation import (
    NUMERIC_KINDS,
    FailureSchedule,
    check_memory,
    checked_failures,
    checked_option,
    not_finite_error,
    numeric_array,
    readonly,
    shape_error,
)
from swarm_marl.tasks import Task
from swarm_marl.tasks.base import RewardMemory, StepView

RNG_MODES = ("per_swarm", "shared")
SeedLike = int | Sequence[int | None] | None

NOT_RESET = "Cannot call step() before calling reset()"
ENDED = "The episode has ended (terminated or truncated); call reset() before step()"


def picklable_state(obj: Any, derived: Sequence[str]) -> dict[str, Any]:
    """``obj``'s attributes less ``derived``, the views its ``__setstate__`` makes again: pickled, a
    view would become an array of its own, apart from the array it views."""
    return {name: value for name, value in obj.__dict__.items() if name not in derived}


def swarm_seeds(seed: SeedLike, num_swarms: int) -> list[int | None]:
    """Per-swarm seeds: None -> fresh entropy each; int s -> s, s + 1, ...; a sequence as given."""
    if seed is None:
        return [None] * num_swarms
    if isinstance(seed, bool):  # an int to Python, never a seed here
        raise TypeError(f"seed must be None, an int or a sequence of seeds, got {seed!r}")
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + b for b in range(num_swarms)]
    seeds = list(seed)
    if len(seeds) != num_swarms:
        raise ValueError(f"seed must be None, an int or {num_swarms} seeds; got {len(seeds)} seeds")
    return seeds


class StepOutcome(NamedTuple):
    """One control step of B swarms (new arrays; rows of swarms that did not step are meaningless)."""

    results: np.ndarray
    """(B,) structured array of the task's ``results_dtype``: the summary, mean action and gains
    (``ENGINE_FLOAT_FIELDS``), ``reward_<term>`` and ``reward_total`` (the bounded team reward),
    then the clipped count and diverged / terminated / truncated (``ENGINE_FLAG_FIELDS``)."""
    local_reward: np.ndarray | None
    """(B, N) bounded per-robot rewards when asked, else None."""
    images: np.ndarray | None
    """(B, C, side, side) float32 centralised images of the new states when asked, else None."""


# ------------------------------------------------------------------------------------ engine
class BatchedSwarms:
    """The mutable state of B swarms of one configuration and their episodes, stepped together in place.

    Arrays (read them, do not write them): ``positions`` (B, N, 2), ``headings`` (B, N),
    ``unit_headings`` (B, N, 2) (cos/sin cache of the headings), ``unit_forces`` (B, N, 2),
    ``stiffness`` (B, 1) or (B, N) (the k applied last; 1 after a reset), ``previous_force`` (B,),
    ``previous_robot_force`` (B, N), ``steps`` (B,) int64, ``has_state`` and ``ended`` (B,) bool.
    ``per_robot_gains`` chooses between one set of gains per swarm (centralised) and one per robot.
    ``action_names``: how a non-finite action's owner is named in the error (index g of a swarm's
    action rows: robot names for a single per-robot env, ``["the swarm"]`` for the centralised
    one); default "swarm b" / "swarm b, robot i".
    """

    def __init__(
        self,
        config: AESFlockConfig,
        num_swarms: int,
        *,
        per_robot_gains: bool = False,
        rng_mode: str = "per_swarm",
        parallel_threshold: int | None = None,
        action_names: Sequence[str] | None = None,
    ) -> None:
        if isinstance(num_swarms, bool) or not isinstance(num_swarms, (int, np.integer)) or num_swarms < 1:
            raise ValueError(f"num_swarms={num_swarms!r} is invalid: expected an integer >= 1")
        if rng_mode not in RNG_MODES:
            raise ValueError(f"rng_mode={rng_mode!r} is invalid: expected one of {RNG_MODES}")
        check_memory(config, int(num_swarms), per_robot_gains)
        self.config = config
        self.task: Task = config.task_spec
        self.num_swarms = int(num_swarms)
        self.per_robot_gains = per_robot_gains
        self.rng_mode = rng_mode
        self.parallel_threshold = parallel_threshold
        self.action_names = None if action_names is None else list(action_names)
        physics = config.physics  # the core sees the physics fields only
        self.lattice: Lattice = build_lattice(physics)
        self.stencil = numba_batched.BondStencil(self.lattice)
        self.params = tuple(dynamics.step_params(physics))  # (a plain tuple: see engine.kernels)
        self.action_bounds = config.action_bounds  # (3,) float64; the config builds a new array per access
        #: The preset's reward weights, named (``Preset.reward_weights``).
        self.reward_weights = config.reward_preset.reward_weights()
        self.results_dtype = self.task.results_dtype()
        self._divergence_radius = config.divergence_factor * self.lattice.nominal_radius_of_gyration
        self.noise_scale = sensing_noise_scale(config.sensing_noise, config.substep_length)
        self._noise_free = config.sensing_noise == 0.0 and config.heading_noise == 0.0
        b, n = self.num_swarms, config.n_robots
        g = n if per_robot_gains else 1
        self.action_shape = (b, n, 3) if per_robot_gains else (b, 3)
        self.positions = np.zeros((b, n, 2))
        self.headings = np.zeros((b, n))
        self.unit_headings = np.zeros((b, n, 2))
        self.unit_forces = np.zeros((b, n, 2))
        self.stiffness = np.ones((b, g))
        self.previous_force = np.zeros(b)
        self.previous_robot_force = np.zeros((b, n))
        self.steps = np.zeros(b, dtype=np.int64)
        self.has_state = np.zeros(b, dtype=bool)
        self.ended = np.zeros(b, dtype=bool)
        self._unready = b  # swarms without a state or with an ended episode (none: no check needed)
        self._everyone = np.ones(b, dtype=bool)
        self._everyone.setflags(write=False)
        self._gains = np.zeros((b, g, 3))
        self.robot_mean_action = np.zeros((b, g))
        self._backup = np.zeros((b, n, 7))
        # A task that observes the core's image (the default Task.centralised_images) gets it from
        # the step kernel, which has the new state in cache: no second pass over the swarms.
        self._image_in_step = type(self.task).centralised_images is Task.centralised_images
        self._image_shape = (b, config.image_channels, self.lattice.side**2)
        self._image_bound = image_bound(n)
        # Noise-free batches small enough for the serial driver run the engine's step in one compiled call.
        self._fused = self._noise_free and numba_batched.uses_serial_driver(b, n, self.stencil, parallel_threshold)
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(b)]
        self.shared_rng: np.random.Generator = seeding.np_random(None)[0]
        # Robot failures (docs/tasks.md): each robot's failure step (NEVER: none). While no swarm's
        # episode has a failure within max_cycles, every kernel runs its failure-free specialisation.
        self.failure_steps = np.full((b, n), NEVER, dtype=np.int64)
        self._vanish = config.failure_mode == "vanish"
        self._failing = False
        self._masks = np.ones((3, b, n), dtype=bool)  # moving, present, alive (see kernels.MOVING ...)
        self._events = np.zeros((6, b), dtype=np.int64)  # see kernels.NEXT ... BONDS
        #: Robots that failed in the last step, over all swarms (``newly_failed.sum()`` as a Python int,
        #: so that a check per step costs no array operation).
        self.failed_in_last_step = 0
        # The robots (and, with vanishing, the bonds) that take part, as members (``_kernels._member_count``:
        # indices, with counts in events): the metrics visit only them, so a failed swarm's step costs
        # less than an intact one's. Columns: N robots (members, then the failed), then E bonds (vanish).
        self._all_members = np.concatenate([np.arange(n), np.arange(len(self.lattice.bonds) if self._vanish else 0)])
        self._member_index = np.tile(self._all_members, (b, 1))
        # Vanishing cuts bonds per swarm; freezing keeps the shared weights (a writable copy: one kernel types both).
        self._weights = np.repeat(self.stencil.weights, b if self._vanish else 1, axis=0)
        self._bind()

    #: What :meth:`_bind` derives from the owning arrays. Pickling (and so ``copy.deepcopy`` and
    #: cloudpickle) would copy each view apart from its base, leaving masks and kernel arguments that
    #: the engine no longer writes: they are left out of the pickled state and made again on load,
    #: with the bond stencil (whose ``weights`` is a view of its ``weight``), rebuilt from the lattice.
    _DERIVED = ("stencil", "_moving", "_present", "_alive", "_robots", "_arrays", "_rules", "_failing_state",
                "moving_mask", "present_mask", "moving_members", "_failures", "view")

    def _bind(self) -> None:
        """The views of the engine's arrays and the kernels' argument groups (see ``_DERIVED``)."""
        n, config = self.config.n_robots, self.config
        self._moving, self._present, self._alive = self._masks
        self._robots = (self._member_index[:, :n], self._events[MEMBERS])
        self._arrays = tuple(EngineArrays(
            positions=self.positions, headings=self.headings, unit_headings=self.unit_headings,
            unit_forces=self.unit_forces, gains=self._gains, stiffness=self.stiffness, steps=self.steps,
            robot_mean_action=self.robot_mean_action, backup=self._backup))
        self._swarm = numba_batched.SwarmArrays(  # (passed unpacked to the driver: step_in_place(*self._swarm, ...))
            positions=self.positions, headings=self.headings, unit_headings=self.unit_headings,
            unit_forces=self.unit_forces, gains=self._gains)
        self._rules = tuple(StepRules(
            bounds=self.action_bounds, params=self.params, substeps=config.substeps, offsets=self.stencil.offsets,
            weights=self.stencil.weights, rest=self.stencil.rest, bonds=self.lattice.bonds,
            rest_lengths=self.lattice.rest_lengths, radius_limit=self._divergence_radius,
            image_bound=self._image_bound))
        self._failing_state = tuple(FailureState(
            failure_steps=self.failure_steps, masks=self._masks, events=self._events, weights=self._weights,
            member_index=self._member_index, base=self.stencil.weight if self._vanish else None,
            action_mask=self._alive if self.per_robot_gains else None))
        self._set_failure_views()

    def __getstate__(self) -> dict[str, Any]:
        return picklable_state(self, self._DERIVED)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.results_dtype = self.task.results_dtype()  # the process's shared object, not the pickled copy
        self.stencil = numba_batched.BondStencil(self.lattice)
        self._bind()

    # ------------------------------------------------------------------------------ reset
    def seed(self, seed: SeedLike) -> None:
        """Re-seed the generators (per swarm: s + b; shared: s)."""
        if self.rng_mode == "shared":
            first = swarm_seeds(seed, self.num_swarms)[0]
            self.shared_rng = seeding.np_random(first)[0]
        else:
            for b, s in enumerate(swarm_seeds(seed, self.num_swarms)):
                self.rngs[b] = seeding.np_random(s)[0]

    def reset(
        self,
        mask: np.ndarray | None = None,
        seeds: Sequence[int | None] | None = None,
        positions: np.ndarray | None = None,
        headings: np.ndarray | None = None,
        failures: Any = None,
    ) -> np.ndarray:
        """Start new episodes in the swarms of ``mask`` (default all); returns their indices.

        ``seeds`` (one per swarm, None keeps that swarm's generator) re-seed before drawing.
        ``positions`` (N, 2) or (B, N, 2) and ``headings`` (N,) or (B, N) set exact states, as the
        single envs' reset options do (the random start is still drawn first, as there);
        ``failures``, one mapping robot -> step per swarm (a sequence of B, None entries drawing as
        usual, or a validated ``FailureSchedule``), replaces the failure draw; all are validated
        before anything is drawn or changed.
        With ``failure_fraction`` > 0, each swarm without a given schedule then draws
        round(fraction x N) distinct robots (``Generator.choice``), after the initial state.
        """
        physics, lattice, n = self.config.physics, self.lattice, self.config.n_robots
        exact_positions = checked_option(positions, "positions", (n, 2), self.num_swarms)
        exact_headings = checked_option(headings, "headings", (n,), self.num_swarms)
        exact_failures = checked_failures(failures, n, self.num_swarms)
        index = np.arange(self.num_swarms) if mask is None else np.flatnonzero(mask)
        if seeds is not None:
            if self.rng_mode == "shared":
                if seeds[0] is not None:
                    self.shared_rng = seeding.np_random(seeds[0])[0]
            else:
                for b in index.tolist():
                    if seeds[b] is not None:
                        self.rngs[b] = seeding.np_random(seeds[b])[0]
        if self.rng_mode == "shared":
            drawn = dynamics.initial_state(lattice, physics, self.shared_rng, len(index))
            new_positions, new_headings = drawn.positions, drawn.headings
        else:
            new_positions = np.empty((len(index), n, 2))
            new_headings = np.empty((len(index), n))
            for row, b in enumerate(index.tolist()):
                drawn = dynamics.initial_state(lattice, physics, self.rngs[b], 1)
                new_positions[row], new_headings[row] = drawn.positions[0], drawn.headings[0]
        if exact_positions is not None:
            new_positions = exact_positions[index]
        if exact_headings is not None:
            new_headings = exact_headings[index]
        schedules = self._failure_schedules(index, exact_failures)  # the last draw of a reset
        state = dynamics.make_state(new_positions, new_headings, lattice)
        self.positions[index] = state.positions
        self.headings[index] = state.headings
        self.unit_forces[index] = state.unit_forces
        chosen = np.zeros(self.num_swarms, dtype=bool)
        chosen[index] = True
        numba_batched.unit_headings_into(self.headings, chosen, self.unit_headings)
        self.stiffness[index] = 1.0
        self.steps[index] = 0
        self.has_state[index] = True
        self.ended[index] = False
        self._unready = int(np.count_nonzero(~self.has_state | self.ended))
        self.failure_steps[index] = schedules
        self._masks[:, index] = True
        self._events[:, index] = 0
        self._events[NEXT, index] = schedules.min(axis=1)
        self._events[COUNT, index] = n
        self._events[MEMBERS, index] = n
        self._events[BONDS, index] = self._member_index.shape[1] - n
        self.failed_in_last_step = int(self._events[NEWLY].sum())  # the swarms not reset keep theirs
        self._member_index[index] = self._all_members
        if self._vanish:
            self._weights[index] = self.stencil.weight
        self._failing = bool((self.failure_steps <= self.config.max_cycles).any())
        self._set_failure_views()
        self.task.reset_memory(self.view, index)
        return index

    def _failure_schedules(self, index: np.ndarray, exact: FailureSchedule | None) -> np.ndarray:
        """(len(index), N) failure steps of the swarms being reset: given, drawn, or none (NEVER)."""
        config, n = self.config, self.config.n_robots
        schedules = np.full((len(index), n), NEVER, dtype=np.int64)
        count = config.n_failing
        for row, b in enumerate(index):
            given = None if exact is None else exact.steps[b]
            if given is not None:
                schedules[row] = given
            elif count > 0:
                rng = self.shared_rng if self.rng_mode == "shared" else self.rngs[b]
                schedules[row, rng.choice(n, size=count, replace=False)] = config.failure_step
        return schedules

    # ------------------------------------------------------------------------ failures
    @property
    def alive(self) -> np.ndarray:
        """(B, N) bool, a read-only view (it changes as the swarms step): robots not failed (failure
        step after the current step count)."""
        return readonly(self._alive)

    @property
    def newly_failed(self) -> np.ndarray:
        """(B,) int64 view: robots that failed in the last step (0 without failures)."""
        return self._events[NEWLY]

    def _set_failure_views(self) -> None:
        """``moving_mask``, ``present_mask`` and the kernels' failure state: None while no failure is due."""
        failing = self._failing
        #: (B, N) bool, the robots that took part in the last step (or since the reset); None: no failures.
        self.moving_mask = self._moving if failing else None
        #: (B, N) bool, the robots in the bond graph (``vanish``: the moving ones); None: all of them.
        self.present_mask = self._present if failing and self._vanish else None
        #: The moving robots as members (``_kernels._member_count``): (index (B, N), count (B,)) int64,
        #: or (None, None) without failures.
        self.moving_members: tuple[np.ndarray, np.ndarray] | tuple[None, None] = self._robots if failing else (None, None)
        #: The kernels' failure state (``kernels.FailureState`` as a plain tuple), or None: none due.
        self._failures: tuple[Any, ...] | None = self._failing_state if failing else None
        config = self.config
        #: What the task reads of the swarms (``tasks.base.StepView``): the engine's arrays, in place.
        self.view = StepView(
            positions=readonly(self.positions), headings=readonly(self.headings),
            unit_headings=readonly(self.unit_headings), unit_forces=readonly(self.unit_forces),
            stiffness=readonly(self.stiffness), mean_action=readonly(self.robot_mean_action),
            steps=readonly(self.steps), moving=None if self.moving_mask is None else readonly(self.moving_mask),
            present=None if self.present_mask is None else readonly(self.present_mask),
            members=self.moving_members, lattice=self.lattice, preset=config.reward_preset,
            weights=tuple(self.reward_weights), max_cycles=config.max_cycles, noise_scale=self.noise_scale,
            image_channels=config.image_channels, ended=self.ended,
            memory=RewardMemory(force=self.previous_force, robot_force=self.previous_robot_force),
        )

    # ------------------------------------------------------------------------------- step
    def check_can_step(self, active: np.ndarray | None = None) -> None:
        """Raise ``ResetNeeded`` if a swarm of ``active`` (default all) has no state or has ended."""
        if self._unready == 0:
            return
        has_state = self.has_state if active is None else self.has_state[active]
        if not has_state.all():
            raise ResetNeeded(NOT_RESET)
        if (self.ended if active is None else self.ended[active]).any():
            raise ResetNeeded(ENDED)

    def step(
        self,
        actions: np.ndarray,
        active: np.ndarray | None = None,
        want_local_reward: bool = False,
        want_images: bool = False,
        out: np.ndarray | None = None,
    ) -> StepOutcome:
        """One control step of the swarms in ``active`` (default all) with normalised actions.

        ``actions``: (B, 3) for one set of gains per swarm, (B, N, 3) per robot; non-finite values
        raise ``ValueError`` before anything changes; finite ones are clipped into [0, 1]. The
        engine applies them and steps the core; the task (``config.task``) then fills the rewards
        and the episode flags. Returns a :class:`StepOutcome` over all B swarms, its arrays new
        except ``results`` when ``out`` (a (B,) array of ``results_dtype``) is given to be filled.
        """
        config = self.config
        if active is None:
            active = self._everyone
        if self._unready:
            self.check_can_step(active)
        if not (isinstance(actions, np.ndarray) and actions.dtype.kind in NUMERIC_KINDS):
            actions = numeric_array(actions, "actions")  # bool, complex, strings, objects: refused, not cast
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        if actions.shape != self.action_shape:
            raise shape_error("actions", self.action_shape, actions.shape)
        gains, lattice = self._gains, self.lattice
        results = np.empty(self.num_swarms, dtype=self.results_dtype) if out is None else out
        kernel_images = np.zeros(self._image_shape, dtype=np.float32) if want_images and self._image_in_step else None
        # One path for every configuration: prepare (actions, last finite state, failed robots leave),
        # the core's driver, finish (divergence, summary, failures due); in one compiled call when
        # the serial driver runs and there is no noise to draw between the phases.
        failures = self._failures
        if self._fused:
            bad, newly = kernels.advance_serial(actions.reshape(gains.shape), active, results, kernel_images,
                                                self._arrays, self._rules, failures)
            if bad >= 0:
                raise self._non_finite_action(actions, bad)
        else:
            bad = kernels.prepare(actions.reshape(gains.shape), active, results, self._arrays, self._rules, failures)
            if bad >= 0:
                raise self._non_finite_action(actions, bad)
            noise = self._step_noise(active)  # drawn only once the actions are accepted
            numba_batched.step_in_place(
                *self._swarm, *noise, self.params, config.substeps, lattice, self.stencil, active,
                self.parallel_threshold, self.moving_mask, None if failures is None or not self._vanish else self._weights,
            )
            newly = kernels.finish(active, results, kernel_images, self._arrays, self._rules, failures)
        if failures is not None:
            self.failed_in_last_step = newly
        self._unready += self.task.finish_step(results, active, self.view)
        local = self.task.local_rewards(self.view, active) if want_local_reward else None
        if local is not None and failures is not None:
            local[~self._moving] = 0.0  # failed robots are left out of the reward
        images = None
        if kernel_images is not None:
            images = kernel_images.reshape(self._image_shape[0], self._image_shape[1], lattice.side, lattice.side)
        elif want_images:
            images = self.task.centralised_images(self.view)
        return StepOutcome(results, local, images)

    def _non_finite_action(self, actions: np.ndarray, bad: int) -> ValueError:
        b, g, _ = np.unravel_index(bad, self._gains.shape)
        row = actions.reshape(self._gains.shape)[b, g]
        if self.action_names is not None:
            owner = self.action_names[g]
        else:
            owner = f"swarm {b}" + (f", robot {g}" if self.per_robot_gains else "")
        return not_finite_error(owner, row)

    def _step_noise(self, active: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The step's noise draws, a ``StepNoise`` (sensing angles, heading eps) or (None, None)."""
        config, batch, n = self.config.physics, self.num_swarms, self.config.n_robots
        if self._noise_free:
            return None, None
        if self.rng_mode == "shared":
            return dynamics.draw_step_noise(config, self.shared_rng, batch, n)
        if batch == 1:
            return dynamics.draw_step_noise(config, self.rngs[0], 1, n) if active[0] else (None, None)
        shape = (config.substeps, batch, n)
        angles = np.zeros(shape) if config.sensing_noise > 0.0 else None
        eps = np.zeros(shape) if config.heading_noise > 0.0 else None
        for b in np.flatnonzero(active):
            a, e = dynamics.draw_step_noise(config, self.rngs[b], 1, n)
            if angles is not None and a is not None:  # both present exactly when sensing noise is on
                angles[:, b] = a[:, 0]
            if eps is not None and e is not None:
                eps[:, b] = e[:, 0]
        return dynamics.StepNoise(sensing_angles=angles, heading_eps=eps)

    # ------------------------------------------------------------------------ observations
    def summary(self, index: np.ndarray | None = None) -> np.ndarray:
        """(B, 5) or (len(index), 5): ``_kernels.swarm_summary`` at the gains applied last."""
        if index is None:
            return _kernels.swarm_summary(self.positions, self.headings, self.unit_forces, self.stiffness,
                                          self.lattice.bonds, self.lattice.rest_lengths)
        return _kernels.swarm_summary(self.positions[index], self.headings[index], self.unit_forces[index],
                                      self.stiffness[index], self.lattice.bonds, self.lattice.rest_lengths)

    def centralised_images(self) -> np.ndarray:
        """(B, C, side, side) float32, the task's centralised image of every swarm."""
        return self.task.centralised_images(self.view)

    def local_observations(self, index: np.ndarray | None = None) -> np.ndarray:
        """(B, N, obs) float32, the task's per-robot observations; draws each swarm's sensing noise
        from its own generator.

        ``index``: the swarms whose generators draw (the others' observations are computed but
        meaningless); default all.
        """
        batch, n = self.num_swarms, self.config.n_robots
        angles = None
        if self.noise_scale > 0.0:
            if self.rng_mode == "shared":
                angles = self.shared_rng.uniform(-np.pi, np.pi, size=(batch, n))
            elif batch == 1 and index is None:
                angles = self.rngs[0].uniform(-np.pi, np.pi, size=(1, n))
            else:
                angles = np.zeros((batch, n))
                for b in range(batch) if index is None else index:
                    angles[b] = self.rngs[b].uniform(-np.pi, np.pi, size=(1, n))[0]
        return self.task.local_observations(self.view, angles)

    # ------------------------------------------------------------------------------ infos
    def info_columns(self, results: np.ndarray) -> dict[str, np.ndarray]:
        """A step's infos as (B,) arrays keyed by ``task.info_keys()`` (views of ``results``)."""
        columns = {name: results[name] for name in self.task.float_fields()}
        columns["step"] = self.steps.copy()
        for name in ("n_clipped_actions", "diverged", "too_few_active"):
            columns[name] = results[name]
        return columns

    def reset_info_columns(self) -> dict[str, np.ndarray]:
        """The infos of swarms just reset as (B,) arrays, the same keys as a step's: the current
        state's summary at the gains applied last (unit after a reset), the step count, and neutral
        values for what only a step has (rewards, actions, gains and clipped count 0, not diverged)."""
        batch = self.num_swarms
        columns: dict[str, np.ndarray] = {name: np.zeros(batch) for name in self.task.float_fields()}
        summary = self.summary()
        for c, name in enumerate(_kernels.SUMMARY_COLUMNS):
            columns[name] = summary[:, c]
        columns["step"] = self.steps.copy()
        columns["n_clipped_actions"] = np.zeros(batch, dtype=np.int64)
        columns["diverged"] = np.zeros(batch, dtype=np.bool_)
        columns["too_few_active"] = np.zeros(batch, dtype=np.bool_)
        return columns


__all__ = ["RNG_MODES", "BatchedSwarms", "StepOutcome", "checked_option", "swarm_seeds"]
