"""The engine's compiled rules: one step of B swarms, in three phases, with failed robots as masks.

A step is, for every configuration, the same three phases (:class:`swarm_marl.engine.BatchedSwarms`
runs them):

1. :func:`prepare`: check and clip the actions into gains, keep the last finite state, and let the
   robots that failed in the previous step leave (they stop moving; with "vanish" their bonds are
   cut);
2. the core's in-place driver (``core.backends.numba_batched``), the failed robots held still;
3. :func:`finish`: divergence, keep-last-finite, the step count, the gains applied, the summary
   metrics over the robots that take part, the image when asked, and the robots whose failure
   step it was.

:func:`advance_serial` is the three in one compiled call, for the small noise-free batches where
calling them from Python costs more than their work (one swarm of 100 robots: a few
microseconds each). Without failures the failure state is None, and numba compiles every failure
branch away: the failure-free step costs what it did before robot failures existed.

Arguments are named groups (the NamedTuples below). A kernel called from Python receives each as a
plain tuple (``tuple(group)``, built once: the arrays are stepped in place) and names it again on
its first line: numba's dispatcher types a plain tuple in C (a few tenths of a microsecond more
than the arrays one by one), but a NamedTuple through Python, about 1.5 us more per argument
(``docs/architecture.md``). The thin wrappers are inlined, so the named phases add no calls.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from swarm_marl.core import _kernels
from swarm_marl.core.backends import numba_batched
from swarm_marl.core.observations import ZSCORE_EPSILON

_JIT = _kernels._JIT

#: The failure step of a robot that does not fail.
NEVER = np.iinfo(np.int64).max
_NEVER = NEVER  # (a global the kernels read as a constant)

# The failure state of B swarms, kept event-driven so that a step without a failure due costs O(1)
# per swarm: masks (3, B, N) bool and events (6, B) int64.
MOVING, PRESENT, ALIVE = 0, 1, 2
"""masks rows: robots that take part in the coming (or the last) step; robots in the bond graph
(vanish: the moving ones; freeze: all); robots not failed (failure step > step count)."""
NEXT, PENDING, COUNT, NEWLY, MEMBERS, BONDS = 0, 1, 2, 3, 4, 5
"""events rows: the next step in which robots fail; 1 when ``alive`` changed since the last step's
physics; the number of robots alive; the number that failed in the last step; the number of robots
that take part in the coming step and (vanishing) of bonds between them (``member_index``'s counts)."""


class EngineArrays(NamedTuple):
    """The arrays a step changes in place (B swarms of N robots, G gain sets: 1 or N)."""

    positions: np.ndarray
    """(B, N, 2) float64."""
    headings: np.ndarray
    """(B, N) float64."""
    unit_headings: np.ndarray
    """(B, N, 2) float64: cos and sin of the headings (the driver's cache)."""
    unit_forces: np.ndarray
    """(B, N, 2) float64: spring forces at unit stiffness."""
    gains: np.ndarray
    """(B, G, 3) float64: the gains of the step (clipped action x bounds)."""
    stiffness: np.ndarray
    """(B, G) float64: the k applied last."""
    steps: np.ndarray
    """(B,) int64: steps taken in the episode."""
    robot_mean_action: np.ndarray
    """(B, G) float64: each gain set's mean clipped action of the step."""
    backup: np.ndarray
    """(B, N, 7) float64: the last finite (x, y, theta, cos, sin, f_x, f_y) of each robot."""


class StepRules(NamedTuple):
    """What a step reads and never changes."""

    bounds: np.ndarray
    """(3,) float64: the gains an action of 1 reaches (k, beta, alpha)."""
    params: tuple
    """``core.dynamics.step_params`` as a plain tuple (the driver names it: ``StepParams(*params)``)."""
    substeps: int
    offsets: np.ndarray
    """(Q,) int64: the bond stencil's index offsets (``numba_batched.BondStencil``)."""
    weights: np.ndarray
    """(1, Q, N) float64: the intact lattice's bond weights, shared by every swarm."""
    rest: np.ndarray
    """(Q, N) float64: the stencil's rest lengths."""
    bonds: np.ndarray
    """(E, 2) int64: the lattice's bonds (i < j)."""
    rest_lengths: np.ndarray
    """(E,) float64."""
    radius_limit: float
    """A swarm whose radius of gyration exceeds it has diverged."""
    image_bound: float
    """The bound of the centralised image's z-scores."""


class FailureState(NamedTuple):
    """Robot failures of B swarms (the engine passes None instead while no failure is due)."""

    failure_steps: np.ndarray
    """(B, N) int64: each robot's failure step (``NEVER``: none)."""
    masks: np.ndarray
    """(3, B, N) bool, rows ``MOVING``, ``PRESENT``, ``ALIVE``."""
    events: np.ndarray
    """(6, B) int64, rows ``NEXT`` ... ``BONDS``."""
    weights: np.ndarray
    """(B, Q, N) float64 with vanishing (each swarm's bonds, the failed robots' cut), else (1, Q, N)."""
    member_index: np.ndarray
    """(B, N + E) int64: the member robots' indices, then the failed ones', then (vanish) the bonds'."""
    base: np.ndarray | None
    """(Q, N): the intact bond weights with vanishing; None with freezing (the vanishing steps compile away)."""
    action_mask: np.ndarray | None
    """(B, N) bool, the robots not failed, with per-robot gains (a failed robot's action is
    ignored); None with one gain set per swarm."""


# ------------------------------------------------------------------------------ phase 1: prepare
@njit(**_JIT)
def _clip_actions(actions, active, results, arrays, bounds, moving):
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
    gains, robot_mean_action = arrays.gains, arrays.robot_mean_action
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
    positions, headings, unit_headings, unit_forces, backup = (arrays.positions, arrays.headings,
                                                               arrays.unit_headings, arrays.unit_forces, arrays.backup)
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


@njit(inline="always", **_JIT)  # (a thin wrapper: inlined, no call of its own)
def _robots(failures):
    """The robots that take part as members (``_kernels._member_count``): (index (B, N), count (B,))."""
    n = failures.masks.shape[2]
    return failures.member_index[:, :n], failures.events[MEMBERS]


@njit(inline="always", **_JIT)  # (a thin wrapper: inlined, no call of its own)
def _present_bonds(failures, base):
    """With vanishing (``base`` not None), the bonds between present robots as members; else None."""
    n = failures.masks.shape[2]
    return _kernels.members_if(base, failures.member_index[:, n:], failures.events[BONDS])


@njit(**_JIT)
def _apply_failures(active, arrays, rules, failures, base):
    """Before a step's physics: the robots that failed in the previous step leave it.

    They stop moving (``moving`` := ``alive``, and the robots' members list the others in
    increasing order, then the failed ones); with vanishing (``base``, the intact bond weights, not
    None) their bonds are cut in ``failures.weights[b]`` (``present`` = ``moving``), the bonds left
    are listed as members and swarm b's forces recomputed, so no one feels them; frozen robots
    stay bonded (``present`` stays all True: F, strain and R_g keep them).
    """
    masks, events, bonds = failures.masks, failures.events, rules.bonds
    robots = _robots(failures)
    present_bonds = _present_bonds(failures, base)
    positions, unit_forces, backup = arrays.positions, arrays.unit_forces, arrays.backup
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
        if base is not None:  # vanish (None: compiled away)
            count = 0
            for e in range(bonds.shape[0]):
                if masks[ALIVE, b, bonds[e, 0]] and masks[ALIVE, b, bonds[e, 1]]:
                    present_bonds[0][b, count] = e
                    count += 1
            present_bonds[1][b] = count
            for i in range(n):
                masks[PRESENT, b, i] = masks[MOVING, b, i]
            numba_batched.cut_bonds_into(b, base, rules.offsets, masks[PRESENT], failures.weights)
            numba_batched.refresh_forces(b, positions, unit_forces, rules.offsets, failures.weights[b], rules.rest)
            for i in range(n):  # the last finite state, as the robots are now bonded
                backup[b, i, 5] = unit_forces[b, i, 0]
                backup[b, i, 6] = unit_forces[b, i, 1]


@njit(inline="always", **_JIT)  # (a thin wrapper: inlined, no call of its own)
def _action_mask(failures):
    return failures.action_mask


@njit(inline="always", **_JIT)  # (a thin wrapper: inlined, no call of its own)
def _prepare(actions, active, results, arrays, rules, failures):
    """Phase 1 (see the module docstring) over named groups; ``failures`` None or a FailureState."""
    if failures is None:
        return _clip_actions(actions, active, results, arrays, rules.bounds, None)
    bad = _clip_actions(actions, active, results, arrays, rules.bounds, _action_mask(failures))
    if bad < 0:
        _apply_failures(active, arrays, rules, failures, failures.base)
    return bad


@njit(**_JIT)
def prepare(actions, active, results, arrays, rules, failures):
    """Phase 1 from Python: ``arrays``, ``rules``, ``failures`` (or None) as plain tuples of their groups.

    Returns the flat index of the first non-finite action component (nothing changed) or -1.
    """
    if failures is None:
        return _prepare(actions, active, results, EngineArrays(*arrays), StepRules(*rules), None)
    return _prepare(actions, active, results, EngineArrays(*arrays), StepRules(*rules), FailureState(*failures))


# ------------------------------------------------------------------------------ phase 3: finish
@njit(**_JIT)
def _summarise(active, results, images, arrays, rules, robots, present, present_bonds):
    """The engine's rules after the driver has stepped the active swarms.

    Per active swarm: divergence (``_kernels._divergence_of``) into the results' ``diverged``; a
    non-finite state is replaced by ``backup`` (the last finite one); the step count and the gains
    applied (stiffness k) advance. Per swarm: the summary metrics (``_kernels.SUMMARY_COLUMNS``) at
    the k applied last. ``diverged`` is False for inactive swarms; their other fields are computed
    but meaningless to callers. The task's rewards and episode flags follow (``Task.finish_step``).
    ``images``: None, or a zeroed (B, C, side**2) float32 array that receives every swarm's core
    image (``_kernels.centralised_image``, clipped to +-``rules.image_bound``), for tasks that observe it.
    Failed robots (None: there are none): ``robots``, the robots that took part in the step as
    members (``_kernels._member_count``: their indices and counts; psi and the image are over
    them); ``present``, the members of the bond graph (F, R_g and divergence are over them), and
    ``present_bonds``, the bonds between them (strain): with vanishing, the moving robots; with
    freezing, None: all.
    """
    positions, headings, unit_headings, unit_forces = (arrays.positions, arrays.headings, arrays.unit_headings,
                                                       arrays.unit_forces)
    backup, gains, stiffness, steps = arrays.backup, arrays.gains, arrays.stiffness, arrays.steps
    batch, n = headings.shape
    values = np.empty(n)
    for b in range(batch):
        diverged = False
        if active[b]:
            diverged, finite = _kernels._divergence_of(positions, headings, b, rules.radius_limit, present)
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
            _kernels._mean_abs_strain_of(positions, rules.bonds, rules.rest_lengths, b, present_bonds))
        row["radius_of_gyration"] = _kernels._finite_metric(_kernels._radius_of_gyration_of(positions, b, present))
        if images is not None:
            _kernels._image_into(images, b, positions, headings, ZSCORE_EPSILON, rules.image_bound, values, robots)


