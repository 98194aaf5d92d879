"""Observation functions, batch axis first: the paper's centralised image and per-robot sensing.

Both are clipped into documented finite bounds (the constants below), so an observation is always
inside its space, even for a swarm that has come apart.
"""

from __future__ import annotations

import math

import numpy as np

from swarm_marl.core import _kernels
from swarm_marl.core.lattice import Lattice

#: Bound on the per-robot relative neighbour position (either coordinate, own frame).
RELATIVE_POSITION_BOUND = 1.0e4
#: Bounds on a bond's strain (|r| - l) / l: it cannot fall below -1; clipped above.
STRAIN_BOUNDS = (-1.0, 1.0e3)
#: Bound on each own-frame component of the sensed unit-stiffness force.
FORCE_BOUND = 1.0e4
#: Features per neighbour slot: valid flag, relative x, relative y, cos and sin of relative heading, strain.
SLOT_FEATURES = 6
#: The bounds above as the observation kernels take them (an ``ObservationBounds`` as a plain tuple).
_BOUNDS = tuple(_kernels.ObservationBounds(position=RELATIVE_POSITION_BOUND, strain_low=STRAIN_BOUNDS[0],
                                           strain_high=STRAIN_BOUNDS[1], force=FORCE_BOUND))
#: Added to the standard deviation in the image's z-scoring.
ZSCORE_EPSILON = 1e-6


def local_observation_size(max_degree: int) -> int:
    """Length of one robot's observation: 6 per neighbour slot, then the 2 force components."""
    return SLOT_FEATURES * max_degree + 2


def local_observation_bounds(max_degree: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 vectors of one robot's observation space."""
    slot_low = [0.0, -RELATIVE_POSITION_BOUND, -RELATIVE_POSITION_BOUND, -1.0, -1.0, STRAIN_BOUNDS[0]]
    slot_high = [1.0, RELATIVE_POSITION_BOUND, RELATIVE_POSITION_BOUND, 1.0, 1.0, STRAIN_BOUNDS[1]]
    low = np.array(slot_low * max_degree + [-FORCE_BOUND, -FORCE_BOUND], dtype=np.float32)
    high = np.array(slot_high * max_degree + [FORCE_BOUND, FORCE_BOUND], dtype=np.float32)
    return low, high


def local_observations(
    positions: np.ndarray,
    headings: np.ndarray,
    unit_forces: np.ndarray,
    lattice: Lattice,
    sensing_noise: float,
    substep_length: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """(B, N, 6 D + 2) float32: what each robot senses on board, in its own frame.

    Per neighbour slot s (columns 6s .. 6s+5): valid flag; the neighbour's position relative to the
    robot, rotated into the robot's frame (x along its heading); cos and sin of the neighbour's
    heading minus the robot's; the bond's strain. Padding slots are all zero. Last two columns: the
    robot's sensed force at unit stiffness in its own frame, plus D_r c / sqrt(h) when D_r > 0 (one
    draw of c's angle per robot, (B, N) from U[-pi, pi)). Invariant to translating or rotating the
    whole swarm.
    """
    batch, n = np.shape(headings)
    noise_scale = sensing_noise_scale(sensing_noise, substep_length)
    angles = rng.uniform(-np.pi, np.pi, size=(batch, n)) if noise_scale > 0.0 else None
    return local_observations_with_noise(positions, headings, unit_forces, lattice, noise_scale, angles)


def sensing_noise_scale(sensing_noise: float, substep_length: float) -> float:
    """D_r / sqrt(h), the magnitude of the sensing-noise vector added to an observed force (0 when off)."""
    return sensing_noise / np.sqrt(substep_length) if sensing_noise > 0.0 else 0.0


def local_observations_with_noise(
    positions: np.ndarray,
    headings: np.ndarray,
    unit_forces: np.ndarray,
    lattice: Lattice,
    noise_scale: float,
    noise_angles: np.ndarray | None,
    unit_headings: np.ndarray | None = None,
    present: np.ndarray | None = None,
    observed: np.ndarray | None = None,
) -> np.ndarray:
    """:func:`local_observations` with its random draw given: ``noise_angles`` (B, N) or None when off.

    For callers that draw each swarm's noise from its own generator (the batched episode engine).
    ``unit_headings`` (B, N, 2), optional: cos and sin of ``headings`` when the caller keeps them
    (the batched driver's cache; bitwise the same values), so they are not computed again.
    Failed robots (see ``docs/tasks.md``): ``present`` (B, N) bool, the robots in the bond graph
    (a slot whose neighbour is absent is padding); ``observed`` (B, N) bool, the robots that
    observe (the others' rows are zero). None: every robot.
    """
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    headings = np.ascontiguousarray(headings, dtype=np.float64)
    batch, n = headings.shape
    if unit_headings is None:
        unit_headings = _kernels.unit_headings(headings)
    out = np.empty((batch, n, local_observation_size(lattice.max_degree)), dtype=np.float32)
    big = batch * n >= _kernels.PARALLEL_THRESHOLD
    kernel = _kernels.observe_parallel if big else _kernels.observe_serial
    kernel(positions, unit_headings, np.ascontiguousarray(unit_forces, dtype=np.float64), lattice.slots, noise_angles,
           noise_scale, _BOUNDS, out, observed, present)
    return out


_FLOAT64 = np.dtype(np.float64)


def _c_float64(array: np.ndarray) -> np.ndarray:
    """``array`` as C-contiguous float64: itself when it is one (a cheaper check than
    ``np.ascontiguousarray``'s, on the per-step path of the vector envs)."""
    if type(array) is np.ndarray and array.dtype is _FLOAT64 and array.flags.c_contiguous:
        return array
    return np.ascontiguousarray(array, dtype=np.float64)


def image_bound(n_robots: int) -> float:
    """Bound of the z-scored image: |z| <= sqrt(N - 1) for a population standard deviation."""
    # math.sqrt and np.sqrt are both correctly rounded (IEEE 754), so the bound is the same bits;
    # math's costs tens of nanoseconds, numpy's on a Python int about 2 us (it is called every step).
    return math.sqrt(n_robots)


def centralised_image(positions: np.ndarray, headings: np.ndarray, lattice: Lattice, channels: int = 3,
                      members: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(B, C, side, side) float32: the paper's image of the swarm, each robot in its lattice cell.

    ``channels=3``: x, y, theta (wrapped to (-pi, pi]), each z-scored per swarm with its own mean
    and population standard deviation, (c - mean) / (std + 1e-6). ``channels=4``: z-scored x and y,
    then cos theta and sin theta unscaled (already in [-1, 1]; z-scoring them would blow up noise
    once the swarm is aligned). Cells beyond N are zero. Invariant to translating the swarm.
    ``members``: None (every robot), or the robots imaged, (index (B, N) int64, count (B,) int64):
    swarm b's are ``index[b, :count[b]]`` in increasing order, the others ``index[b, count[b]:]``;
    the z-scores run over the members and the others' cells are zero (failed robots).
    """
    if channels not in (3, 4):
        raise ValueError(f"channels={channels!r} is invalid: expected 3 or 4")
    positions, headings = _c_float64(positions), _c_float64(headings)
    batch, n = headings.shape
    index, count = (None, None) if members is None else members
    flat = _kernels.centralised_image(positions, headings, channels, lattice.side**2, ZSCORE_EPSILON, image_bound(n),
                                      index, count)
    return flat.reshape(batch, channels, lattice.side, lattice.side)
