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

The engine's part of a step (action check and clip, driver, divergence, keep-last-finite, step
count, gains applied, summary) is one compiled call for small noise-free batches
(:func:`_advance_serial`) and the task's (rewards, episode flags) one more, so a B = 1 env pays a
few kernel calls per step, not dozens of numpy calls.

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

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from numba import njit

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import _kernels, dynamics
from swarm_marl.core.backends import numba_batched
from swarm_marl.core.lattice import Lattice, build_lattice
from swarm_marl.core.observations import ZSCORE_EPSILON, image_bound, sensing_noise_scale
from swarm_marl.engine.validation import (
    NUMERIC_KINDS,
    check_memory,
    checked_failures,
    checked_option,
    not_finite_error,
    numeric_array,
    readonly,
)
from swarm_marl.tasks import Task
from swarm_marl.tasks.base import RewardMemory, StepView

RNG_MODES = ("per_swarm", "shared")
SeedLike = int | Sequence[int | None] | None

#: The failure step of a robot that does not fail.
NEVER = np.iinfo(np.int64).max
_NEVER = NEVER  # (a global the kernels read as a constant)

NOT_RESET = "Cannot call step() before calling reset()"
ENDED = "The episode has ended (terminated or truncated); call reset() before step()"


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


# ------------------------------------------------------------------------------ compiled rules
@njit(**_kernels._JIT)
def _prepare_step(actions, bounds, active, positions, headings, unit_headings, unit_forces, gains, results,
                  robot_mean_action, backup, moving):
    """Check and clip actions (B, G, 3) into gains; save the active swarms' state for keep-last-finite.

    Returns the flat index of the first non-finite action component (nothing is then meaningful,
    and no state has changed) or -1. Fills gains = clip(a) x bounds; per swarm, the results'
    ``n_clipped_actions``, ``mean_action_*`` (the mean clipped action over G) and ``mean_gain_*``
    (the gains it maps to); each robot's mean over its 3 components into ``robot_mean_action``
    (B, G); and ``backup`` (B, N, 7) = (x, y, theta, cos theta, sin theta, f_x, f_y) of the active
    swarms. Sums run from 0.0 in index order, as numpy's sums over these axes do, so the means are
    bitwise those of ``clipped.mean(axis=...)``; with G = 1 the mean is the clipped action itself.
    ``moving``: None, or (B, N) bool with per-robot gains: a failed robot's action is ignored (not
    checked, clipped, counted or averaged; it keeps the gains it applied last); the means run over the others.
    """
    batch, count = actions.shape[0], actions.shape[1]
    sums = np.empty(3)
    means = np.empty(3)
    for b in range(batch):
        clipped = 0
        sums[:] = 0.0
        taking_part = count
        for g in range(count):
            if moving is not None and not moving[b, g]:  # (None: compiled away)
                taking_part -= 1  # its gains stay those it applied last (its k still weighs its force in F)
                robot_mean_action[b, g] = 0.0
                continue
            robot_sum = 0.0
            for c in range(3):
                value = actions[b, g, c]
                if not math.isfinite(value):
                    return (b * count + g) * 3 + c
                if value < 0.0:
                    value = 0.0
                    clipped += 1
                elif value > 1.0:
                    value = 1.0
                    clipped += 1
                gains[b, g, c] = value * bounds[c]
                robot_sum += value
                sums[c] += value
                if count == 1:
                    means[c] = value
            robot_mean_action[b, g] = robot_sum / 3.0
        if count > 1:
            for c in range(3):
                means[c] = sums[c] / taking_part if taking_part > 0 else 0.0
        row = results[b]
        row["n_clipped_actions"] = clipped
        row["mean_action_k"] = means[0]
        row["mean_action_beta"] = means[1]
        row["mean_action_alpha"] = means[2]
        row["mean_gain_k"] = means[0] * bounds[0]
        row["mean_gain_beta"] = means[1] * bounds[1]
        row["mean_gain_alpha"] = means[2] * bounds[2]
    n = headings.shape[1]
    for b in range(batch):
        if active[b]:
            for i in range(n):
                backup[b, i, 0] = positions[b, i, 0]
                backup[b, i, 1] = positions[b, i, 1]
                backup[b, i, 2] = headings[b, i]
                backup[b, i, 3] = unit_headings[b, i, 0]
                backup[b, i, 4] = unit_headings[b, i, 1]
                backup[b, i, 5] = unit_forces[b, i, 0]
                backup[b, i, 6] = unit_forces[b, i, 1]
    return -1


