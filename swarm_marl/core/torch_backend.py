"""The AES core in torch, batched over swarms, for GPUs. Optional: import it only where torch is installed.

Same maths, same shapes and conventions as :mod:`swarm_marl.core` (positions (B, N, 2), headings
(B, N), unit-stiffness forces (B, N, 2), gains (B, 1 or N, 3), noise (substeps, B, N)); ``device``
and ``dtype`` choose where and how it runs (float64 on CPU for parity, float32 allowed on GPU).

How the maths stays one definition. The numba core is a set of per-robot scalar loops; torch needs
the same maths vectorised over (B, N, D) (D neighbour slots). The pure-arithmetic formulas are
literally shared: the spring law, the turn rate and the speed are the core's own Python functions
(``_kernels._spring_pull.py_func``, ``_turn_rate.py_func``, ``_speed.py_func``), which numba compiles
for scalars and which run unchanged on tensors here. What cannot be shared is the looping, the
clipping and the gathers, written here as tensor operations; the parity tests
(``tests/test_torch_backend.py``) hold every function to the numba core, step by step over 100
steps with noise off and with one shared noise stream, which is the guarantee. Tolerances: float64
on CPU agrees to 1e-11 - 1e-10 after 100 steps from a disordered start (measured; rounding
differences of torch's vectorised cos/sin and sums against libm and sequential loops, amplified
about 100x per 100 steps by the chaotic disordered phase; the tests allow 1e-9); float32 to about
1e-4 in positions over a few steps.

The forces gather each robot's D slots (no scatter), so they are deterministic on a GPU too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch

from swarm_marl.core import _kernels, dynamics
from swarm_marl.core.lattice import Lattice
from swarm_marl.core.observations import (
    FORCE_BOUND,
    RELATIVE_POSITION_BOUND,
    STRAIN_BOUNDS,
    ZSCORE_EPSILON,
    image_bound,
    local_observation_size,
    sensing_noise_scale,
)
from swarm_marl.core.params import PhysicsConfig

_spring_pull = _kernels._spring_pull.py_func
_turn_rate = _kernels._turn_rate.py_func
_speed = _kernels._speed.py_func


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap to (-pi, pi], as :func:`swarm_marl.core.dynamics.wrap_angle`."""
    return angle - 2.0 * math.pi * torch.ceil((angle - math.pi) / (2.0 * math.pi))


@dataclass(frozen=True, eq=False)
class TorchState:
    """B swarms on one device: positions (B, N, 2), headings (B, N), unit_forces (B, N, 2)."""

    positions: torch.Tensor
    headings: torch.Tensor
    unit_forces: torch.Tensor

    def numpy(self) -> dynamics.SwarmState:
        """The state as the numba core's :class:`~swarm_marl.core.dynamics.SwarmState` (float64, host)."""
        return dynamics.SwarmState(*(t.detach().cpu().double().numpy().copy() for t in
                                     (self.positions, self.headings, self.unit_forces)))


class Configured(Protocol):
    """What the torch core reads of a configuration (``swarm_marl.config.AESFlockConfig`` has both)."""

    @property
    def physics(self) -> PhysicsConfig: ...

    @property
    def image_channels(self) -> int: ...