@njit(**_JIT)
def _after_failures(results, active, steps, failures):
    """After a step: the robots whose failure step it was are no longer ``alive``; ``too_few_active``
    when fewer than 2 robots are left alive (the task's episode rule then terminates). Returns how
    many robots failed in the step, over all swarms."""
    failure_steps, masks, events = failures.failure_steps, failures.masks, failures.events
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


@njit(inline="always", **_JIT)  # (a thin wrapper: inlined, no call of its own)
def _finish(active, results, images, arrays, rules, failures):
    """Phase 3 over named groups; returns the robots that failed in the step (0 without failures)."""
    if failures is None:
        _summarise(active, results, images, arrays, rules, None, None, None)
        return 0
    robots = _robots(failures)
    present = _kernels.members_if(failures.base, robots[0], robots[1])  # None with freezing
    _summarise(active, results, images, arrays, rules, robots, present, _present_bonds(failures, failures.base))
    return _after_failures(results, active, arrays.steps, failures)


@njit(**_JIT)
def finish(active, results, images, arrays, rules, failures):
    """Phase 3 from Python (groups as plain tuples, see :func:`prepare`); returns the robots that failed."""
    if failures is None:
        return _finish(active, results, images, EngineArrays(*arrays), StepRules(*rules), None)
    return _finish(active, results, images, EngineArrays(*arrays), StepRules(*rules), FailureState(*failures))


