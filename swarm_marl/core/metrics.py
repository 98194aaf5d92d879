"""Swarm metrics, batch axis first. All are computed from the true, noise-free state.

Each function takes arrays of B swarms and returns one value per swarm, shape (B,), unless it says
otherwise.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components as _csgraph_components
from scipy.spatial import cKDTree

from swarm_marl.core import _kernels
from swarm_marl.core.lattice import Lattice


def polarisation(headings: np.ndarray) -> np.ndarray:
    """(B, N) -> (B,). psi = |(1/N) sum_j exp(i theta_j)| in [0, 1]: 1 when every robot points the same way.

    (The paper writes the bare sum; the mean is what makes psi lie in [0, 1].)
    """
    return _kernels.polarisation(np.ascontiguousarray(headings, dtype=np.float64))


def mean_force_magnitude(forces: np.ndarray, stiffness: np.ndarray | None = None) -> np.ndarray:
    """F = (1/N) sum_i |k_i f_i| for forces (B, N, 2) and stiffness k (B, N) or (B, 1) (default 1).

    The paper's literal F_g = (1/N)|sum_i f_i| is identically zero for symmetric springs; the mean
    magnitude is the quantity that carries signal. Pass the unit-stiffness forces with the applied k for
    the force at the applied gains, or without k for the gain-independent measure.
    """
    forces = np.ascontiguousarray(forces, dtype=np.float64)
    if stiffness is None:
        stiffness = np.ones((forces.shape[0], 1))
    stiffness = np.ascontiguousarray(stiffness, dtype=np.float64).reshape(forces.shape[0], -1)
    return _kernels.mean_force_magnitude(forces, stiffness)


def swarm_summary(positions: np.ndarray, headings: np.ndarray, unit_forces: np.ndarray, stiffness: np.ndarray,
                  lattice: Lattice) -> np.ndarray:
    """(B, 5): polarisation, mean force at the gains ``stiffness`` ((B, 1) or (B, N)) and at unit
    stiffness, mean |strain| and radius of gyration in one pass (``SUMMARY_COLUMNS``): the per-step
    summary the engine reports, a non-finite metric reported as ``METRIC_BOUND``."""
    return _kernels.swarm_summary(positions, headings, unit_forces, np.ascontiguousarray(stiffness, dtype=np.float64),
                                  lattice.bonds, lattice.rest_lengths)


#: The columns of :func:`swarm_summary`.
SUMMARY_COLUMNS = _kernels.SUMMARY_COLUMNS
#: What a summary metric that overflowed reports instead (every metric is a magnitude >= 0).
METRIC_BOUND = _kernels.METRIC_BOUND


def bond_strains(positions: np.ndarray, lattice: Lattice) -> np.ndarray:
    """(B, E) strain (|r_ij| - l_ij) / l_ij of every bond."""
    offsets = positions[:, lattice.bonds[:, 0]] - positions[:, lattice.bonds[:, 1]]
    return (np.linalg.norm(offsets, axis=-1) - lattice.rest_lengths) / lattice.rest_lengths


def mean_abs_strain(positions: np.ndarray, lattice: Lattice) -> np.ndarray:
    """Mean over bonds of |strain|: 0 for the nominal lattice, independent of the gains."""
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    return _kernels.mean_abs_strain(positions, lattice.bonds, lattice.rest_lengths)


def milling_order(positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """O_r = (1/N) |sum_i n_i x u_i| with u_i the unit vector from the centroid to robot i.

    1 for a swarm circling its centroid in one sense, about 0 for a translating flock. A robot
    exactly at the centroid contributes 0.
    """
    centred = positions - positions.mean(axis=-2, keepdims=True)
    radius = np.linalg.norm(centred, axis=-1)
    safe = np.where(radius > 0.0, radius, 1.0)
    cross = (np.cos(headings) * centred[..., 1] - np.sin(headings) * centred[..., 0]) / safe
    return np.abs(np.where(radius > 0.0, cross, 0.0).mean(axis=-1))


def radius_of_gyration(positions: np.ndarray) -> np.ndarray:
    """R_g = sqrt((1/N) sum_i |x_i - x_c|^2)."""
    return _kernels.radius_of_gyration(np.ascontiguousarray(positions, dtype=np.float64))


def connected_components(
    positions: np.ndarray, cutoff: float, mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Components of the proximity graph (edge when |x_i - x_j| < cutoff).

    Returns (number of components (B,) int64, largest-component fraction (B,) float64). Uses a
    k-d tree per swarm, so it is O(N log N) in the number of robots. ``mask`` (B, N) bool,
    optional: the graph of the robots in it only (the survivors of robot failures), the fraction
    of them; a swarm with none has 0 components and fraction 0.
    """
    counts, fractions = [], []
    for b, swarm in enumerate(np.asarray(positions)):
        if mask is not None:
            swarm = swarm[np.asarray(mask)[b]]
            if len(swarm) == 0:
                counts.append(0)
                fractions.append(0.0)
                continue
        n = swarm.shape[0]
        pairs = cKDTree(swarm).query_pairs(r=np.nextafter(cutoff, 0.0), output_type="ndarray")
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        count, labels = _csgraph_components(graph, directed=False)
        counts.append(count)
        fractions.append(np.bincount(labels).max() / n)
    return np.asarray(counts, dtype=np.int64), np.asarray(fractions, dtype=np.float64)