class TorchCore:
    """One lattice and configuration on a torch device; the core's functions as methods on tensors.

    ``config``: the physics and the image's channel count, e.g. an ``AESFlockConfig``.
    """

    def __init__(self, lattice: Lattice, config: Configured, device: str | torch.device | None = None,
                 dtype: torch.dtype = torch.float64) -> None:
        self.lattice, self.config = lattice, config.physics
        self.image_channels = config.image_channels
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.dtype = dtype

        def tensor(array: np.ndarray, dtype: torch.dtype | None = None) -> torch.Tensor:
            return torch.tensor(np.array(array), dtype=dtype or self.dtype, device=self.device)

        self.neighbours = tensor(lattice.neighbours, torch.long)
        self.slot_rest = tensor(lattice.slot_rest_lengths)
        self.slot_stiffness = tensor(lattice.slot_stiffness)
        self.slot_mask = tensor(lattice.slot_mask, torch.bool)
        self.bonds = tensor(lattice.bonds, torch.long)
        self.rest_lengths = tensor(lattice.rest_lengths)
        self.nominal_positions = tensor(lattice.nominal_positions)
        params = dynamics.step_params(self.config)
        self.h, self.v0, self.sensing_scale, self.heading_scale = (params.h, params.v0, params.sensing_scale,
                                                                   params.heading_scale)
        self.max_speed, self.max_turn_rate = params.max_speed, params.max_turn_rate
        self.semi_implicit = params.semi_implicit > 0.0
        self.divergence_radius = self.config.divergence_factor * lattice.nominal_radius_of_gyration

    # ------------------------------------------------------------------------- state
    def from_numpy(self, state: dynamics.SwarmState) -> TorchState:
        def tensor(array: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(np.ascontiguousarray(array), dtype=self.dtype, device=self.device)

        return TorchState(tensor(state.positions), tensor(state.headings), tensor(state.unit_forces))

    def make_state(self, positions: torch.Tensor, headings: torch.Tensor) -> TorchState:
        positions = positions.to(self.device, self.dtype)
        return TorchState(positions, wrap_angle(headings.to(self.device, self.dtype)), self.unit_forces(positions))

    def initial_state(self, batch_size: int, generator: torch.Generator | None = None) -> TorchState:
        """Nominal lattice plus jitter, uniform headings, drawn on the device (not numpy's stream; use
        :meth:`from_numpy` with :func:`swarm_marl.core.dynamics.initial_state` to reproduce it)."""
        shape = (batch_size, self.lattice.n_robots)
        jitter = torch.randn(shape + (2,), generator=generator, device=self.device, dtype=self.dtype)
        headings = math.pi - 2.0 * math.pi * torch.rand(shape, generator=generator, device=self.device,
                                                         dtype=self.dtype)
        return self.make_state(self.nominal_positions + self.config.position_noise * jitter, headings)

    # ------------------------------------------------------------------------ forces
    def unit_forces(self, positions: torch.Tensor) -> torch.Tensor:
        """(B, N, 2) spring forces at unit stiffness: f_i = sum over slots of -pull r, r = x_i - x_j."""
        r = positions[:, :, None, :] - positions[:, self.neighbours, :]  # (B, N, D, 2)
        distance = torch.sqrt(r[..., 0] * r[..., 0] + r[..., 1] * r[..., 1])
        valid = (self.slot_stiffness != 0.0) & (distance > 0.0)
        pull = torch.where(valid, _spring_pull(distance, self.slot_rest, self.slot_stiffness), 0.0)
        return -(pull[..., None] * r).sum(dim=2)

    # -------------------------------------------------------------------------- step
    def draw_noise(self, batch: int, generator: torch.Generator | None = None
                   ) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """Noise of one step drawn on the device: angles U[-pi, pi) and eps N(0, 1), (substeps, B, N)."""
        shape = (self.config.substeps, batch, self.lattice.n_robots)
        kwargs: dict[str, Any] = {"generator": generator, "device": self.device, "dtype": self.dtype}
        angles = (torch.rand(shape, **kwargs) * (2.0 * math.pi) - math.pi) if self.config.sensing_noise > 0 else None
        eps = torch.randn(shape, **kwargs) if self.config.heading_noise > 0 else None
        return angles, eps

    def step(self, state: TorchState, gains: torch.Tensor, sensing_angles: torch.Tensor | None = None,
             heading_eps: torch.Tensor | None = None, generator: torch.Generator | None = None) -> TorchState:
        """One control step, as :func:`swarm_marl.core.dynamics.step`. ``gains`` (B, 1 or N, 3) physical.

        Noise: pass ``sensing_angles`` / ``heading_eps`` (substeps, B, N) to use a given stream (for
        example numpy's, for parity); when a noise is on and its array is not given it is drawn on
        the device from ``generator``.
        """
        config = self.config
        batch = state.positions.shape[0]
        if (config.sensing_noise > 0 and sensing_angles is None) or (config.heading_noise > 0 and heading_eps is None):
            drawn = self.draw_noise(batch, generator)
            sensing_angles = drawn[0] if sensing_angles is None else sensing_angles
            heading_eps = drawn[1] if heading_eps is None else heading_eps
        gains = gains.to(self.device, self.dtype)
        k, beta, alpha = gains[..., 0], gains[..., 1], gains[..., 2]  # (B, 1 or N)
        positions, headings, forces = state.positions, state.headings, state.unit_forces
        for sub in range(config.substeps):
            gx, gy = k * forces[..., 0], k * forces[..., 1]
            if config.sensing_noise > 0:
                assert sensing_angles is not None  # given or drawn above
                angle = sensing_angles[sub].to(self.device, self.dtype)
                gx = gx + self.sensing_scale * torch.cos(angle)
                gy = gy + self.sensing_scale * torch.sin(angle)
            cos, sin = torch.cos(headings), torch.sin(headings)
            turn_rate = _turn_rate(beta, cos, sin, gx, gy)
            if math.isfinite(self.max_turn_rate):
                turn_rate = turn_rate.clamp(-self.max_turn_rate, self.max_turn_rate)
            theta = headings + self.h * turn_rate
            if config.heading_noise > 0:
                assert heading_eps is not None  # given or drawn above
                theta = theta + self.heading_scale * heading_eps[sub].to(self.device, self.dtype)
            if self.semi_implicit:
                cos, sin = torch.cos(theta), torch.sin(theta)
            speed = _speed(self.v0, alpha, cos, sin, gx, gy)
            if math.isfinite(self.max_speed):
                speed = speed.clamp(-self.max_speed, self.max_speed)
            positions = positions + torch.stack([self.h * speed * cos, self.h * speed * sin], dim=-1)
            headings = wrap_angle(theta)
            forces = self.unit_forces(positions)
        return TorchState(positions, headings, forces)

    # ----------------------------------------------------------------------- metrics
    def summary(self, state: TorchState, stiffness: torch.Tensor) -> torch.Tensor:
        """(B, 5) in ``_kernels.SUMMARY_COLUMNS`` order: polarisation, F at the gains, F at k = 1,
        mean absolute bond strain, radius of gyration. ``stiffness`` (B, 1) or (B, N)."""
        positions, headings = state.positions, state.headings
        polarisation = torch.hypot(torch.cos(headings).mean(dim=1), torch.sin(headings).mean(dim=1))
        magnitude = torch.hypot(state.unit_forces[..., 0], state.unit_forces[..., 1])
        force = (stiffness.to(self.device, self.dtype).abs() * magnitude).mean(dim=1)
        offset = positions[:, self.bonds[:, 0]] - positions[:, self.bonds[:, 1]]
        strain = ((torch.hypot(offset[..., 0], offset[..., 1]) - self.rest_lengths).abs() / self.rest_lengths).mean(dim=1)
        centred = positions - positions.mean(dim=1, keepdim=True)
        gyration = torch.sqrt((centred * centred).sum(dim=-1).mean(dim=1))
        return torch.stack([polarisation, force, magnitude.mean(dim=1), strain, gyration], dim=1)

    def is_diverged(self, state: TorchState) -> torch.Tensor:
        """(B,) bool: non-finite state or radius of gyration above the divergence threshold."""
        finite = torch.isfinite(state.positions).all(dim=(1, 2)) & torch.isfinite(state.headings).all(dim=1)
        centred = state.positions - state.positions.mean(dim=1, keepdim=True)
        gyration = torch.sqrt((centred * centred).sum(dim=-1).mean(dim=1))
        return ~(finite & (gyration <= self.divergence_radius))

    # ------------------------------------------------------------------ observations
    def centralised_image(self, state: TorchState, channels: int | None = None) -> torch.Tensor:
        """(B, C, side, side) float32, as :func:`swarm_marl.core.observations.centralised_image`."""
        channels = channels or self.image_channels
        batch, n = state.headings.shape
        side = self.lattice.side
        bound = image_bound(n)

        def zscore(values: torch.Tensor) -> torch.Tensor:
            mean = values.mean(dim=1, keepdim=True)
            std = torch.sqrt(((values - mean) ** 2).mean(dim=1, keepdim=True))
            z = torch.nan_to_num((values - mean) * (1.0 / (std + ZSCORE_EPSILON)), nan=0.0, posinf=0.0, neginf=0.0)
            return z.clamp(-bound, bound)

        if channels == 3:
            planes = [zscore(state.positions[..., 0]), zscore(state.positions[..., 1]), zscore(wrap_angle(state.headings))]
        else:
            planes = [zscore(state.positions[..., 0]), zscore(state.positions[..., 1]),
                      torch.cos(state.headings), torch.sin(state.headings)]
        out = torch.zeros(batch, channels, side * side, dtype=torch.float32, device=self.device)
        out[:, :, :n] = torch.stack(planes, dim=1).to(torch.float32)
        return out.reshape(batch, channels, side, side)

    def local_observations(self, state: TorchState, noise_angles: torch.Tensor | None = None,
                           generator: torch.Generator | None = None) -> torch.Tensor:
        """(B, N, 6 D + 2) float32, as :func:`swarm_marl.core.observations.local_observations`.

        Sensing noise: ``noise_angles`` (B, N) if given, else drawn on the device when D_r > 0.
        """
        positions, headings = state.positions, state.headings
        batch, n = headings.shape
        d = self.lattice.max_degree
        cos, sin = torch.cos(headings), torch.sin(headings)
        delta = positions[:, self.neighbours, :] - positions[:, :, None, :]  # (B, N, D, 2)
        dx, dy = delta[..., 0], delta[..., 1]
        ci, si = cos[:, :, None], sin[:, :, None]
        cj, sj = cos[:, self.neighbours], sin[:, self.neighbours]
        distance = torch.sqrt(dx * dx + dy * dy)
        pb = RELATIVE_POSITION_BOUND
        slots = torch.stack([
            torch.ones_like(dx),
            (ci * dx + si * dy).clamp(-pb, pb),
            (-si * dx + ci * dy).clamp(-pb, pb),
            (cj * ci + sj * si).clamp(-1.0, 1.0),
            (sj * ci - cj * si).clamp(-1.0, 1.0),
            ((distance - self.slot_rest) / self.slot_rest).clamp(*STRAIN_BOUNDS),
        ], dim=-1)
        slots = torch.nan_to_num(slots, nan=0.0) * self.slot_mask[..., None]
        fx, fy = state.unit_forces[..., 0], state.unit_forces[..., 1]
        scale = sensing_noise_scale(self.config.sensing_noise, self.config.substep_length)
        if scale > 0.0:
            if noise_angles is None:
                noise_angles = torch.rand((batch, n), generator=generator, device=self.device,
                                          dtype=self.dtype) * (2.0 * math.pi) - math.pi
            noise_angles = noise_angles.to(self.device, self.dtype)
            fx = fx + scale * torch.cos(noise_angles)
            fy = fy + scale * torch.sin(noise_angles)
        force = torch.stack([(cos * fx + sin * fy).clamp(-FORCE_BOUND, FORCE_BOUND),
                             (-sin * fx + cos * fy).clamp(-FORCE_BOUND, FORCE_BOUND)], dim=-1)
        force = torch.nan_to_num(force, nan=0.0)
        out = torch.cat([slots.reshape(batch, n, 6 * d), force], dim=-1).to(torch.float32)
        assert out.shape[-1] == local_observation_size(d)
        return out


__all__ = ["TorchCore", "TorchState", "wrap_angle"]
