"""B swarms in one set of arrays, with the episode rules of ``swarm_marl.envs._episode`` per swarm.

:class:`BatchedSwarms` is what the vector environments share: the state of B swarms as (B, N, ...)
arrays stepped in place by one kernel call, per-swarm step counts, last gains and previous force,
and per-swarm reset. Every formula comes from :mod:`swarm_marl.core` (the step kernels through
``core.backends.numba_batched``, ``_kernels.swarm_summary``, ``_kernels.centralised_image``,
``_kernels.diverged``, ``core.rewards.reward_terms`` and ``local_alignment``, the observation
kernels); this module only applies them to many swarms and keeps the bookkeeping that
``SwarmEpisode`` keeps for one.

Randomness and seeds. ``rng_mode="per_swarm"`` (default): swarm b owns a ``np.random.Generator``
made exactly as a single env makes its own, ``gymnasium.utils.seeding.np_random(seed_b)``, and
draws from it what a single env would draw, in the same order (reset: jitter, headings, then the
observation noise of the per-robot env; step: sensing-noise angles, heading noise, observation
noise). A vector seed ``s`` gives swarm b the seed ``s + b``, as Gymnasium's ``SyncVectorEnv`` and
SB3's ``DummyVecEnv`` do; so swarm b equals a single env reset with ``seed=s + b`` and reset
without a seed after each of its episodes, bit for bit. The price, only when noise is on, is one
small generator call per swarm and step. ``rng_mode="shared"``: one generator draws the noise of
all swarms in one call, (substeps, B, N); reproducible under the vector seed, but not equal to
single envs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import _kernels, dynamics
from swarm_marl.core.backends import numba_batched
from swarm_marl.core.lattice import Lattice, build_lattice
from swarm_marl.core.observations import (
    ZSCORE_EPSILON,
    image_bound,
    local_observations_with_noise,
    sensing_noise_scale,
)
from swarm_marl.core.rewards import REWARD_TERMS, local_alignment, reward_terms

RNG_MODES = ("per_swarm", "shared")
SeedLike = int | Sequence[int | None] | None


def swarm_seeds(seed: SeedLike, num_swarms: int) -> list[int | None]:
    """Per-swarm seeds: None -> fresh entropy each; int s -> s, s + 1, ...; a sequence as given."""
    if seed is None:
        return [None] * num_swarms
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [int(seed) + b for b in range(num_swarms)]
    seeds = list(seed)
    if len(seeds) != num_swarms:
        raise ValueError(f"seed must be None, an int or {num_swarms} seeds; got {len(seeds)} seeds")
    return seeds


class BatchedSwarms:
    """The mutable state of B swarms of one configuration, stepped together in place.

    Arrays (read them, do not write them): ``positions`` (B, N, 2), ``headings`` (B, N),
    ``unit_forces`` (B, N, 2), ``stiffness`` (B, 1) or (B, N) (the k applied last; 1 after a reset),
    ``previous_force`` (B,), ``steps`` (B,) int64. ``per_robot_gains`` chooses between one set of
    gains per swarm (centralised) and one per robot.
    """

    def __init__(
        self,
        config: AESFlockConfig,
        num_swarms: int,
        *,
        per_robot_gains: bool = False,
        rng_mode: str = "per_swarm",
        parallel_threshold: int | None = None,
    ) -> None:
        if isinstance(num_swarms, bool) or not isinstance(num_swarms, (int, np.integer)) or num_swarms < 1:
            raise ValueError(f"num_swarms={num_swarms!r} is invalid: expected an integer >= 1")
        if rng_mode not in RNG_MODES:
            raise ValueError(f"rng_mode={rng_mode!r} is invalid: expected one of {RNG_MODES}")
        self.config = config
        self.num_swarms = int(num_swarms)
        self.per_robot_gains = per_robot_gains
        self.rng_mode = rng_mode
        self.parallel_threshold = parallel_threshold
        self.lattice: Lattice = build_lattice(config)
        self.stencil = numba_batched.BondStencil(self.lattice)
        self.params = dynamics.step_params(config)
        self.action_bounds = config.action_bounds
        b, n = self.num_swarms, config.n_robots
        self.positions = np.zeros((b, n, 2))
        self.headings = np.zeros((b, n))
        self.unit_headings = np.zeros((b, n, 2))  # cos/sin cache of the headings
        self.unit_forces = np.zeros((b, n, 2))
        self.stiffness = np.ones((b, n if per_robot_gains else 1))
        self.previous_force = np.zeros(b)
        self.previous_robot_force = np.zeros((b, n))
        self.steps = np.zeros(b, dtype=np.int64)
        self.has_state = np.zeros(b, dtype=bool)
        self._backup = [np.empty_like(a) for a in (self.positions, self.headings, self.unit_headings, self.unit_forces)]
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(b)]
        self.shared_rng: np.random.Generator = seeding.np_random(None)[0]
        self._noise_scale = sensing_noise_scale(config.sensing_noise, config.substep_length)
        self._divergence_radius = config.divergence_factor * self.lattice.nominal_radius_of_gyration

    # ------------------------------------------------------------------------------ reset
    def seed(self, seed: SeedLike) -> None:
        """Re-seed the generators (per swarm: s + b; shared: s)."""
        if self.rng_mode == "shared":
            first = swarm_seeds(seed, self.num_swarms)[0]
            self.shared_rng = seeding.np_random(first)[0]
        else:
            for b, s in enumerate(swarm_seeds(seed, self.num_swarms)):
                self.rngs[b] = seeding.np_random(s)[0]

    def reset(
        self,
        mask: np.ndarray | None = None,
        seeds: Sequence[int | None] | None = None,
        positions: np.ndarray | None = None,
        headings: np.ndarray | None = None,
    ) -> np.ndarray:
        """Start new episodes in the swarms of ``mask`` (default all); returns their indices.

        ``seeds`` (one per swarm, None keeps that swarm's generator) re-seed before drawing.
        ``positions`` (N, 2) or (B, N, 2) and ``headings`` (N,) or (B, N) set exact states, as the
        single envs' reset options do (the random start is still drawn first, as there).
        """
        config, lattice, n = self.config, self.lattice, self.config.n_robots
        index = np.arange(self.num_swarms) if mask is None else np.flatnonzero(mask)
        if seeds is not None:
            if self.rng_mode == "shared":
                if seeds[0] is not None:
                    self.shared_rng = seeding.np_random(seeds[0])[0]
            else:
                for b in index:
                    if seeds[b] is not None:
                        self.rngs[b] = seeding.np_random(seeds[b])[0]
        exact_positions = _checked_option(positions, "positions", (n, 2), self.num_swarms)
        exact_headings = _checked_option(headings, "headings", (n,), self.num_swarms)
        if self.rng_mode == "shared":
            drawn = dynamics.initial_state(lattice, config, self.shared_rng, len(index))
            new_positions, new_headings = drawn.positions, drawn.headings
        else:
            new_positions = np.empty((len(index), n, 2))
            new_headings = np.empty((len(index), n))
            for row, b in enumerate(index):
                drawn = dynamics.initial_state(lattice, config, self.rngs[b], 1)
                new_positions[row], new_headings[row] = drawn.positions[0], drawn.headings[0]
        if exact_positions is not None:
            new_positions = exact_positions[index]
        if exact_headings is not None:
            new_headings = exact_headings[index]
        state = dynamics.make_state(new_positions, new_headings, lattice)
        self.positions[index] = state.positions
        self.headings[index] = state.headings
        self.unit_forces[index] = state.unit_forces
        active = np.zeros(self.num_swarms, dtype=bool)
        active[index] = True
        numba_batched.unit_headings_into(self.headings, active, self.unit_headings)
        self.stiffness[index] = 1.0
        self.steps[index] = 0
        self.has_state[index] = True
        summary = self.summary(index)
        self.previous_force[index] = summary[:, 1]
        if self.per_robot_gains:
            self.previous_robot_force[index] = np.hypot(state.unit_forces[..., 0], state.unit_forces[..., 1])
        return index

    # ------------------------------------------------------------------------------- step
    def step(
        self, actions: np.ndarray, active: np.ndarray | None = None, want_local_reward: bool = False
    ) -> dict[str, Any]:
        """One control step of the swarms in ``active`` (default all) with normalised actions.

        ``actions``: (B, 3) for one set of gains per swarm, (B, N, 3) per robot; non-finite values
        raise ``ValueError`` before anything changes; finite ones are clipped into [0, 1].
        Returns arrays over all B swarms (rows of inactive swarms are meaningless): "summary"
        (B, 5) in ``_kernels.SUMMARY_COLUMNS`` order, "reward_terms" (dict of (B,)), "terminated"
        (= diverged) and "truncated" (B,) bool, "n_clipped_actions" (B,), "mean_action" (B, 3),
        and "local_reward" (B, N) when asked.
        """
        config, batch, n = self.config, self.num_swarms, self.config.n_robots
        if active is None:
            active = np.ones(batch, dtype=bool)
        if not self.has_state[active].all():
            from gymnasium.error import ResetNeeded

            raise ResetNeeded("Cannot step a swarm before it has been reset")
        shape = (batch, n, 3) if self.per_robot_gains else (batch, 3)
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        if actions.shape != shape:
            raise ValueError(f"actions must have shape {shape}, got {actions.shape}")
        clipped, _, bad = _kernels.clip_unit_box(actions)
        if bad >= 0:
            where = np.unravel_index(bad, shape)
            robot = f", robot {where[1]}" if self.per_robot_gains else ""
            row = actions[where[:-1]]
            raise ValueError(f"action of swarm {where[0]}{robot} is not finite: {row.tolist()} (component {where[-1]})")
        n_clipped = np.count_nonzero(clipped != actions, axis=tuple(range(1, actions.ndim)))
        gains_input = clipped if self.per_robot_gains else clipped[:, None, :]
        gains = gains_input * self.action_bounds  # (B, 1 or N, 3), as the single env's actions[None] * bounds

        angles, eps = self._step_noise(active)
        for backup, array in zip(self._backup, (self.positions, self.headings, self.unit_headings, self.unit_forces)):
            np.copyto(backup, array)
        numba_batched.step_in_place(
            self.positions, self.headings, self.unit_headings, self.unit_forces, gains, angles, eps, self.params,
            config.substeps, self.lattice, self.stencil, active, self.parallel_threshold,
        )
        diverged = _kernels.diverged(self.positions, self.headings, self._divergence_radius) & active
        if diverged.any():
            blown = np.flatnonzero(diverged & ~(
                np.isfinite(self.positions).all(axis=(1, 2)) & np.isfinite(self.headings).all(axis=1)))
            for backup, array in zip(self._backup, (self.positions, self.headings, self.unit_headings, self.unit_forces)):
                array[blown] = backup[blown]  # keep the last finite state, as the single env does
        everyone = bool(active.all())
        if everyone:
            self.steps += 1
            self.stiffness[...] = gains[:, :, 0]
        else:
            self.steps[active] += 1
            self.stiffness[active] = gains[active, :, 0]
        summary = self.summary()
        force = summary[:, 1]
        mean_action = clipped.mean(axis=1) if self.per_robot_gains else clipped  # (B, 3)
        terms = reward_terms(force, self.previous_force, summary[:, 0], mean_action.sum(axis=1) / 3.0,
                             config.reward_preset)
        outcome: dict[str, Any] = {}
        if want_local_reward:
            robot_force = np.abs(self.stiffness) * np.hypot(self.unit_forces[..., 0], self.unit_forces[..., 1])
            outcome["local_reward"] = reward_terms(
                robot_force, self.previous_robot_force, local_alignment(self.headings, self.lattice),
                clipped.mean(axis=-1), config.reward_preset)["total"]
            self.previous_robot_force[active] = robot_force[active]
        if everyone:
            self.previous_force[...] = force
        else:
            self.previous_force[active] = force[active]
        truncated = (self.steps >= config.max_cycles) & ~diverged & active
        outcome.update(
            summary=summary,
            reward_terms=terms,
            terminated=diverged,
            truncated=truncated,
            n_clipped_actions=n_clipped,
            mean_action=mean_action,
        )
        return outcome

    def _step_noise(self, active: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        config, batch, n = self.config, self.num_swarms, self.config.n_robots
        if config.sensing_noise == 0.0 and config.heading_noise == 0.0:
            return None, None
        if self.rng_mode == "shared":
            return dynamics.draw_step_noise(config, self.shared_rng, batch, n)
        shape = (config.substeps, batch, n)
        angles = np.zeros(shape) if config.sensing_noise > 0.0 else None
        eps = np.zeros(shape) if config.heading_noise > 0.0 else None
        for b in np.flatnonzero(active):
            a, e = dynamics.draw_step_noise(config, self.rngs[b], 1, n)
            if angles is not None:
                angles[:, b] = a[:, 0]
            if eps is not None:
                eps[:, b] = e[:, 0]
        return angles, eps

    # ------------------------------------------------------------------------ observations
    def summary(self, index: np.ndarray | None = None) -> np.ndarray:
        """(B, 5) or (len(index), 5): ``_kernels.swarm_summary`` at the gains applied last."""
        if index is None:
            return _kernels.swarm_summary(self.positions, self.headings, self.unit_forces, self.stiffness,
                                          self.lattice.bonds, self.lattice.rest_lengths)
        return _kernels.swarm_summary(self.positions[index], self.headings[index], self.unit_forces[index],
                                      self.stiffness[index], self.lattice.bonds, self.lattice.rest_lengths)

    def centralised_images(self) -> np.ndarray:
        """(B, C, side, side) float32, the paper's image of every swarm."""
        config, lattice = self.config, self.lattice
        flat = _kernels.centralised_image(self.positions, self.headings, config.image_channels, lattice.side**2,
                                          ZSCORE_EPSILON, image_bound(config.n_robots))
        return flat.reshape(self.num_swarms, config.image_channels, lattice.side, lattice.side)

    def local_observations(self, index: np.ndarray | None = None) -> np.ndarray:
        """(B, N, 6D + 2) float32; draws each swarm's sensing noise from its own generator.

        ``index``: the swarms whose generators draw (the others' observations are computed but
        meaningless); default all.
        """
        batch, n = self.num_swarms, self.config.n_robots
        angles = None
        if self._noise_scale > 0.0:
            if self.rng_mode == "shared":
                angles = self.shared_rng.uniform(-np.pi, np.pi, size=(batch, n))
            else:
                angles = np.zeros((batch, n))
                for b in range(batch) if index is None else index:
                    angles[b] = self.rngs[b].uniform(-np.pi, np.pi, size=(1, n))[0]
        return local_observations_with_noise(self.positions, self.headings, self.unit_forces, self.lattice,
                                             self._noise_scale, angles)

    def metrics_columns(self, summary: np.ndarray) -> dict[str, np.ndarray]:
        """The single env's per-step metric infos as (B,) arrays."""
        columns = {name: summary[:, c] for c, name in enumerate(_kernels.SUMMARY_COLUMNS)}
        columns["step"] = self.steps.copy()
        return columns


def _checked_option(value: Any, name: str, shape: tuple[int, ...], batch: int) -> np.ndarray | None:
    """An exact-state option as a (B, *shape) array, validated like the single env's options."""
    if value is None:
        return None
    array = np.array(value, dtype=np.float64)
    if array.shape == shape:
        array = np.broadcast_to(array, (batch,) + shape)
    if array.shape != (batch,) + shape:
        raise ValueError(f"options[{name!r}] must have shape {shape} or {(batch,) + shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"options[{name!r}] must be finite")
    return array


__all__ = ["REWARD_TERMS", "RNG_MODES", "BatchedSwarms", "swarm_seeds"]