@njit(**_kernels._JIT)
def _finish_step(active, positions, headings, unit_headings, unit_forces, backup, gains, stiffness, steps, bonds,
                 rest_lengths, radius_limit, results, images, bound, robots, present, present_bonds):
    """The engine's rules after the driver has stepped the active swarms.

    Per active swarm: divergence (``_kernels._divergence_of``) into the results' ``diverged``; a
    non-finite state is replaced by ``backup`` (the last finite one); the step count and the gains
    applied (stiffness k) advance. Per swarm: the summary metrics (``_kernels.SUMMARY_COLUMNS``) at
    the k applied last. ``diverged`` is False for inactive swarms; their other fields are computed
    but meaningless to callers. The task's rewards and episode flags follow (``Task.finish_step``).
    ``images``: None, or a zeroed (B, C, side**2) float32 array that receives every swarm's core
    image (``_kernels.centralised_image``, clipped to +-``bound``), for tasks that observe it.
    Failed robots (None: there are none): ``robots``, the robots that took part in the step as
    members (``_kernels._member_count``: their indices and counts; psi and the image are over
    them); ``present``, the members of the bond graph (F, R_g and divergence are over them), and
    ``present_bonds``, the bonds between them (strain): with vanishing, the moving robots; with
    freezing, None: all.
    """
    batch, n = headings.shape
    values = np.empty(n)
    for b in range(batch):
        diverged = False
        if active[b]:
            diverged, finite = _kernels._divergence_of(positions, headings, b, radius_limit, present)
            if not finite:
                for i in range(n):
                    positions[b, i, 0] = backup[b, i, 0]
                    positions[b, i, 1] = backup[b, i, 1]
                    headings[b, i] = backup[b, i, 2]
                    unit_headings[b, i, 0] = backup[b, i, 3]
                    unit_headings[b, i, 1] = backup[b, i, 4]
                    unit_forces[b, i, 0] = backup[b, i, 5]
                    unit_forces[b, i, 1] = backup[b, i, 6]
            steps[b] += 1
            for g in range(stiffness.shape[1]):
                stiffness[b, g] = gains[b, g, 0]
        row = results[b]
        row["diverged"] = diverged
        row["too_few_active"] = False  # (with failed robots, _after_failures follows)
        # A metric that overflowed (a state near the float limit) is reported as METRIC_BOUND, as in
        # the core's summary, so infos and the rewards built from these fields stay finite.
        row["polarisation"] = _kernels._finite_metric(_kernels._polarisation_of_unit(unit_headings, b, robots))
        force, force_unit = _kernels._mean_forces_of(unit_forces, stiffness, b, present)
        row["mean_force"] = _kernels._finite_metric(force)
        row["mean_force_unit"] = _kernels._finite_metric(force_unit)
        row["mean_abs_strain"] = _kernels._finite_metric(
            _kernels._mean_abs_strain_of(positions, bonds, rest_lengths, b, present_bonds))
        row["radius_of_gyration"] = _kernels._finite_metric(_kernels._radius_of_gyration_of(positions, b, present))
        if images is not None:
            _kernels._image_into(images, b, positions, headings, ZSCORE_EPSILON, bound, values, robots)


@njit(**_kernels._JIT)
def _advance_serial(actions, bounds, active, positions, headings, unit_headings, unit_forces, gains, results,
                    robot_mean_action, backup, params, substeps, offsets, weight, rest, stiffness, steps, bonds,
                    rest_lengths, radius_limit, images, bound):
    """:func:`_prepare_step`, the serial batched driver and :func:`_finish_step` in one call (no noise).

    For the small, noise-free batches where calling the three from Python costs more than their work
    (one swarm of 100 robots: a few microseconds each). Returns the bad action index or -1.
    """
    bad = _prepare_step(actions, bounds, active, positions, headings, unit_headings, unit_forces, gains, results,
                        robot_mean_action, backup, None)
    if bad >= 0:
        return bad
    numba_batched.step_swarms_serial(active, positions, headings, unit_headings, unit_forces, gains, None, None,
                                     params, substeps, offsets, weight, rest, None)
    _finish_step(active, positions, headings, unit_headings, unit_forces, backup, gains, stiffness, steps, bonds,
                 rest_lengths, radius_limit, results, images, bound, None, None, None)
    return -1


