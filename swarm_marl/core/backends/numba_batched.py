"""In-place step of B swarms, bitwise equal to :func:`swarm_marl.core.dynamics.step` and faster.

The two side by side: the "core-batched" and "one-swarm" rows of ``results/performance/speed.md``
(``benchmarks/speed.py``).

:func:`swarm_marl.core.dynamics.step` is pure (it copies the state) and evaluates every spring from
both of its ends with four trig calls per robot. For many swarms stepped every control step this
driver keeps the state in place and saves work without changing a single bit of the result:

* **Bonds once, SIMD.** The lattices are filled row by row, so every bond (i, j > i) has one of a
  few index offsets o = j - i (4 on the square and hex lattices: 1, side - 1, side, side + 1). For
  each offset the tensions of all bonds (i, i + o) are one contiguous, auto-vectorised loop (AVX2
  sqrt and divide) that calls the core's own spring law ``_kernels._spring_pull``. Each robot then
  adds its bond terms in the same order as the slot loop of ``_kernels._unit_force_on`` (neighbours
  by increasing index): a bond's term on its upper end is the exact negation of the term on its
  lower end (IEEE negation is exact), and a missing bond adds +0.0, which changes no partial sum.
  So the forces are bitwise those of the slot loop, at half the square roots and divisions.
* **Trig cached.** The heading's cos and sin are kept from the step that set the heading (the
  semi-implicit move already computed them); they are recomputed only when wrapping changed the
  angle. The per-robot update itself is ``_kernels._advance_robot``, the same function the core's
  own drivers call, so the dynamics are written once.
* **Per swarm in L1.** For small N each swarm's whole sub-step (integrate, then forces) runs in one
  pass that stays in L1 cache, and threads split the swarms; for large N (a single swarm of
  10^4 - 10^5 robots) threads split the robots of each phase instead.

Lattices whose bonds do not fall into few offset classes (never the case for the built-in ones) use
the core's slot loop for the forces.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from swarm_marl.core import _kernels
from swarm_marl.core._kernels import LatticeSlots, StepNoise
from swarm_marl.core.lattice import Lattice
from swarm_marl.core.params import StepParams

_JIT = _kernels._JIT

#: Most offset classes for which the bond-wise force driver is used (else the slot loop).
MAX_OFFSET_CLASSES = 16
#: Robots per swarm from which the threads split one swarm's robots instead of whole swarms.
SPLIT_SWARM_FROM = 4096
#: Robots per work chunk when one swarm is split across threads.
CHUNK = 2048


class SwarmArrays(NamedTuple):
    """The arrays the batched drivers change in place (B swarms of N robots, G gain sets: 1 or N)."""

    positions: np.ndarray
    """(B, N, 2) float64."""
    headings: np.ndarray
    """(B, N) float64."""
    unit_headings: np.ndarray
    """(B, N, 2) float64: cos and sin of the headings (the drivers keep this cache)."""
    unit_forces: np.ndarray
    """(B, N, 2) float64: spring forces at unit stiffness."""
    gains: np.ndarray
    """(B, G, 3) float64 C-contiguous: (k, beta, alpha) per gain set."""


class BondArrays(NamedTuple):
    """A lattice's bonds as the bond-wise drivers take them (:class:`BondStencil`)."""

    offsets: np.ndarray
    """(Q,) int64: the index offsets of the bond classes."""
    weights: np.ndarray
    """(1, Q, N) float64 shared by every swarm, or (B, Q, N), each swarm's own (bonds cut by failures)."""
    rest: np.ndarray
    """(Q, N) float64: the rest lengths."""



