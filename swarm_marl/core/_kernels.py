"""Compiled (numba) loops behind the public core functions. Not a public API.

Why numba: the same step written as vectorised numpy is dominated by the dispatch overhead of
about 60 small array operations per step; one compiled pass over the robots does the same
arithmetic without it, stays linear in N (each robot reads only its D neighbour slots) and
parallelises over swarms x robots. ``benchmarks/speed.py`` times both (the "plain numpy" reference
rows of ``results/performance/speed.md``).

Every formula lives in one small per-robot function below (``_unit_force_on``, ``_integrate_robot``
...); the ``*_serial`` / ``*_parallel`` drivers only loop over (swarm, robot) pairs, serially for
small work and with ``prange`` threads for large batches or swarms, so the maths is written once.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit, prange, types
from numba.extending import overload

from swarm_marl.core.params import StepParams

#: The compile options of every kernel (numba.njit keywords).
_JIT: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}
#: The parallel options of a threaded driver whose phases follow one another (integrate, then
#: forces): numba would fuse two adjacent prange loops when it sees no array shared between them,
#: and it does not look into a group's tuple, so the phases would run as one loop, out of order.
PHASED: Any = {"fusion": False}  # (numba.njit accepts a dict of parallel options)
#: (swarms x robots) above which the threaded drivers are used; below, thread start-up dominates.
PARALLEL_THRESHOLD = 20_000


class StepArrays(NamedTuple):
    """The arrays the core's step drivers change in place (B swarms of N robots, G gain sets: 1 or N)."""

    positions: np.ndarray
    """(B, N, 2) float64."""
    headings: np.ndarray
    """(B, N) float64."""
    unit_forces: np.ndarray
    """(B, N, 2) float64: spring forces at unit stiffness."""
    gains: np.ndarray
    """(B, G, 3) float64 C-contiguous: (k, beta, alpha) per gain set."""


class StepNoise(NamedTuple):
    """The random draws of one step (``core.dynamics.draw_step_noise``)."""

    sensing_angles: np.ndarray | None
    """(substeps, B, N) float64, the angles of the sensing-noise vectors; None when that noise is off."""
    heading_eps: np.ndarray | None
    """(substeps, B, N) float64, the heading noise's standard normals; None when off."""


#: The noise of a noise-free step, as the kernels take it.
NO_NOISE = (None, None)


class LatticeSlots(NamedTuple):
    """A lattice's neighbour slots (``Lattice.slots`` builds them once, as a plain tuple)."""

    neighbours: np.ndarray
    """(N, D) int64: robot i's bonded neighbours; padding slots point at i itself."""
    rest: np.ndarray
    """(N, D) float64: each slot's rest length (1.0 in padding)."""
    stiffness: np.ndarray
    """(N, D) float64: each slot's weight 1/l (0.0 in padding)."""
    mask: np.ndarray
    """(N, D) bool: True where the slot holds a real bond."""


class ObservationBounds(NamedTuple):
    """The clipping bounds of the per-robot observations (``core.observations`` holds their values)."""

    position: float
    strain_low: float
    strain_high: float
    force: float


@njit(**_JIT)
def _spring_pull(distance, rest, weight):
    """Tension per unit offset of one bond at unit stiffness, weight (|r| - l) / |r| with weight = 1 / l.

    The bond's force on its end i is -pull * r, r = x_i - x_j; also used by the batched bond-wise driver
    (swarm_marl.core.backends.numba_batched) and, as ``_spring_pull.py_func`` on tensors, by the torch
    backend, so the spring law is written once.
    """
    return weight * (distance - rest) / distance


@njit(**_JIT)
def _unit_force_on(positions, b, i, neighbours, slot_rest, slot_stiffness, out):
    """out[b, i] = sum over i's slots of -(1/l)(|r| - l) r/|r|, r = x_i - x_j (unit stiffness)."""
    fx = 0.0
    fy = 0.0
    xi = positions[b, i, 0]
    yi = positions[b, i, 1]
    for s in range(neighbours.shape[1]):
        weight = slot_stiffness[i, s]
        if weight == 0.0:
            continue
        j = neighbours[i, s]
        rx = xi - positions[b, j, 0]
        ry = yi - positions[b, j, 1]
        distance = math.sqrt(rx * rx + ry * ry)
        if distance > 0.0:
            pull = _spring_pull(distance, slot_rest[i, s], weight)
            fx -= pull * rx
            fy -= pull * ry
    out[b, i, 0] = fx
    out[b, i, 1] = fy