# ------------------------------------------------------------------------------ the three in one
@njit(inline="always", **_JIT)  # (a thin wrapper: inlined, no call of its own)
def _moving(failures):
    return failures.masks[MOVING]


@njit(inline="always", **_JIT)  # (a thin wrapper: inlined, no call of its own)
def _bonds(rules, weights):
    """The bonds as the driver takes them (``numba_batched.BondArrays``), with these weights."""
    return numba_batched.BondArrays(offsets=rules.offsets, weights=weights, rest=rules.rest)


@njit(inline="always", **_JIT)  # (a thin wrapper: inlined, no call of its own)
def _advance(actions, active, results, images, arrays, rules, failures):
    bad = _prepare(actions, active, results, arrays, rules, failures)
    if bad >= 0:
        return bad, 0
    swarm = numba_batched.SwarmArrays(positions=arrays.positions, headings=arrays.headings,
                                      unit_headings=arrays.unit_headings, unit_forces=arrays.unit_forces,
                                      gains=arrays.gains)
    if failures is None:
        numba_batched.step_swarms_serial(active, swarm, _kernels.NO_NOISE, rules.params, rules.substeps,
                                         _bonds(rules, rules.weights), None)
    else:
        numba_batched.step_swarms_serial(active, swarm, _kernels.NO_NOISE, rules.params, rules.substeps,
                                         _bonds(rules, failures.weights), _moving(failures))
    return -1, _finish(active, results, images, arrays, rules, failures)


@njit(**_JIT)
def advance_serial(actions, active, results, images, arrays, rules, failures):
    """:func:`prepare`, the serial batched driver (no noise) and :func:`finish` in one call.

    Groups as plain tuples (see :func:`prepare`). Returns (the bad action index or -1, the robots
    that failed in the step).
    """
    if failures is None:
        return _advance(actions, active, results, images, EngineArrays(*arrays), StepRules(*rules), None)
    return _advance(actions, active, results, images, EngineArrays(*arrays), StepRules(*rules),
                    FailureState(*failures))