class BondStencil:
    """A lattice's bonds grouped by index offset: bond (i, i + offsets[q]) has weight[q, i] = 1/l (0: none)."""

    def __init__(self, lattice: Lattice) -> None:
        n = lattice.n_robots
        lower, upper = lattice.bonds[:, 0], lattice.bonds[:, 1]
        offsets, cls = np.unique(upper - lower, return_inverse=True)
        self.offsets = offsets.astype(np.int64)
        self.usable = len(offsets) <= MAX_OFFSET_CLASSES
        self.weight = np.zeros((len(offsets), n))
        self.rest = np.ones((len(offsets), n))
        # The weight is the lower end's own slot value 1/l (bitwise what _unit_force_on uses at either end).
        match = (lattice.neighbours[lower] == upper[:, None]) & lattice.slot_mask[lower]
        slot = np.argmax(match, axis=1)
        assert match[np.arange(len(lower)), slot].all()
        self.weight[cls, lower] = lattice.slot_stiffness[lower, slot]
        self.rest[cls, lower] = lattice.slot_rest_lengths[lower, slot]
        for array in (self.offsets, self.weight, self.rest):
            array.setflags(write=False)
        #: (1, Q, N): the weights as the drivers take them, one set shared by every swarm (a batch of
        #: swarms that lost robots passes (B, Q, N), its own per swarm: :func:`cut_bonds_into`).
        self.weights = self.weight[None]
        #: The intact bonds as the drivers take them: a :class:`BondArrays` as a plain tuple.
        self.bonds = tuple(BondArrays(self.offsets, self.weights, self.rest))


# ------------------------------------------------------------------------------------ forces
@njit(**_JIT)
def _bond_terms(xi, yi, xj, yj, weight, rest, tx, ty):
    """t = pull (x_i - x_j) for bonds (i, j) laid out contiguously; 0.0 where there is no bond."""
    for k in range(xi.shape[0]):
        rx = xi[k] - xj[k]
        ry = yi[k] - yj[k]
        distance = math.sqrt(rx * rx + ry * ry)
        pull = _kernels._spring_pull(distance, rest[k], weight[k])
        ok = (weight[k] != 0.0) & (distance > 0.0)
        tx[k] = pull * rx if ok else 0.0
        ty[k] = pull * ry if ok else 0.0


@njit(**_JIT)
def _add_into(out, terms):
    for k in range(out.shape[0]):
        out[k] = out[k] + terms[k]


@njit(**_JIT)
def _subtract_from(out, terms):
    for k in range(out.shape[0]):
        out[k] = out[k] - terms[k]


@njit(**_JIT)
def _bond_phase(lo, hi, offsets, weight, rest, x, y, tx, ty):
    """tx[q, i], ty[q, i] = terms of the bonds (i, i + offsets[q]) with lower end i in [lo, hi)."""
    n = x.shape[0]
    for q in range(offsets.shape[0]):
        o = offsets[q]
        top = min(hi, n - o)
        if top > lo:
            _bond_terms(x[lo:top], y[lo:top], x[lo + o:top + o], y[lo + o:top + o],
                        weight[q, lo:top], rest[q, lo:top], tx[q, lo:top], ty[q, lo:top])


@njit(**_JIT)
def _accumulate_phase(b, lo, hi, unit_forces, offsets, tx, ty, fx, fy):
    """unit_forces[b, lo:hi] from the bond terms, summed in the slot loop's order (see the module doc)."""
    n = fx.shape[0]
    q_count = offsets.shape[0]
    fx[lo:hi] = 0.0
    fy[lo:hi] = 0.0
    for r in range(q_count):  # neighbours below, by increasing index: largest offset first
        q = q_count - 1 - r
        o = offsets[q]
        first = max(lo, o)
        if hi > first:
            _add_into(fx[first:hi], tx[q, first - o:hi - o])
            _add_into(fy[first:hi], ty[q, first - o:hi - o])
    for q in range(q_count):  # neighbours above
        o = offsets[q]
        top = min(hi, n - o)
        if top > lo:
            _subtract_from(fx[lo:top], tx[q, lo:top])
            _subtract_from(fy[lo:top], ty[q, lo:top])
    for i in range(lo, hi):
        unit_forces[b, i, 0] = fx[i]
        unit_forces[b, i, 1] = fy[i]


@njit(**_JIT)
def _load_xy(positions, b, lo, hi, x, y):
    for i in range(lo, hi):
        x[i] = positions[b, i, 0]
        y[i] = positions[b, i, 1]