@njit(**_JIT)
def unit_forces_serial(positions, neighbours, slot_rest, slot_stiffness, out):
    n = positions.shape[1]
    for index in range(positions.shape[0] * n):
        _unit_force_on(positions, index // n, index % n, neighbours, slot_rest, slot_stiffness, out)


@njit(parallel=True, **_JIT)
def unit_forces_parallel(positions, neighbours, slot_rest, slot_stiffness, out):
    n = positions.shape[1]
    for index in prange(positions.shape[0] * n):
        _unit_force_on(positions, index // n, index % n, neighbours, slot_rest, slot_stiffness, out)


@njit(**_JIT)
def _wrap(angle):
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))


@njit(**_JIT)
def _turn_rate(beta, cos, sin, gx, gy):
    """beta (g . n_perp), n_perp = (-sin, cos): the commanded turn rate. Pure arithmetic, so the torch
    backend evaluates this same function (``_turn_rate.py_func``) on tensors."""
    return beta * (cos * gy - sin * gx)


@njit(**_JIT)
def _speed(v0, alpha, cos, sin, gx, gy):
    """v0 + alpha (g . n): the forward speed (shared with the torch backend like ``_turn_rate``)."""
    return v0 + alpha * (cos * gx + sin * gy)


@njit(**_JIT)
def _integrate_robot(b, i, sub, arrays, sensing_angles, heading_eps, params):
    """One sub-step of robot i of swarm b, in place (semi-implicit or explicit Euler).

    ``arrays``: a :class:`StepArrays` (or any group with its fields); the noise arrays (the fields
    of :class:`StepNoise`) come one by one, since numba compiles away an ``is None`` branch only
    on an argument; ``params``: :class:`swarm_marl.core.params.StepParams` as a plain tuple (named
    again here); limits are +inf when off.
    """
    theta = arrays.headings[b, i]
    _advance_robot(b, i, sub, math.cos(theta), math.sin(theta), arrays, sensing_angles, heading_eps, params)


@njit(**_JIT)
def _advance_robot(b, i, sub, cos, sin, arrays, sensing_angles, heading_eps, params):
    """The body of :func:`_integrate_robot`, given cos and sin of the robot's current heading.

    Returns (new heading before wrapping, cos, sin used to move): the batched driver caches the
    heading's cos and sin between steps with it (bitwise the same values, half the trig calls).
    """
    p = StepParams(*params)
    positions, headings, unit_forces, gains = arrays.positions, arrays.headings, arrays.unit_forces, arrays.gains
    g = i if gains.shape[1] > 1 else 0
    k = gains[b, g, 0]
    beta = gains[b, g, 1]
    alpha = gains[b, g, 2]
    gx = k * unit_forces[b, i, 0]
    gy = k * unit_forces[b, i, 1]
    if sensing_angles is not None:  # None when off: numba then compiles the branch away
        angle = sensing_angles[sub, b, i]
        gx += p.sensing_scale * math.cos(angle)
        gy += p.sensing_scale * math.sin(angle)
    theta = headings[b, i]
    turn_rate = _turn_rate(beta, cos, sin, gx, gy)
    turn_rate = min(max(turn_rate, -p.max_turn_rate), p.max_turn_rate)
    theta = theta + p.h * turn_rate
    if heading_eps is not None:
        theta += p.heading_scale * heading_eps[sub, b, i]
    if p.semi_implicit > 0.0:
        cos = math.cos(theta)
        sin = math.sin(theta)
    speed = _speed(p.v0, alpha, cos, sin, gx, gy)
    speed = min(max(speed, -p.max_speed), p.max_speed)
    positions[b, i, 0] += p.h * speed * cos
    positions[b, i, 1] += p.h * speed * sin
    headings[b, i] = _wrap(theta)
    return theta, cos, sin


