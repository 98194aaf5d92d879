"""AES dynamics as pure array functions, batch axis first: B swarms x N robots.

The only implementation of the model's physics in swarm_marl; both environments call it, and the
tests hold it to a per-robot loop written from the specification (``docs/tasks.md``). Nothing here imports an RL API or
a renderer. Randomness comes only from the ``np.random.Generator`` passed in.

Shapes: positions (B, N, 2), headings (B, N), forces (B, N, 2), gains (B, N, 3) or anything that
broadcasts to it, e.g. (B, 1, 3) for one set of gains per swarm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_marl.core import _kernels
from swarm_marl.core._kernels import StepNoise
from swarm_marl.core.lattice import Lattice
from swarm_marl.core.params import PhysicsConfig, StepParams


@dataclass(frozen=True, eq=False)
class SwarmState:
    """The state of B swarms. ``unit_forces`` is derived from ``positions`` and cached because
    every step and every metric needs it; build states with :func:`make_state` to keep it consistent.
    """

    positions: np.ndarray
    """(B, N, 2) float64."""
    headings: np.ndarray
    """(B, N) float64, wrapped to (-pi, pi]."""
    unit_forces: np.ndarray
    """(B, N, 2) float64, the spring force on each robot at unit stiffness k = 1."""

    @property
    def batch_size(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_robots(self) -> int:
        return int(self.positions.shape[1])


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    return angle - 2.0 * np.pi * np.ceil((angle - np.pi) / (2.0 * np.pi))


def _driver(serial, parallel, batch: int, n: int):
    return parallel if batch * n >= _kernels.PARALLEL_THRESHOLD else serial


def unit_spring_forces(positions: np.ndarray, lattice: Lattice) -> np.ndarray:
    """Spring force on every robot at unit stiffness: f_i = sum_j -(1/l_ij)(|r_ij| - l_ij) r_ij/|r_ij|.

    ``positions`` (B, N, 2) -> (B, N, 2), with r_ij = x_i - x_j over i's bonds. Multiply by a
    robot's k for the force at gain k. Robots exactly on top of each other exert no force on each
    other (the direction is undefined). Cost O(B N D).
    """
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    assert positions.ndim == 3 and positions.shape[1:] == (lattice.n_robots, 2), positions.shape
    out = np.empty_like(positions)
    kernel = _driver(_kernels.unit_forces_serial, _kernels.unit_forces_parallel, *positions.shape[:2])
    kernel(positions, lattice.neighbours, lattice.slot_rest_lengths, lattice.slot_stiffness, out)
    return out


def make_state(positions: np.ndarray, headings: np.ndarray, lattice: Lattice) -> SwarmState:
    """A consistent state from positions (B, N, 2) and headings (B, N)."""
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    headings = np.ascontiguousarray(wrap_angle(np.asarray(headings, dtype=np.float64)))
    assert positions.ndim == 3 and headings.shape == positions.shape[:2], (positions.shape, headings.shape)
    return SwarmState(positions, headings, unit_spring_forces(positions, lattice))


def initial_state(lattice: Lattice, config: PhysicsConfig, rng: np.random.Generator, batch_size: int = 1) -> SwarmState:
    """The nominal lattice plus Gaussian jitter, headings i.i.d. uniform on (-pi, pi].

    Draw order (part of the task's definition, so that seeds reproduce): the position jitter
    (B, N, 2), then the headings (B, N).
    """
    shape = (batch_size, lattice.n_robots)
    positions = lattice.nominal_positions + config.position_noise * rng.standard_normal(shape + (2,))
    headings = -rng.uniform(-np.pi, np.pi, size=shape)  # -U[-pi, pi) is uniform on (-pi, pi]
    return make_state(positions, headings, lattice)


def step(
    state: SwarmState,
    gains: np.ndarray,
    lattice: Lattice,
    config: PhysicsConfig,
    rng: np.random.Generator,
) -> SwarmState:
    """Advance B swarms by one control step of length dt, in ``config.substeps`` sub-steps of h.

    ``gains`` are physical (k, beta, alpha): shape (B, N, 3) for one set per robot or (B, 1, 3) for
    one set per swarm. Per sub-step, with g_i = k_i f_i + D_r c_i / sqrt(h) the sensed force
    (f_i at unit stiffness, c_i a random unit vector):

        theta_i <- theta_i + h beta_i (g_i . n_i^perp) + D_theta sqrt(h) eps_i
        x_i     <- x_i + h (v0 + alpha_i (g_i . n_i)) n_i

    where n_i is the updated heading ("semi_implicit") or the old one ("explicit"); forces are
    recomputed after every sub-step. The optional ``max_turn_rate`` clips the commanded turn rate
    beta (g . n^perp) and ``max_speed`` clips the speed. Random draws, in this order and only when
    the strength is > 0: the angles of all c, shape (substeps, B, N), from U[-pi, pi); then all
    eps, shape (substeps, B, N), from N(0, 1). The input state is not modified.
    """
    batch, n = state.batch_size, state.n_robots
    if state.positions.shape != (batch, n, 2) or state.headings.shape != (batch, n) or state.unit_forces.shape != (batch, n, 2):
        raise ValueError(
            f"state arrays must be positions (B, N, 2), headings (B, N), unit_forces (B, N, 2); got "
            f"{state.positions.shape}, {state.headings.shape}, {state.unit_forces.shape}"
        )
    gains = np.ascontiguousarray(gains, dtype=np.float64)
    if gains.ndim == 1:
        gains = gains.reshape(1, 1, 3)
    if gains.ndim != 3 or gains.shape[2] != 3 or gains.shape[0] not in (1, batch) or gains.shape[1] not in (1, n):
        raise ValueError(f"gains must have shape (B, N, 3) or (B, 1, 3) for B={batch}, N={n}; got {gains.shape}")
    if gains.shape[0] != batch:
        gains = np.ascontiguousarray(np.broadcast_to(gains, (batch,) + gains.shape[1:]))
    noise = draw_step_noise(config, rng, batch, n)
    params = tuple(step_params(config))  # (a plain tuple: numba types it in C)
    positions = state.positions.copy()
    headings = state.headings.copy()
    unit_forces = state.unit_forces.copy()
    kernel = _driver(_kernels.step_serial, _kernels.step_parallel, batch, n)
    arrays = _kernels.StepArrays(positions=positions, headings=headings, unit_forces=unit_forces, gains=gains)
    kernel(tuple(arrays), tuple(noise), params, config.substeps, lattice.slots)
    return SwarmState(positions, headings, unit_forces)


def draw_step_noise(
    config: PhysicsConfig, rng: np.random.Generator, batch: int, n: int
) -> StepNoise:
    """The random draws of one :func:`step`, in its documented order: sensing-noise angles, then heading noise.

    Each is (substeps, batch, n), or None when that noise is off (a :class:`~swarm_marl.core._kernels.StepNoise`).
    """
    noise_shape = (config.substeps, batch, n)
    angles = rng.uniform(-np.pi, np.pi, size=noise_shape) if config.sensing_noise > 0.0 else None
    eps = rng.standard_normal(noise_shape) if config.heading_noise > 0.0 else None
    return StepNoise(angles, eps)


def step_params(config: PhysicsConfig) -> StepParams:
    """The scalar parameters of the step kernels (:class:`swarm_marl.core.params.StepParams`); the
    kernels take them as a plain tuple (``tuple(step_params(config))``) and name them again."""
    h = config.substep_length
    return StepParams(
        h=h,
        v0=config.v0,
        sensing_scale=config.sensing_noise / np.sqrt(h),
        heading_scale=config.heading_noise * np.sqrt(h),
        max_speed=np.inf if config.max_speed is None else float(config.max_speed),
        max_turn_rate=np.inf if config.max_turn_rate is None else float(config.max_turn_rate),
        semi_implicit=1.0 if config.integrator == "semi_implicit" else 0.0,
    )


def is_diverged(state: SwarmState, lattice: Lattice, config: PhysicsConfig) -> np.ndarray:
    """(B,) bool: a non-finite state, or a radius of gyration above divergence_factor x the lattice's."""
    return _kernels.diverged(state.positions, state.headings, config.divergence_factor * lattice.nominal_radius_of_gyration)