@njit(**_JIT)
def _swarm_weight(weight, b):
    """Swarm b's bond weights (Q, N) from (1, Q, N) shared or (B, Q, N) per-swarm weights."""
    if weight.shape[0] == 1:
        return weight[0]
    return weight[np.int64(b)]


# --------------------------------------------------------------------------------- integrate
@njit(**_JIT)
def _integrate_range(b, lo, hi, sub, swarm, noise, params, moving):
    """Integrate robots lo .. hi - 1 of swarm b; ``moving`` (None: all, or (B, N) bool) skips failed robots.

    ``swarm``: a :class:`SwarmArrays`, ``noise`` a :class:`~swarm_marl.core._kernels.StepNoise` (named).
    """
    headings, unit_headings = swarm.headings, swarm.unit_headings
    for i in range(lo, hi):
        if moving is not None and not moving[b, i]:  # (None: compiled away)
            continue
        theta, cos, sin = _kernels._advance_robot(b, i, sub, unit_headings[b, i, 0], unit_headings[b, i, 1], swarm,
                                                  noise.sensing_angles, noise.heading_eps, params)
        stored = headings[b, i]
        if StepParams(*params).semi_implicit > 0.0 and stored == theta and stored != 0.0:  # unwrapped, not -0.0
            unit_headings[b, i, 0] = cos
            unit_headings[b, i, 1] = sin
        else:
            unit_headings[b, i, 0] = math.cos(stored)
            unit_headings[b, i, 1] = math.sin(stored)


# ------------------------------------------------------------------------------------ drivers
@njit(**_JIT)
def _force_scratch(n, q):
    """One swarm's scratch for a force evaluation: x, y, fx, fy (N,) and the bond terms tx, ty (Q, N)."""
    return np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty((q, n)), np.empty((q, n))


@njit(**_JIT)
def _step_swarm(b, swarm, noise, params, substeps, offsets, weight, rest, moving):
    """``substeps`` sub-steps of swarm b, whose bond weights are ``weight`` (Q, N)."""
    n = swarm.positions.shape[1]
    x, y, fx, fy, tx, ty = _force_scratch(n, offsets.shape[0])
    for sub in range(substeps):
        _integrate_range(b, 0, n, sub, swarm, noise, params, moving)
        _load_xy(swarm.positions, b, 0, n, x, y)
        _bond_phase(0, n, offsets, weight, rest, x, y, tx, ty)
        _accumulate_phase(b, 0, n, swarm.unit_forces, offsets, tx, ty, fx, fy)


@njit(**_JIT)
def step_swarms_serial(active, swarm, noise, params, substeps, bonds, moving):
    """Advance in place every swarm b with active[b], one after the other.

    Groups as plain tuples (named again here): ``swarm`` a :class:`SwarmArrays` (its
    ``unit_headings`` (B, N, 2) is the cos/sin cache), ``noise`` a
    :class:`~swarm_marl.core._kernels.StepNoise`, ``params`` a
    :class:`~swarm_marl.core.params.StepParams`, ``bonds`` a :class:`BondArrays` (weights
    (1, Q, N) shared or (B, Q, N) per swarm: bonds cut by failures). ``moving`` None or (B, N)
    bool, the robots that integrate (failed robots neither move nor turn).
    """
    swarm, noise, bonds = SwarmArrays(*swarm), StepNoise(*noise), BondArrays(*bonds)
    for b in range(active.shape[0]):
        if active[b]:
            _step_swarm(b, swarm, noise, params, substeps, bonds.offsets, _swarm_weight(bonds.weights, b), bonds.rest,
                        moving)


@njit(parallel=True, **_JIT)
def step_swarms_parallel(active, swarm, noise, params, substeps, bonds, moving):
    """:func:`step_swarms_serial` with threads over the swarms."""
    swarm, noise, bonds = SwarmArrays(*swarm), StepNoise(*noise), BondArrays(*bonds)
    for b in prange(active.shape[0]):
        if active[b]:
            _step_swarm(b, swarm, noise, params, substeps, bonds.offsets, _swarm_weight(bonds.weights, b), bonds.rest,
                        moving)