@njit(**_JIT)
def _integrate_robots(lo, hi, sub, arrays, noise, params):
    """Sub-step ``sub`` of the robots of flattened (swarm, robot) index lo .. hi - 1 (forces follow,
    once every robot has moved: :func:`_forces_of_robots`)."""
    n = arrays.positions.shape[1]
    for index in range(lo, hi):
        _integrate_robot(index // n, index % n, sub, arrays, noise.sensing_angles, noise.heading_eps, params)


@njit(**_JIT)
def _forces_of_robots(lo, hi, arrays, slots):
    """The unit forces of the robots of flattened index lo .. hi - 1 (the slot loop)."""
    n = arrays.positions.shape[1]
    for index in range(lo, hi):
        _unit_force_on(arrays.positions, index // n, index % n, slots.neighbours, slots.rest, slots.stiffness,
                       arrays.unit_forces)


@njit(**_JIT)
def step_serial(arrays, noise, params, substeps, slots):
    """Advance (in place) B swarms by ``substeps`` sub-steps; forces are refreshed after each.

    Groups as plain tuples (named again here): ``arrays`` a :class:`StepArrays`, ``noise`` a
    :class:`StepNoise`, ``params`` a :class:`~swarm_marl.core.params.StepParams`, ``slots`` a
    :class:`LatticeSlots` (``Lattice.slots``).
    """
    arrays, noise, slots = StepArrays(*arrays), StepNoise(*noise), LatticeSlots(*slots)
    total = arrays.positions.shape[0] * arrays.positions.shape[1]
    for sub in range(substeps):
        _integrate_robots(0, total, sub, arrays, noise, params)
        _forces_of_robots(0, total, arrays, slots)


@njit(parallel=PHASED, **_JIT)
def step_parallel(arrays, noise, params, substeps, slots):
    """:func:`step_serial` with threads over the (swarm, robot) pairs of each phase."""
    arrays, noise, slots = StepArrays(*arrays), StepNoise(*noise), LatticeSlots(*slots)
    total = arrays.positions.shape[0] * arrays.positions.shape[1]
    for sub in range(substeps):
        for index in prange(total):
            _integrate_robots(index, index + 1, sub, arrays, noise, params)
        for index in prange(total):
            _forces_of_robots(index, index + 1, arrays, slots)


@njit(**_JIT)
def clip_unit_box(actions):
    """(clipped copy in [0, 1], number of clipped components, flat index of the first non-finite or -1)."""
    flat = actions.ravel()
    out = np.empty_like(flat)
    clipped = 0
    for index in range(flat.shape[0]):
        value = flat[index]
        if not math.isfinite(value):
            return out.reshape(actions.shape), clipped, index
        if value < 0.0:
            out[index] = 0.0
            clipped += 1
        elif value > 1.0:
            out[index] = 1.0
            clipped += 1
        else:
            out[index] = value
    return out.reshape(actions.shape), clipped, -1


# ------------------------------------------------------------------------------------ metrics
# Each metric is one per-swarm function; the batch kernels and the fused summary loop over them.
@njit(**_JIT)
def _polarisation_of(headings, b):
    n = headings.shape[1]
    sx = 0.0
    sy = 0.0
    for i in range(n):
        sx += math.cos(headings[b, i])
        sy += math.sin(headings[b, i])
    return math.hypot(sx / n, sy / n)


def members_if(given, index, count):
    """Members (see :func:`_member_count`) from their two arrays: (index, count), or None when ``given``
    is None. In compiled code the None case is a separate specialisation (a jitted function
    returning either would be typed Optional, and the metrics' ``members is None`` would no longer
    compile away)."""
    return None if given is None else (index, count)


@overload(members_if)
def _members_if_typed(given, index, count):
    if isinstance(given, types.NoneType):
        return lambda given, index, count: None
    return lambda given, index, count: (index, count)


@njit(**_JIT)
def members_of(index, count):
    """:func:`members_if` given ``index``: (index, count), or None when it is None."""
    return members_if(index, index, count)


@njit(**_JIT)
def _member_count(members, b, n):
    """How many of swarm b's n robots (or bonds) a metric runs over: ``members`` None: all n; else
    ``members`` = (index (B, M) int64, count (B,) int64), the first count[b] entries of index[b], in
    increasing order (for robots, index[b, count[b]:] lists the others: the images clear their cells)."""
    if members is None:
        return n
    return members[1][b]


@njit(**_JIT)
def _member(members, b, r):
    """The r-th robot (or bond) a metric runs over (see :func:`_member_count`); None: r itself, so the
    loop over all robots compiles to the plain one."""
    if members is None:
        return r
    return members[0][b, r]


@njit(**_JIT)
def _member_mean(vectors, b, members, count):
    """The mean of vectors[b, i, :2] over the ``count`` members i (count > 0), summed in index order."""
    sx = 0.0
    sy = 0.0
    for r in range(count):
        i = _member(members, b, r)
        sx += vectors[b, i, 0]
        sy += vectors[b, i, 1]
    return sx / count, sy / count


# The metrics below run over ``members`` (None: every robot), the robots of a swarm that take part
# (robot failures: the engine keeps their indices in increasing order). Summing over the members
# in index order gives bitwise the sum over all robots with the others' terms left out, at the
# members' cost (the failed robots are not visited).
@njit(**_JIT)
def _polarisation_of_unit(unit_headings, b, members):
    """:func:`_polarisation_of` from cached (cos, sin) of the headings (B, N, 2): bitwise the same value.

    ``members``: see :func:`_member_count`; the mean runs over them (0 when there are none). So do
    the other metrics'.
    """
    count = _member_count(members, b, unit_headings.shape[1])
    if count == 0:
        return 0.0
    mx, my = _member_mean(unit_headings, b, members, count)
    return math.hypot(mx, my)


@njit(**_JIT)
def _mean_force_of(forces, stiffness, b):
    """(1/N) sum_i |k_i f_i|, with stiffness (B, 1) or (B, N)."""
    return _mean_forces_of(forces, stiffness, b, None)[0]


@njit(**_JIT)
def _mean_forces_of(forces, stiffness, b, members):
    """((1/N) sum_i |k_i f_i|, (1/N) sum_i |f_i|): F at the gains and at unit stiffness, one |f_i| per robot."""
    count = _member_count(members, b, forces.shape[1])
    if count == 0:
        return 0.0, 0.0
    total = 0.0
    unit_total = 0.0
    for r in range(count):
        i = _member(members, b, r)
        k = stiffness[b, i if stiffness.shape[1] > 1 else 0]
        magnitude = math.hypot(forces[b, i, 0], forces[b, i, 1])
        total += abs(k) * magnitude
        unit_total += magnitude  # = |1| * |f_i| exactly
    return total / count, unit_total / count


@njit(**_JIT)
def _mean_abs_strain_of(positions, bonds, rest_lengths, b, members):
    """Mean over bonds of |strain|; ``members``: the bonds it runs over (None: all), see :func:`_member_count`."""
    count = _member_count(members, b, bonds.shape[0])
    if count == 0:
        return 0.0
    total = 0.0
    for r in range(count):
        e = _member(members, b, r)
        i = bonds[e, 0]
        j = bonds[e, 1]
        distance = math.hypot(positions[b, i, 0] - positions[b, j, 0], positions[b, i, 1] - positions[b, j, 1])
        total += abs(distance - rest_lengths[e]) / rest_lengths[e]
    return total / count


@njit(**_JIT)
def _radius_of_gyration_of(positions, b, members):
    count = _member_count(members, b, positions.shape[1])
    if count == 0:
        return 0.0
    cx, cy = _member_mean(positions, b, members, count)
    total = 0.0
    for r in range(count):
        i = _member(members, b, r)
        dx = positions[b, i, 0] - cx
        dy = positions[b, i, 1] - cy
        total += dx * dx + dy * dy
    return math.sqrt(total / count)


@njit(**_JIT)
def polarisation(headings):
    out = np.empty(headings.shape[0])
    for b in range(headings.shape[0]):
        out[b] = _polarisation_of(headings, b)
    return out


@njit(**_JIT)
def mean_force_magnitude(forces, stiffness):
    out = np.empty(forces.shape[0])
    for b in range(forces.shape[0]):
        out[b] = _mean_force_of(forces, stiffness, b)
    return out


@njit(**_JIT)
def mean_abs_strain(positions, bonds, rest_lengths):
    out = np.empty(positions.shape[0])
    for b in range(positions.shape[0]):
        out[b] = _mean_abs_strain_of(positions, bonds, rest_lengths, b, None)
    return out


@njit(**_JIT)
def radius_of_gyration(positions):
    out = np.empty(positions.shape[0])
    for b in range(positions.shape[0]):
        out[b] = _radius_of_gyration_of(positions, b, None)
    return out


@njit(**_JIT)
def _divergence_of(positions, headings, b, radius_limit, members):
    """(diverged, finite) for swarm b: diverged when a coordinate or heading is not finite, or when
    the radius of gyration (of ``members``, None: all robots) exceeds ``radius_limit``."""
    finite = True
    for i in range(positions.shape[1]):
        if not (math.isfinite(positions[b, i, 0]) and math.isfinite(positions[b, i, 1]) and math.isfinite(headings[b, i])):
            finite = False
            break
    return not (finite and _radius_of_gyration_of(positions, b, members) <= radius_limit), finite


@njit(**_JIT)
def diverged(positions, headings, radius_limit):
    """(B,) bool: any non-finite coordinate or heading, or a radius of gyration above the limit."""
    out = np.empty(positions.shape[0], dtype=np.bool_)
    for b in range(positions.shape[0]):
        out[b] = _divergence_of(positions, headings, b, radius_limit, None)[0]
    return out


#: What a summary metric that overflowed (NaN or inf, from a state near the float limit) reports
#: instead: every metric is a magnitude >= 0, and 1e300 leaves room to sum or average them.
METRIC_BOUND = 1.0e300

@njit(**_JIT)
def _finite_metric(value):
    """A summary metric as reported: itself when finite, else ``METRIC_BOUND``."""
    if math.isfinite(value):
        return value
    return METRIC_BOUND


#: Columns of :func:`swarm_summary`.
SUMMARY_COLUMNS = ("polarisation", "mean_force", "mean_force_unit", "mean_abs_strain", "radius_of_gyration")


@njit(**_JIT)
def _summary_into(out, b, positions, headings, unit_forces, stiffness, bonds, rest_lengths, unit_headings):
    """out[b, :5] = the metrics of SUMMARY_COLUMNS of swarm b.

    ``unit_headings``: None, or the (B, N, 2) cos/sin cache of the headings (then no trig is done).
    A metric that overflowed to NaN or inf is reported as ``METRIC_BOUND`` (infos stay finite).
    """
    if unit_headings is None:
        out[b, 0] = _polarisation_of(headings, b)
    else:
        out[b, 0] = _polarisation_of_unit(unit_headings, b, None)
    out[b, 1], out[b, 2] = _mean_forces_of(unit_forces, stiffness, b, None)
    out[b, 3] = _mean_abs_strain_of(positions, bonds, rest_lengths, b, None)
    out[b, 4] = _radius_of_gyration_of(positions, b, None)
    for c in range(5):
        out[b, c] = _finite_metric(out[b, c])


@njit(**_JIT)
def swarm_summary(positions, headings, unit_forces, stiffness, bonds, rest_lengths):
    """(B, 5): the metrics of SUMMARY_COLUMNS in one call (the per-step hot path of the envs)."""
    batch = positions.shape[0]
    out = np.empty((batch, 5))
    for b in range(batch):
        _summary_into(out, b, positions, headings, unit_forces, stiffness, bonds, rest_lengths, None)
    return out


# ------------------------------------------------------------------------------------ rewards
#: Rewards handed to learners are clipped into [-REWARD_BOUND, REWARD_BOUND] (NaN -> -REWARD_BOUND).
REWARD_BOUND = 1.0e6


@njit(**_JIT)
def _bounded_reward(value):
    """One reward clipped into [-REWARD_BOUND, REWARD_BOUND]; NaN -> -REWARD_BOUND, +-inf -> +-REWARD_BOUND."""
    if math.isnan(value):
        return -REWARD_BOUND
    return min(max(value, -REWARD_BOUND), REWARD_BOUND)


@njit(**_JIT)
def _finite_term(value):
    """A reward term for the infos: itself when finite, else :func:`_bounded_reward` of it."""
    if math.isfinite(value):
        return value
    return _bounded_reward(value)


@njit(**_JIT)
def bounded_rewards(values):
    """A new array of :func:`_bounded_reward` applied elementwise (values float64, any shape)."""
    flat = values.ravel()
    out = np.empty(flat.shape[0])
    for index in range(flat.shape[0]):
        out[index] = _bounded_reward(flat[index])
    return out.reshape(values.shape)


# ------------------------------------------------------------------------------- observations
@njit(**_JIT)
def _zscore_into(values, out, channel, b, n, epsilon, bound, members):
    """z-scores of ``values`` (N,) into ``out[b, channel]``; with ``members`` (see :func:`_member_count`),
    mean and deviation over them and 0 in the others' cells (``members[0][b, count:]``)."""
    count = _member_count(members, b, n)
    if count == 0:
        for i in range(n):
            out[b, channel, i] = 0.0
        return
    mean = 0.0
    for r in range(count):
        mean += values[_member(members, b, r)]
    mean /= count
    variance = 0.0
    for r in range(count):
        variance += (values[_member(members, b, r)] - mean) ** 2
    scale = 1.0 / (math.sqrt(variance / count) + epsilon)
    for i in range(n):  # every cell, one vectorised loop; the non-members' are then cleared
        z = (values[i] - mean) * scale
        if not math.isfinite(z):
            z = 0.0
        out[b, channel, i] = min(max(z, -bound), bound)
    _clear_non_members(out, channel, b, n, members)


@njit(**_JIT)
def _clear_non_members(out, channel, b, n, members):
    """out[b, channel, i] = 0 for the robots i not in ``members`` (None: there are none)."""
    if members is not None:
        for r in range(members[1][b], n):
            out[b, channel, members[0][b, r]] = 0.0


@njit(**_JIT)
def centralised_image(positions, headings, channels, n_cells, epsilon, bound, member_index, member_count):
    """(B, C, n_cells) float32; robot i fills flat cell i. See observations.centralised_image.

    ``member_index``, ``member_count``: None, or the robots imaged as members (see
    :func:`_member_count` and :func:`_image_into`)."""
    batch, n = headings.shape
    out = np.zeros((batch, channels, n_cells), dtype=np.float32)
    values = np.empty(n)
    members = members_of(member_index, member_count)
    for b in range(batch):
        _image_into(out, b, positions, headings, epsilon, bound, values, members)
    return out



@njit(**_JIT)
def _image_into(out, b, positions, headings, epsilon, bound, values, members):
    """Swarm b's image into ``out`` (B, C, n_cells), zeros beyond N; ``values`` is (N,) scratch.

    ``members``: None, or the robots imaged (see :func:`_member_count`; z-scored over them); the
    others' cells are 0.
    """
    n = headings.shape[1]
    for c in range(2):
        for i in range(n):
            values[i] = positions[b, i, c]
        _zscore_into(values, out, c, b, n, epsilon, bound, members)
    if out.shape[1] == 3:
        for i in range(n):
            values[i] = _wrap(headings[b, i])
        _zscore_into(values, out, 2, b, n, epsilon, bound, members)
    else:
        for i in range(n):
            out[b, 2, i] = math.cos(headings[b, i])
            out[b, 3, i] = math.sin(headings[b, i])
        _clear_non_members(out, 2, b, n, members)
        _clear_non_members(out, 3, b, n, members)


@njit(**_JIT)
def _clip_finite(value, low, high):
    if math.isnan(value):
        return 0.0
    return min(max(value, low), high)


@njit(**_JIT)
def _observe_range(lo, hi, positions, unit_headings, unit_forces, slots, noise_angles, noise_scale, bounds, out,
                   observed, present):
    """The observations of robots lo..hi-1 of the flattened (swarm, robot) index into ``out``;
    unit_headings[b, j] = (cos theta_j, sin theta_j); ``slots`` a :class:`LatticeSlots`,
    ``bounds`` an :class:`ObservationBounds`, both named.

    One call covers a range, not a robot: a call with the 17 arguments these groups hold (their
    reference counts included) cost about as much as one robot's work, so per-robot calls made a
    failed robot's all-zero row cost almost what a live robot's row did. Inside one call, writing a
    zero row costs a few nanoseconds (less than zeroing all of a large ``out`` beforehand).

    ``observed`` (None or (B, N) bool): a robot outside it observes all zeros (failed robots).
    ``present`` (None or (B, N) bool): a slot whose neighbour is outside it is padding (the
    neighbour vanished). None compiles both checks away, so the intact swarm's loop is unchanged.
    """
    neighbours, slot_rest, slot_mask = slots.neighbours, slots.rest, slots.mask
    position_bound, force_bound = bounds.position, bounds.force
    n = positions.shape[1]
    last = 6 * neighbours.shape[1]
    for index in range(lo, hi):
        b = index // n
        i = index % n
        if observed is not None and not observed[b, i]:
            for f in range(out.shape[2]):
                out[b, i, f] = 0.0
            continue
        cos = unit_headings[b, i, 0]
        sin = unit_headings[b, i, 1]
        xi = positions[b, i, 0]
        yi = positions[b, i, 1]
        for s in range(neighbours.shape[1]):
            j = neighbours[i, s]
            base = 6 * s
            if not slot_mask[i, s] or (present is not None and not present[b, j]):
                for f in range(6):
                    out[b, i, base + f] = 0.0
                continue
            dx = positions[b, j, 0] - xi
            dy = positions[b, j, 1] - yi
            cos_j = unit_headings[b, j, 0]
            sin_j = unit_headings[b, j, 1]
            distance = math.sqrt(dx * dx + dy * dy)
            out[b, i, base] = 1.0
            out[b, i, base + 1] = _clip_finite(cos * dx + sin * dy, -position_bound, position_bound)
            out[b, i, base + 2] = _clip_finite(-sin * dx + cos * dy, -position_bound, position_bound)
            # cos and sin of (theta_j - theta_i) by the angle-difference identities: no trig per slot.
            out[b, i, base + 3] = _clip_finite(cos_j * cos + sin_j * sin, -1.0, 1.0)
            out[b, i, base + 4] = _clip_finite(sin_j * cos - cos_j * sin, -1.0, 1.0)
            out[b, i, base + 5] = _clip_finite((distance - slot_rest[i, s]) / slot_rest[i, s], bounds.strain_low,
                                               bounds.strain_high)
        fx = unit_forces[b, i, 0]
        fy = unit_forces[b, i, 1]
        if noise_angles is not None:
            fx += noise_scale * math.cos(noise_angles[b, i])
            fy += noise_scale * math.sin(noise_angles[b, i])
        out[b, i, last] = _clip_finite(cos * fx + sin * fy, -force_bound, force_bound)
        out[b, i, last + 1] = _clip_finite(-sin * fx + cos * fy, -force_bound, force_bound)


@njit(**_JIT)
def unit_headings(headings):
    """(B, N, 2): cos and sin of every heading."""
    out = np.empty(headings.shape + (2,))
    for b in range(headings.shape[0]):
        for i in range(headings.shape[1]):
            out[b, i, 0] = math.cos(headings[b, i])
            out[b, i, 1] = math.sin(headings[b, i])
    return out


@njit(**_JIT)
def observe_serial(positions, unit_headings, unit_forces, slots, noise_angles, noise_scale, bounds, out, observed,
                   present):
    """All robots' observations into ``out`` (B, N, obs) given the (B, N, 2) cos/sin of the headings
    (e.g. the batched driver's cache). The fixed groups come as plain tuples (named again here):
    ``slots`` a :class:`LatticeSlots` (``Lattice.slots``), ``bounds`` an :class:`ObservationBounds`.
    The three arrays of the swarm come one by one: they change from call to call, and building
    their group in Python would cost about 0.4 us a call (``docs/architecture.md``)."""
    slots, bounds = LatticeSlots(*slots), ObservationBounds(*bounds)
    _observe_range(0, out.shape[0] * out.shape[1], positions, unit_headings, unit_forces, slots, noise_angles,
                   noise_scale, bounds, out, observed, present)


#: Robots per task of :func:`observe_parallel` (enough to amortise a call, many tasks per thread).
OBSERVE_CHUNK = 256


@njit(parallel=True, **_JIT)
def observe_parallel(positions, unit_headings, unit_forces, slots, noise_angles, noise_scale, bounds, out, observed,
                     present):
    """:func:`observe_serial` with threads over chunks of ``OBSERVE_CHUNK`` robots."""
    slots, bounds = LatticeSlots(*slots), ObservationBounds(*bounds)
    total = out.shape[0] * out.shape[1]
    for chunk in prange((total + OBSERVE_CHUNK - 1) // OBSERVE_CHUNK):
        lo = chunk * OBSERVE_CHUNK
        _observe_range(lo, min(lo + OBSERVE_CHUNK, total), positions, unit_headings, unit_forces, slots, noise_angles,
                       noise_scale, bounds, out, observed, present)
