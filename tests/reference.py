"""A slow, deliberately naive AES implementation written from aes-model.md, for parity tests.

Plain Python loops over robots and over the bond list, the `math` module, no numpy arithmetic and
nothing shared with swarm_marl's kernels except the random draws (taken from the same generator in
the documented order), so that a slip in either implementation shows up as a mismatch.
"""

from __future__ import annotations

import math

import numpy as np


def bonds_by_distance(nominal: list[tuple[float, float]], cutoff: float) -> list[tuple[int, int, float]]:
    """Every pair nearer than the cut-off on the nominal lattice, with its rest length (O(N^2))."""
    bonds = []
    for i in range(len(nominal)):
        for j in range(i + 1, len(nominal)):
            distance = math.dist(nominal[i], nominal[j])
            if distance < cutoff:
                bonds.append((i, j, distance))
    return bonds


def spring_forces(positions, bonds, stiffness):
    """f_i = sum_j -(k_i / l_ij)(|r_ij| - l_ij) r_ij / |r_ij|, r_ij = x_i - x_j, k_i robot i's gain."""
    forces = [[0.0, 0.0] for _ in positions]
    for i, j, rest in bonds:
        for a, b in ((i, j), (j, i)):
            rx = positions[a][0] - positions[b][0]
            ry = positions[a][1] - positions[b][1]
            distance = math.hypot(rx, ry)
            if distance == 0.0:
                continue
            magnitude = -(stiffness[a] / rest) * (distance - rest) / distance
            forces[a][0] += magnitude * rx
            forces[a][1] += magnitude * ry
    return forces


def wrap(angle: float) -> float:
    while angle > math.pi:
        angle -= 2.0 * math.pi
    while angle <= -math.pi:
        angle += 2.0 * math.pi
    return angle


def reference_step(positions, headings, gains, bonds, config, rng: np.random.Generator):
    """One control step for one swarm. gains: list of (k, beta, alpha) per robot.

    Random draws follow the documented order: all sensing angles (substeps, 1, N), then all heading
    noise (substeps, 1, N), each only when its strength is > 0.
    """
    n = len(positions)
    h = config.dt / config.substeps
    angles = rng.uniform(-np.pi, np.pi, size=(config.substeps, 1, n)) if config.sensing_noise > 0 else None
    eps = rng.standard_normal((config.substeps, 1, n)) if config.heading_noise > 0 else None
    positions = [list(p) for p in positions]
    headings = list(headings)
    max_speed = math.inf if config.max_speed is None else config.max_speed
    max_turn = math.inf if config.max_turn_rate is None else config.max_turn_rate
    for sub in range(config.substeps):
        forces = spring_forces(positions, bonds, [g[0] for g in gains])
        for i in range(n):
            _, beta, alpha = gains[i]
            gx, gy = forces[i]
            if angles is not None:
                gx += config.sensing_noise / math.sqrt(h) * math.cos(angles[sub, 0, i])
                gy += config.sensing_noise / math.sqrt(h) * math.sin(angles[sub, 0, i])
            old = headings[i]
            across = gx * -math.sin(old) + gy * math.cos(old)  # g . n_perp
            turn = min(max(beta * across, -max_turn), max_turn)
            new = old + h * turn
            if eps is not None:
                new += config.heading_noise * math.sqrt(h) * eps[sub, 0, i]
            direction = new if config.integrator == "semi_implicit" else old
            along = gx * math.cos(direction) + gy * math.sin(direction)
            speed = min(max(config.v0 + alpha * along, -max_speed), max_speed)
            positions[i][0] += h * speed * math.cos(direction)
            positions[i][1] += h * speed * math.sin(direction)
            headings[i] = wrap(new)
    return positions, headings


def reference_polarisation(headings) -> float:
    n = len(headings)
    return math.hypot(sum(math.cos(t) for t in headings) / n, sum(math.sin(t) for t in headings) / n)


def reference_mean_force(forces) -> float:
    return sum(math.hypot(fx, fy) for fx, fy in forces) / len(forces)