@njit(parallel=_kernels.PHASED, **_JIT)
def step_split_parallel(active, swarm, noise, params, substeps, bonds, chunk, moving):
    """Large swarms: threads split each phase over chunks of ``chunk`` robots (the phases are the barriers)."""
    swarm, noise, bonds = SwarmArrays(*swarm), StepNoise(*noise), BondArrays(*bonds)
    offsets = bonds.offsets
    batch, n = swarm.headings.shape
    chunks = (n + chunk - 1) // chunk
    x = np.empty((batch, n))
    y = np.empty((batch, n))
    fx = np.empty((batch, n))
    fy = np.empty((batch, n))
    tx = np.empty((batch, offsets.shape[0], n))
    ty = np.empty((batch, offsets.shape[0], n))
    for sub in range(substeps):
        for item in prange(batch * chunks):
            b = item // chunks
            if active[b]:
                lo = (item % chunks) * chunk
                hi = min(n, lo + chunk)
                _integrate_range(b, lo, hi, sub, swarm, noise, params, moving)
                _load_xy(swarm.positions, b, lo, hi, x[b], y[b])
        for item in prange(batch * chunks):
            b = item // chunks
            if active[b]:
                lo = (item % chunks) * chunk
                _bond_phase(lo, min(n, lo + chunk), offsets, _swarm_weight(bonds.weights, b), bonds.rest, x[b], y[b],
                            tx[b], ty[b])
        for item in prange(batch * chunks):
            b = item // chunks
            if active[b]:
                lo = (item % chunks) * chunk
                _accumulate_phase(b, lo, min(n, lo + chunk), swarm.unit_forces, offsets, tx[b], ty[b], fx[b], fy[b])


@njit(**_JIT)
def _slot_forces_into(active, positions, slots, out):
    for b in range(positions.shape[0]):
        if active[b]:
            for i in range(positions.shape[1]):
                _kernels._unit_force_on(positions, b, i, slots.neighbours, slots.rest, slots.stiffness, out)


@njit(**_JIT)
def step_slots_serial(active, swarm, noise, params, substeps, slots):
    """Fallback for lattices without a usable bond stencil: the core's slot loop for the forces
    (``slots``: a :class:`~swarm_marl.core._kernels.LatticeSlots`, ``Lattice.slots``)."""
    swarm, noise, slots = SwarmArrays(*swarm), StepNoise(*noise), LatticeSlots(*slots)
    n = swarm.positions.shape[1]
    for sub in range(substeps):
        for b in range(active.shape[0]):
            if active[b]:
                _integrate_range(b, 0, n, sub, swarm, noise, params, None)
        _slot_forces_into(active, swarm.positions, slots, swarm.unit_forces)


@njit(**_JIT)
def unit_headings_into(headings, active, out):
    """out[b] = (cos, sin) of headings[b] for active swarms (fills the cache after a reset)."""
    for b in range(headings.shape[0]):
        if active[b]:
            for i in range(headings.shape[1]):
                out[b, i, 0] = math.cos(headings[b, i])
                out[b, i, 1] = math.sin(headings[b, i])


