"""The compiled kernels' named argument groups: one field order, and the threaded phases kept apart."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import _kernels, build_lattice, dynamics, initial_state, observations
from swarm_marl.core.backends import numba_batched


def test_step_in_place_parameters_are_the_groups_fields_in_their_order() -> None:
    # step_in_place builds the groups as tuple literals from its parameters, so the two orders must agree.
    parameters = list(inspect.signature(numba_batched.step_in_place).parameters)
    groups = numba_batched.SwarmArrays._fields + _kernels.StepNoise._fields
    assert parameters[:len(groups)] == list(groups)


def test_the_prebuilt_groups_hold_their_arrays_by_field() -> None:
    lattice = build_lattice(AESFlockConfig(n_robots=30, lattice="hex").physics)
    slots = _kernels.LatticeSlots(*lattice.slots)
    assert slots.neighbours is lattice.neighbours and slots.rest is lattice.slot_rest_lengths
    assert slots.stiffness is lattice.slot_stiffness and slots.mask is lattice.slot_mask
    assert lattice.slots is lattice.slots and type(lattice.slots) is tuple  # built once, a plain tuple
    stencil = numba_batched.BondStencil(lattice)
    bonds = numba_batched.BondArrays(*stencil.bonds)
    assert bonds.offsets is stencil.offsets and bonds.weights is stencil.weights and bonds.rest is stencil.rest
    bounds = _kernels.ObservationBounds(*observations._BOUNDS)
    assert bounds == (observations.RELATIVE_POSITION_BOUND, *observations.STRAIN_BOUNDS, observations.FORCE_BOUND)


def _state(n: int, batch: int):
    config = AESFlockConfig(n_robots=n, sensing_noise=0.05, heading_noise=0.05, substeps=2).physics
    lattice = build_lattice(config)
    state = initial_state(lattice, config, np.random.default_rng(0), batch)
    noise = dynamics.draw_step_noise(config, np.random.default_rng(1), batch, n)
    gains = np.random.default_rng(2).uniform(0.0, 1.0, (batch, n, 3)) * np.array([2.0, 5.0, 0.2])
    return config, lattice, state, noise, gains


def test_the_threaded_core_driver_runs_its_phases_in_order() -> None:
    # numba would fuse the integrate and force loops (it does not see the arrays inside a group);
    # fused, a robot's force is computed before its neighbours have moved.
    config, lattice, state, noise, gains = _state(400, 2)
    outcomes = []
    for kernel in (_kernels.step_serial, _kernels.step_parallel):
        arrays = _kernels.StepArrays(state.positions.copy(), state.headings.copy(), state.unit_forces.copy(), gains)
        kernel(tuple(arrays), tuple(noise), tuple(dynamics.step_params(config)), config.substeps, lattice.slots)
        outcomes.append(arrays)
    for serial, threaded in zip(*outcomes):
        np.testing.assert_array_equal(serial, threaded)


@pytest.mark.parametrize("split", [False, True])
def test_the_threaded_batched_drivers_equal_the_serial_one(split: bool) -> None:
    n = numba_batched.SPLIT_SWARM_FROM if split else 100
    config, lattice, state, noise, gains = _state(n, 2)
    stencil = numba_batched.BondStencil(lattice)
    active = np.array([True, True])
    outcomes = []
    for threshold in (10**12, 0):
        swarm = numba_batched.SwarmArrays(state.positions.copy(), state.headings.copy(),
                                          _kernels.unit_headings(state.headings), state.unit_forces.copy(), gains)
        numba_batched.step_in_place(*swarm, *noise, dynamics.step_params(config), config.substeps, lattice, stencil,
                                    active, threshold)
        outcomes.append(swarm)
    for serial, threaded in zip(*outcomes):
        np.testing.assert_array_equal(serial, threaded)