def min_pairwise_distance(positions: np.ndarray) -> np.ndarray:
    """Smallest distance between any two robots of a swarm (k-d tree nearest neighbour)."""
    result = []
    for swarm in np.asarray(positions):
        distance, _ = cKDTree(swarm).query(swarm, k=2)
        result.append(distance[:, 1].min())
    return np.asarray(result, dtype=np.float64)


def time_to_order(polarisation_series: np.ndarray, threshold: float = 0.95) -> np.ndarray:
    """First index t after which psi stays >= threshold for the rest of the series; -1 if never.

    ``polarisation_series`` is (T,) or (B, T) with index 0 the reset state and index t the state
    after step t; so the result is a number of control steps. A series that ends below the
    threshold has no time to order (-1).
    """
    series = np.atleast_2d(np.asarray(polarisation_series))
    below = series < threshold
    length = series.shape[1]
    # Index of the last sample below the threshold; ordered from the one after it.
    last_below = np.where(below.any(axis=1), length - 1 - np.argmax(below[:, ::-1], axis=1), -1)
    result = np.where(last_below == length - 1, -1, last_below + 1)
    return result if np.ndim(polarisation_series) == 2 else result[0]


def recovery_time(polarisation_series: np.ndarray, failure_step: int, threshold: float = 0.95) -> int:
    """Control steps a swarm takes to recover its polarisation after robots fail at ``failure_step``.

    ``polarisation_series`` (T + 1,): index 0 the reset state, index t the survivors' psi after step
    t. With psi_pre = psi(t_f), the least s >= 1 from which psi(t_f + s) >= ``threshold`` x psi_pre
    holds to the end of the series; 0 if psi never drops below that after t_f; -1 if it is below it
    at the end (never recovers) or the series ends at t_f. ``ValueError`` if t_f is not in the series.
    """
    series = np.asarray(polarisation_series, dtype=np.float64)
    if not 1 <= failure_step < len(series):
        raise ValueError(f"failure_step={failure_step!r} is invalid: expected 1 <= t_f < {len(series)} (the series)")
    after = series[failure_step + 1:]
    if len(after) == 0:
        return -1
    below = after < threshold * series[failure_step]
    if not below.any():
        return 0
    last_below = len(after) - 1 - int(np.argmax(below[::-1]))  # index in ``after``; s = index + 1
    if last_below == len(after) - 1:
        return -1
    return last_below + 2