def in_place_copies(
    positions: np.ndarray, headings: np.ndarray, unit_forces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Writable copies of a batch's positions, headings and unit forces, with the unit-heading cache of
    every swarm filled: the (positions, headings, unit_headings, unit_forces) :func:`step_in_place`
    advances, for a caller that keeps the state it copied them from."""
    positions, headings, unit_forces = positions.copy(), headings.copy(), unit_forces.copy()
    unit_headings = np.empty_like(positions)
    unit_headings_into(headings, np.ones(headings.shape[0], dtype=bool), unit_headings)
    return positions, headings, unit_headings, unit_forces


@njit(**_JIT)
def cut_bonds_into(b, base, offsets, present, out):
    """out[b] = ``base`` (Q, N) with every bond (i, i + o) that has an end outside ``present[b]`` cut (0)."""
    n = base.shape[1]
    for q in range(offsets.shape[0]):
        o = offsets[q]
        for i in range(n):
            keep = i + o < n and present[b, i] and present[b, i + o]
            out[b, q, i] = base[q, i] if keep else 0.0


@njit(**_JIT)
def refresh_forces(b, positions, unit_forces, offsets, weight, rest):
    """unit_forces[b] from positions[b] with the bond weights ``weight`` (Q, N) (after bonds were cut)."""
    n = positions.shape[1]
    x, y, fx, fy, tx, ty = _force_scratch(n, offsets.shape[0])
    _load_xy(positions, b, 0, n, x, y)
    _bond_phase(0, n, offsets, weight, rest, x, y, tx, ty)
    _accumulate_phase(b, 0, n, unit_forces, offsets, tx, ty, fx, fy)


def uses_serial_driver(batch: int, n: int, stencil: BondStencil, parallel_threshold: int | None = None) -> bool:
    """Whether :func:`step_in_place` steps B swarms of N robots with :func:`step_swarms_serial`.

    (So that a caller may call that kernel itself, from its own compiled code.)
    """
    threshold = _kernels.PARALLEL_THRESHOLD if parallel_threshold is None else parallel_threshold
    return stencil.usable and batch * n < threshold


def step_in_place(
    positions: np.ndarray,
    headings: np.ndarray,
    unit_headings: np.ndarray,
    unit_forces: np.ndarray,
    gains: np.ndarray,
    sensing_angles: np.ndarray | None,
    heading_eps: np.ndarray | None,
    params: tuple[float, ...],
    substeps: int,
    lattice: Lattice,
    stencil: BondStencil,
    active: np.ndarray,
    parallel_threshold: int | None = None,
    moving: np.ndarray | None = None,
    weights: np.ndarray | None = None,
) -> None:
    """One control step of the swarms with ``active[b]``, in place; same arguments as the core's drivers.

    ``gains`` (B, 1, 3) or (B, N, 3) float64 C-contiguous; noise arrays (substeps, B, N) or None;
    ``params`` as built by :func:`swarm_marl.core.dynamics.step_params`. Threads are used when
    B x N >= ``parallel_threshold`` (default ``_kernels.PARALLEL_THRESHOLD``). Failed robots:
    ``moving`` (B, N) bool, the robots that integrate; ``weights`` (B, Q, N), each swarm's bond
    weights with the bonds of vanished robots cut (:func:`cut_bonds_into`); None: every robot and bond.
    A caller that keeps the groups passes them unpacked: ``step_in_place(*swarm, *noise, ...)``
    with ``swarm`` a :class:`SwarmArrays` and ``noise`` a :class:`~swarm_marl.core._kernels.StepNoise`.
    """
    # The kernels take the groups as plain tuples (numba types them in C, a NamedTuple slowly); this
    # function's parameters are their fields in their order (a test holds the two to each other),
    # so tuple literals build them, where a NamedTuple built per call would cost about 1 us.
    swarm = (positions, headings, unit_headings, unit_forces, gains)
    noise, params = (sensing_angles, heading_eps), tuple(params)
    batch, n = headings.shape
    bonds = stencil.bonds if weights is None else tuple(BondArrays(offsets=stencil.offsets, weights=weights,
                                                                     rest=stencil.rest))
    if not stencil.usable:
        if moving is not None or weights is not None:
            raise ValueError("failed robots need a lattice with a bond stencil (every built-in lattice has one)")
        step_slots_serial(active, swarm, noise, params, substeps, lattice.slots)
    elif uses_serial_driver(batch, n, stencil, parallel_threshold):
        step_swarms_serial(active, swarm, noise, params, substeps, bonds, moving)
    elif n >= SPLIT_SWARM_FROM and batch < 4:
        step_split_parallel(active, swarm, noise, params, substeps, bonds, CHUNK, moving)
    else:
        step_swarms_parallel(active, swarm, noise, params, substeps, bonds, moving)