@njit(**_kernels._JIT)
def _advance_serial_failing(actions, bounds, active, positions, headings, unit_headings, unit_forces, gains, results,
                            robot_mean_action, backup, param_array, substeps, offsets, rest, stiffness, steps, bonds,
                            rest_lengths, radius_limit, images, bound, failure_steps, masks, events, weights,
                            member_index, base, action_mask):
    """:func:`_advance_serial` for swarms with failed robots (a separate kernel: the failure-free one
    keeps its arguments and cost); the failure state is :meth:`BatchedSwarms._set_failure_views`'s.

    At B = 1 calling a kernel costs about as much as its work, and every argument adds to it (a
    tuple most), so the failure state comes in few arrays: ``param_array`` is ``params`` as a
    float64 array, ``events`` also holds the members' counts, ``member_index`` (B, N + E) the
    member robots' then bonds' indices; ``base`` (the stencil's bond weights) is None with freezing,
    which compiles the vanishing steps away. ``action_mask``: the ``alive`` mask with per-robot gains
    (failed robots' actions are ignored), else None. Returns (the bad action index or -1, the
    robots that failed in the step)."""
    n = headings.shape[1]
    params = (param_array[0], param_array[1], param_array[2], param_array[3], param_array[4], param_array[5],
              param_array[6])
    moving = masks[MOVING]
    robots = (member_index[:, :n], events[MEMBERS])
    present = _kernels.members_if(base, member_index[:, :n], events[MEMBERS])  # None with freezing
    present_bonds = _kernels.members_if(base, member_index[:, n:], events[BONDS])
    bad = _prepare_step(actions, bounds, active, positions, headings, unit_headings, unit_forces, gains, results,
                        robot_mean_action, backup, action_mask)
    if bad >= 0:
        return bad, 0
    _apply_failures(active, masks, events, weights, base, offsets, rest, positions, unit_forces, backup, robots,
                    present_bonds, bonds)
    numba_batched.step_swarms_serial(active, positions, headings, unit_headings, unit_forces, gains, None, None,
                                     params, substeps, offsets, weights, rest, moving)
    _finish_step(active, positions, headings, unit_headings, unit_forces, backup, gains, stiffness, steps, bonds,
                 rest_lengths, radius_limit, results, images, bound, robots, present, present_bonds)
    return -1, _after_failures(results, active, failure_steps, steps, masks, events)


# The failure state of B swarms (BatchedSwarms._set_failure_views), kept event-driven so that a
# step without a failure due costs O(1) per swarm: masks (3, B, N) bool and events (6, B) int64.
MOVING, PRESENT, ALIVE = 0, 1, 2
"""masks rows: robots that take part in the coming (or the last) step; robots in the bond graph
(vanish: the moving ones; freeze: all); robots not failed (failure step > step count)."""
NEXT, PENDING, COUNT, NEWLY, MEMBERS, BONDS = 0, 1, 2, 3, 4, 5
"""events rows: the next step in which robots fail; 1 when ``alive`` changed since the last step's
physics; the number of robots alive; the number that failed in the last step; the number of robots
that take part in the coming step and (vanishing) of bonds between them (``member_index``'s counts)."""


