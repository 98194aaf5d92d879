"""Nominal lattices and their fixed bond graphs.

Bonds are found with a k-d tree, so building a lattice is O(N log N) and the bond storage is linear
in N. Each robot's bonds are also laid out as fixed-width neighbour *slots* (padded to the lattice's
maximum degree): force computation and per-robot observations then gather along the slot axis,
which vectorises over swarms and robots with no scatter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from swarm_marl.core._kernels import LatticeSlots
from swarm_marl.core.params import PhysicsConfig


@dataclass(frozen=True, eq=False)
class Lattice:
    """The fixed geometry of one swarm: nominal positions, bonds and neighbour slots.

    Shapes: N robots, E bonds, D = maximum degree (8 on the square lattice, 6 on the hex one).
    """

    nominal_positions: np.ndarray
    """(N, 2) float64, robot i's place on the nominal lattice."""
    cells: np.ndarray
    """(N, 2) int64, robot i's (row, col) cell in the centralised image: (i // side, i % side)."""
    side: int
    """Side of the image grid, ceil(sqrt N)."""
    bonds: np.ndarray
    """(E, 2) int64, each bonded pair once, i < j."""
    rest_lengths: np.ndarray
    """(E,) float64, nominal distance of each bond."""
    neighbours: np.ndarray
    """(N, D) int64, robot i's bonded neighbours; padding slots point at i itself."""
    slot_rest_lengths: np.ndarray
    """(N, D) float64, rest length of each slot's bond (1.0 in padding slots, never used)."""
    slot_mask: np.ndarray
    """(N, D) bool, True where the slot holds a real bond."""
    slot_stiffness: np.ndarray
    """(N, D) float64, mask / rest length: the unit-stiffness spring weight 1 / l_ij, 0 in padding."""
    nominal_radius_of_gyration: float
    """Radius of gyration of the nominal lattice, the scale for the divergence test."""

    @property
    def n_robots(self) -> int:
        return int(self.nominal_positions.shape[0])

    @property
    def max_degree(self) -> int:
        return int(self.neighbours.shape[1])

    @cached_property
    def slots(self) -> tuple[np.ndarray, ...]:
        """The neighbour slots as the kernels take them: a :class:`~swarm_marl.core._kernels.LatticeSlots`
        as a plain tuple (numba types a plain tuple in C, a NamedTuple slowly), built once."""
        return tuple(LatticeSlots(self.neighbours, self.slot_rest_lengths, self.slot_stiffness, self.slot_mask))


def nominal_positions(n_robots: int, kind: str, spacing: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Positions filled row by row on a grid of side ceil(sqrt N), their image cells, and the side.

    Square: robot i at ((i % side) * l0, (i // side) * l0). Hex: odd rows shifted by l0 / 2 and rows
    l0 * sqrt(3) / 2 apart, so that every interior robot has six neighbours at distance l0.
    """
    side = math.isqrt(n_robots - 1) + 1
    index = np.arange(n_robots)
    row, col = index // side, index % side
    if kind == "square":
        x, y = col * spacing, row * spacing
    elif kind == "hex":
        x, y = (col + 0.5 * (row % 2)) * spacing, row * spacing * math.sqrt(3.0) / 2.0
    else:
        raise ValueError(f"lattice={kind!r} is invalid: expected one of ('square', 'hex')")
    positions = np.stack([x, y], axis=-1).astype(np.float64)
    return positions, np.stack([row, col], axis=-1).astype(np.int64), side


def build_lattice(config: PhysicsConfig) -> Lattice:
    """Build the nominal lattice and its bond graph; raises ``ValueError`` if a robot has no bond."""
    positions, cells, side = nominal_positions(config.n_robots, config.lattice, config.spacing)
    pairs = cKDTree(positions).query_pairs(r=config.cutoff, output_type="ndarray")
    pairs = np.sort(pairs.astype(np.int64), axis=1)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    rest = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)

    n = config.n_robots
    degree = np.bincount(pairs.ravel(), minlength=n)
    if degree.min() == 0:
        lonely = np.flatnonzero(degree == 0)[:10].tolist()
        raise ValueError(
            f"cutoff={config.cutoff!r} is invalid: robots {lonely} have no bond on the {config.lattice} "
            f"lattice with spacing={config.spacing}; expected a cut-off above the nearest-neighbour distance"
        )
    max_degree = int(degree.max())

    # Each bond appears in both robots' slot lists; within a robot, slots are ordered by neighbour
    # index, which is a fixed function of the topology (so invariant under moving the swarm).
    ends = np.concatenate([pairs, pairs[:, ::-1]])
    lengths = np.concatenate([rest, rest])
    order = np.lexsort((ends[:, 1], ends[:, 0]))
    ends, lengths = ends[order], lengths[order]
    first = np.searchsorted(ends[:, 0], np.arange(n))
    slot = np.arange(len(ends)) - first[ends[:, 0]]

    neighbours = np.repeat(np.arange(n)[:, None], max_degree, axis=1)
    slot_rest = np.ones((n, max_degree))
    mask = np.zeros((n, max_degree), dtype=bool)
    neighbours[ends[:, 0], slot] = ends[:, 1]
    slot_rest[ends[:, 0], slot] = lengths
    mask[ends[:, 0], slot] = True

    centred = positions - positions.mean(axis=0)
    for array in (positions, cells, pairs, rest, neighbours, slot_rest, mask):
        array.setflags(write=False)
    stiffness = np.where(mask, 1.0 / slot_rest, 0.0)
    stiffness.setflags(write=False)
    return Lattice(
        nominal_positions=positions,
        cells=cells,
        side=side,
        bonds=pairs,
        rest_lengths=rest,
        neighbours=neighbours,
        slot_rest_lengths=slot_rest,
        slot_mask=mask,
        slot_stiffness=stiffness,
        nominal_radius_of_gyration=float(np.sqrt((centred**2).sum(axis=1).mean())),
    )
