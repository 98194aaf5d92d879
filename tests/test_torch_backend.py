"""The torch backend held to the numba core on CPU (float64), step by step over 100 steps."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="the torch backend is optional; install torch to test it")

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import _kernels, build_lattice, dynamics, initial_state
from swarm_marl.core.observations import centralised_image, local_observations_with_noise
from swarm_marl.core.torch_backend import TorchCore

# Rounding differences (torch's vectorised cos/sin and sums against libm and sequential loops) grow
# about 100x per 100 steps while the swarm is disordered; 1e-9 bounds them over this horizon.
TOL64 = 1e-9

CASES = {
    "noise_off": {"n_robots": 49},
    "shared_noise": {"n_robots": 49, "sensing_noise": 0.1, "heading_noise": 0.1, "substeps": 2},
    "hex_explicit_limits": {"n_robots": 40, "lattice": "hex", "integrator": "explicit", "max_speed": 0.05, "max_turn_rate": 0.3,
                                "heading_noise": 0.05, "image_channels": 4},
}


@pytest.mark.parametrize("name", list(CASES))
def test_torch_step_matches_the_numba_core_for_100_steps(name: str) -> None:
    config = AESFlockConfig(**CASES[name])
    lattice = build_lattice(config)
    core = TorchCore(lattice, config, device="cpu", dtype=torch.float64)
    batch = 4
    state = initial_state(lattice, config, np.random.default_rng(0), batch)
    tstate = core.from_numpy(state)
    rng = np.random.default_rng(1)
    per_robot = name == "hex_explicit_limits"
    worst = 0.0
    for _ in range(100):
        gains = rng.uniform(0, 1, (batch, config.n_robots if per_robot else 1, 3)) * np.array([2.0, 5.0, 0.2])
        noise = np.random.default_rng(rng.integers(2**32))
        angles, eps = dynamics.draw_step_noise(config, np.random.default_rng(noise.bit_generator.seed_seq), batch,
                                               config.n_robots)
        state = dynamics.step(state, gains, lattice, config, noise)  # draws the same stream
        tstate = core.step(tstate, torch.as_tensor(gains),
                           None if angles is None else torch.as_tensor(angles),
                           None if eps is None else torch.as_tensor(eps))
        back = tstate.numpy()
        for ours, theirs in ((back.positions, state.positions), (back.unit_forces, state.unit_forces)):
            worst = max(worst, float(np.abs(ours - theirs).max()))
        heading_error = np.abs(np.angle(np.exp(1j * (back.headings - state.headings)))).max()
        worst = max(worst, float(heading_error))
        assert worst < TOL64, worst
    print(f"{name}: worst deviation over 100 steps {worst:.2e}")
    # observations and metrics of the final state, at the last gains
    stiffness = gains[..., 0]
    np.testing.assert_allclose(
        core.summary(tstate, torch.as_tensor(stiffness)).numpy(),
        _kernels.swarm_summary(state.positions, state.headings, state.unit_forces, np.ascontiguousarray(stiffness),
                               lattice.bonds, lattice.rest_lengths),
        rtol=0, atol=TOL64)
    np.testing.assert_allclose(core.centralised_image(tstate).numpy(),
                               centralised_image(state.positions, state.headings, lattice, config.image_channels),
                               rtol=0, atol=1e-5)  # float32 image of z-scores up to sqrt(N)
    noise_angles = np.random.default_rng(3).uniform(-np.pi, np.pi, (batch, config.n_robots))
    scale = config.sensing_noise / np.sqrt(config.substep_length) if config.sensing_noise > 0 else 0.0
    np.testing.assert_allclose(
        core.local_observations(tstate, torch.as_tensor(noise_angles)).numpy(),
        local_observations_with_noise(state.positions, state.headings, state.unit_forces, lattice, scale,
                                      noise_angles if scale > 0 else None),
        rtol=0, atol=1e-5)
    np.testing.assert_array_equal(core.is_diverged(tstate).numpy(), dynamics.is_diverged(state, lattice, config))


def test_torch_forces_and_state_helpers() -> None:
    config = AESFlockConfig(n_robots=30)
    lattice = build_lattice(config)
    core = TorchCore(lattice, config, dtype=torch.float64)
    state = initial_state(lattice, config, np.random.default_rng(5), 3)
    forces = core.unit_forces(torch.as_tensor(state.positions)).numpy()
    np.testing.assert_allclose(forces, state.unit_forces, rtol=0, atol=1e-13)
    nominal = core.unit_forces(core.nominal_positions[None]).numpy()
    assert np.abs(nominal).max() < 1e-12  # the nominal lattice is stress-free
    drawn = core.initial_state(8, torch.Generator().manual_seed(0))
    assert drawn.positions.shape == (8, 30, 2) and torch.all(drawn.headings <= np.pi)
    assert torch.all(drawn.headings > -np.pi)


def test_float32_stays_close_to_float64() -> None:
    """float32 (the GPU setting): a few steps within 1e-4 of the float64 core."""
    config = AESFlockConfig(n_robots=100)
    lattice = build_lattice(config)
    core = TorchCore(lattice, config, dtype=torch.float32)
    state = initial_state(lattice, config, np.random.default_rng(0), 16)
    tstate = core.from_numpy(state)
    gains = np.array([[[1.0, 2.0, 0.05]]])
    for _ in range(5):
        state = dynamics.step(state, gains, lattice, config, np.random.default_rng(0))
        tstate = core.step(tstate, torch.as_tensor(gains))
    assert tstate.positions.dtype == torch.float32
    np.testing.assert_allclose(tstate.positions.double().numpy(), state.positions, rtol=0, atol=1e-4)