@njit(**_kernels._JIT)
def _apply_failures(active, masks, events, weights, base, offsets, rest, positions, unit_forces, backup, robots,
                    present_bonds, bonds):
    """Before a step's physics: the robots that failed in the previous step leave it.

    They stop moving (``moving`` := ``alive``, and ``robots`` = (index, count) lists the others in
    increasing order, then the failed ones); with vanishing (``present_bonds`` = (index, count), not None) their bonds are
    cut in ``weights[b]`` (``present`` = ``moving``), the bonds left are listed in
    ``present_bonds`` and swarm b's forces recomputed, so no one feels them; frozen robots stay
    bonded (``present`` stays all True: F, strain and R_g keep them).
    """
    n = masks.shape[2]
    for b in range(masks.shape[1]):
        if not active[b] or events[PENDING, b] == 0:
            continue
        events[PENDING, b] = 0
        count = 0
        for i in range(n):
            alive = masks[ALIVE, b, i]
            masks[MOVING, b, i] = alive
            if alive:
                robots[0][b, count] = i
                count += 1
        robots[1][b] = count
        for i in range(n):  # then the failed ones (whose image cells are cleared)
            if not masks[ALIVE, b, i]:
                robots[0][b, count] = i
                count += 1
        if present_bonds is not None:  # vanish (None: compiled away)
            count = 0
            for e in range(bonds.shape[0]):
                if masks[ALIVE, b, bonds[e, 0]] and masks[ALIVE, b, bonds[e, 1]]:
                    present_bonds[0][b, count] = e
                    count += 1
            present_bonds[1][b] = count
            for i in range(n):
                masks[PRESENT, b, i] = masks[MOVING, b, i]
            numba_batched.cut_bonds_into(b, base, offsets, masks[PRESENT], weights)
            numba_batched.refresh_forces(b, positions, unit_forces, offsets, weights[b], rest)
            for i in range(n):  # the last finite state, as the robots are now bonded
                backup[b, i, 5] = unit_forces[b, i, 0]
                backup[b, i, 6] = unit_forces[b, i, 1]


@njit(**_kernels._JIT)
def _after_failures(results, active, failure_steps, steps, masks, events):
    """After a step: the robots whose failure step it was are no longer ``alive``; ``too_few_active``
    when fewer than 2 robots are left alive (the task's episode rule then terminates). Returns how
    many robots failed in the step, over all swarms."""
    n = failure_steps.shape[1]
    total = 0
    for b in range(failure_steps.shape[0]):
        events[NEWLY, b] = 0
        if active[b] and steps[b] == events[NEXT, b]:
            count = 0
            upcoming = _NEVER
            for i in range(n):
                step = failure_steps[b, i]
                if step == steps[b]:
                    masks[ALIVE, b, i] = False
                    events[NEWLY, b] += 1
                elif step > steps[b]:
                    count += 1
                    upcoming = min(upcoming, step)
            events[COUNT, b] = count
            events[NEXT, b] = upcoming
            events[PENDING, b] = 1
            total += events[NEWLY, b]
        results[b]["too_few_active"] = active[b] and events[COUNT, b] < 2
    return total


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
        self.params = dynamics.step_params(physics)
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
        self._masks = np.ones((3, b, n), dtype=bool)  # moving, present, alive (see MOVING ...)
        self._moving, self._present, self._alive = self._masks
        self._events = np.zeros((6, b), dtype=np.int64)  # see NEXT ... BONDS
        #: Robots that failed in the last step, over all swarms (``newly_failed.sum()`` as a Python int,
        #: so that a check per step costs no array operation).
        self.failed_in_last_step = 0
        # The robots (and, with vanishing, the bonds) that take part, as members (``_kernels._member_count``:
        # indices, with counts in events): the metrics visit only them, so a failed swarm's step costs
        # less than an intact one's. Columns: N robots (members, then the failed), then E bonds (vanish).
        self._all_members = np.concatenate([np.arange(n), np.arange(len(self.lattice.bonds) if self._vanish else 0)])
        self._member_index = np.tile(self._all_members, (b, 1))
        self._robots = (self._member_index[:, :n], self._events[MEMBERS])
        self._present_bonds = (self._member_index[:, n:], self._events[BONDS]) if self._vanish else None
        self._param_array = np.array(self.params, dtype=np.float64)
        # Vanishing cuts bonds per swarm; freezing keeps the shared weights (a writable copy: one kernel types both).
        self._weights = np.repeat(self.stencil.weights, b if self._vanish else 1, axis=0)
        self._set_failure_views()

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.results_dtype = self.task.results_dtype()  # the process's shared object, not the pickled copy
        self._set_failure_views()  # the view's read-only arrays are views of the engine's, made again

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
        usual), replaces the failure draw; all are validated before anything is drawn or changed.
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

    def _failure_schedules(self, index: np.ndarray, exact: list[np.ndarray | None] | None) -> np.ndarray:
        """(len(index), N) failure steps of the swarms being reset: given, drawn, or none (NEVER)."""
        config, n = self.config, self.config.n_robots
        schedules = np.full((len(index), n), NEVER, dtype=np.int64)
        count = config.n_failing
        for row, b in enumerate(index):
            given = None if exact is None else exact[b]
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
        self._failures: tuple[Any, ...] | None = (
            (self.failure_steps, self._masks, self._events, self._weights, self._member_index,
             self.stencil.weight if self._vanish else None, self._alive if self.per_robot_gains else None)
            if failing else None)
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
            raise ValueError(f"actions must have shape {self.action_shape}, got {actions.shape}")
        gains, lattice = self._gains, self.lattice
        results = np.empty(self.num_swarms, dtype=self.results_dtype) if out is None else out
        kernel_images = np.zeros(self._image_shape, dtype=np.float32) if want_images and self._image_in_step else None
        failures = self._failures
        if self._fused and failures is None:
            bad = _advance_serial(
                actions.reshape(gains.shape), self.action_bounds, active, self.positions, self.headings,
                self.unit_headings, self.unit_forces, gains, results, self.robot_mean_action, self._backup,
                self.params, config.substeps, self.stencil.offsets, self.stencil.weights, self.stencil.rest,
                self.stiffness, self.steps, lattice.bonds, lattice.rest_lengths, self._divergence_radius,
                kernel_images, self._image_bound,
            )
            if bad >= 0:
                raise self._non_finite_action(actions, bad)
        elif self._fused and failures is not None:
            bad, newly = _advance_serial_failing(
                actions.reshape(gains.shape), self.action_bounds, active, self.positions, self.headings,
                self.unit_headings, self.unit_forces, gains, results, self.robot_mean_action, self._backup,
                self._param_array, config.substeps, self.stencil.offsets, self.stencil.rest, self.stiffness,
                self.steps, lattice.bonds, lattice.rest_lengths, self._divergence_radius, kernel_images,
                self._image_bound, *failures,
            )
            if bad >= 0:
                raise self._non_finite_action(actions, bad)
            self.failed_in_last_step = newly
        else:
            moving = robots = present = present_bonds = None
            action_mask = self._alive if failures is not None and self.per_robot_gains else None
            bad = _prepare_step(actions.reshape(gains.shape), self.action_bounds, active, self.positions,
                                self.headings, self.unit_headings, self.unit_forces, gains, results,
                                self.robot_mean_action, self._backup, action_mask)
            if bad >= 0:
                raise self._non_finite_action(actions, bad)
            if failures is not None:
                _apply_failures(active, self._masks, self._events, self._weights, self.stencil.weight,
                                self.stencil.offsets, self.stencil.rest, self.positions, self.unit_forces,
                                self._backup, self._robots, self._present_bonds, lattice.bonds)
                moving, robots, present_bonds = self._moving, self._robots, self._present_bonds
                present = robots if self._vanish else None
            angles, eps = self._step_noise(active)  # drawn only once the actions are accepted
            numba_batched.step_in_place(
                self.positions, self.headings, self.unit_headings, self.unit_forces, gains, angles, eps,
                self.params, config.substeps, lattice, self.stencil, active, self.parallel_threshold,
                moving, None if failures is None or not self._vanish else self._weights,
            )
            _finish_step(active, self.positions, self.headings, self.unit_headings, self.unit_forces, self._backup,
                         gains, self.stiffness, self.steps, lattice.bonds, lattice.rest_lengths,
                         self._divergence_radius, results, kernel_images, self._image_bound, robots, present,
                         present_bonds)
            if failures is not None:
                self.failed_in_last_step = _after_failures(results, active, self.failure_steps, self.steps,
                                                           self._masks, self._events)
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
        return angles, eps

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
