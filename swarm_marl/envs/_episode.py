"""One swarm's episode, shared by the per-robot and the centralised environment.

This holds what both env classes need around the pure core: the current state, the step count, the
gains applied last, the previous step's force (for the reward's force-change term), input checks,
and the divergence rule. The env classes only translate to and from their APIs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded

from swarm_marl.config import AESFlockConfig
from swarm_marl.core import _kernels, dynamics
from swarm_marl.core.lattice import Lattice, build_lattice
from swarm_marl.core.observations import centralised_image
from swarm_marl.core.rewards import bounded_reward, local_alignment, reward_terms


@dataclass(frozen=True)
class StepOutcome:
    """What one control step produced, for one swarm."""

    team_reward: dict[str, Any]
    """The weighted reward terms and their ``"total"``."""
    local_reward: np.ndarray | None
    """(N,) per-robot rewards when requested, else None."""
    terminated: bool
    truncated: bool
    info: dict[str, Any]


def readonly(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.setflags(write=False)
    return view


class SwarmEpisode:
    """The mutable part of one environment: a batch-of-one swarm state and its bookkeeping."""

    def __init__(self, config: AESFlockConfig) -> None:
        self.config = config
        self.lattice: Lattice = build_lattice(config)
        self.state: dynamics.SwarmState | None = None
        self.steps = 0
        self.ended = False
        self.stiffness = np.ones((1, 1))  # k applied last, (1, 1) or (1, N); unit before the first step
        self.previous_force = 0.0
        self.previous_robot_force = np.zeros(config.n_robots)

    # ----------------------------------------------------------------------------------- reset
    def reset(self, rng: np.random.Generator, options: Mapping[str, Any] | None) -> dict[str, Any]:
        """Start a new episode; ``options`` may set "positions" (N, 2) and "headings" (N,)."""
        state = dynamics.initial_state(self.lattice, self.config, rng)
        options = dict(options or {})
        if "positions" in options or "headings" in options:
            positions = state.positions[0]
            headings = state.headings[0]
            if "positions" in options:
                positions = self._checked_option(options["positions"], "positions", (self.config.n_robots, 2))
            if "headings" in options:
                headings = self._checked_option(options["headings"], "headings", (self.config.n_robots,))
            state = dynamics.make_state(positions[None], headings[None], self.lattice)
        self.state = state
        self.steps = 0
        self.ended = False
        self.stiffness = np.ones((1, 1))
        info = self.metrics_info()
        self.previous_force = info["mean_force"]
        self.previous_robot_force = np.hypot(state.unit_forces[0, :, 0], state.unit_forces[0, :, 1])
        return info

    @staticmethod
    def _checked_option(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
        array = np.array(value, dtype=np.float64)
        if array.shape != shape:
            raise ValueError(f"options[{name!r}] must have shape {shape}, got {array.shape}")
        if not np.isfinite(array).all():
            raise ValueError(f"options[{name!r}] must be finite")
        return array

    # ------------------------------------------------------------------------------------ step
    def check_can_step(self) -> None:
        if self.state is None:
            raise ResetNeeded("Cannot call step() before calling reset()")
        if self.ended:
            raise ResetNeeded("The episode has ended (terminated or truncated); call reset() before step()")

    def clip_actions(self, actions: np.ndarray, names: Sequence[str]) -> tuple[np.ndarray, int]:
        """Reject non-finite actions (naming the robot), clip finite ones into [0, 1]."""
        clipped, n_clipped, bad = _kernels.clip_unit_box(np.ascontiguousarray(actions, dtype=np.float64))
        if bad >= 0:
            row, col = divmod(bad, actions.shape[1])
            raise ValueError(f"action of {names[row]} is not finite: {actions[row].tolist()} (component {col})")
        return clipped, n_clipped

    def advance(
        self, actions: np.ndarray, n_clipped: int, rng: np.random.Generator, want_local_reward: bool = False
    ) -> StepOutcome:
        """One control step with normalised actions (N, 3) or (1, 3) already checked and clipped."""
        config, lattice, state = self.config, self.lattice, self.state
        assert state is not None
        gains = actions[None] * config.action_bounds  # (1, N or 1, 3)
        new_state = dynamics.step(state, gains, lattice, config, rng)
        diverged = bool(dynamics.is_diverged(new_state, lattice, config)[0])
        if diverged and not (np.isfinite(new_state.positions).all() and np.isfinite(new_state.headings).all()):
            new_state = state  # keep the last finite state so no NaN reaches an observation or reward
        self.state = new_state
        self.steps += 1
        self.stiffness = np.ascontiguousarray(gains[..., 0])  # (1, 1) or (1, N)
        info = self.metrics_info()

        # F is measured on the new state at the k just applied, as in the paper.
        preset = config.reward_preset
        force = info["mean_force"]
        mean_action = actions[0] if len(actions) == 1 else actions.mean(axis=0)  # (3,)
        team_reward = reward_terms(force, self.previous_force, info["polarisation"], float(mean_action.sum()) / 3.0, preset)
        local = None
        if want_local_reward:
            robot_force = np.abs(self.stiffness) * np.hypot(new_state.unit_forces[0, :, 0], new_state.unit_forces[0, :, 1])
            local = reward_terms(
                robot_force,
                self.previous_robot_force,
                local_alignment(new_state.headings, lattice)[0],
                actions.mean(axis=-1),
                preset,
            )["total"].reshape(-1)
            local = bounded_reward(local)
            self.previous_robot_force = robot_force
        self.previous_force = force

        truncated = self.steps >= config.max_cycles and not diverged
        self.ended = diverged or truncated
        team_reward["total"] = float(bounded_reward(team_reward["total"]))
        info["reward_terms"] = team_reward
        info["diverged"] = diverged
        info["n_clipped_actions"] = n_clipped
        info["mean_gains"] = (mean_action * config.action_bounds).tolist()
        return StepOutcome(team_reward, local, terminated=diverged, truncated=truncated, info=info)

    # --------------------------------------------------------------------------------- metrics
    def metrics_info(self) -> dict[str, Any]:
        """Cheap swarm-level metrics of the current state, as Python floats (one compiled pass)."""
        state = self.state
        assert state is not None
        summary = _kernels.swarm_summary(
            state.positions, state.headings, state.unit_forces, self.stiffness, self.lattice.bonds, self.lattice.rest_lengths
        )[0]
        info: dict[str, Any] = dict(zip(_kernels.SUMMARY_COLUMNS, summary.tolist()))
        info["step"] = self.steps
        return info

    def image(self) -> np.ndarray:
        """The centralised observation of the current state, (C, side, side) float32."""
        self._require_state()
        state = self.state
        return centralised_image(state.positions, state.headings, self.lattice, self.config.image_channels)[0]

    # ------------------------------------------------------------------------ read-only views
    @property
    def positions(self) -> np.ndarray:
        self._require_state()
        return readonly(self.state.positions[0])

    @property
    def headings(self) -> np.ndarray:
        self._require_state()
        return readonly(self.state.headings[0])

    @property
    def forces(self) -> np.ndarray:
        """(N, 2) spring forces at the gains applied in the last step (unit stiffness before it)."""
        self._require_state()
        forces = self.stiffness.reshape(-1, 1) * self.state.unit_forces[0]
        forces.setflags(write=False)
        return forces

    def _require_state(self) -> None:
        if self.state is None:
            raise ResetNeeded("The environment has no state before reset()")


class SwarmViewsMixin:
    """What both env classes expose the same way: exact-state views, lazy rendering, pickling.

    The class using it sets ``self._episode``, ``self.render_mode`` and ``self._renderer = None``.
    """

    _episode: SwarmEpisode
    render_mode: str | None
    metadata: dict[str, Any]

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) read-only robot positions."""
        return self._episode.positions

    @property
    def headings(self) -> np.ndarray:
        """(N,) read-only headings in (-pi, pi]."""
        return self._episode.headings

    @property
    def forces(self) -> np.ndarray:
        """(N, 2) read-only spring forces at the gains applied in the last step."""
        return self._episode.forces

    @property
    def lattice(self) -> Lattice:
        """The fixed lattice and bond graph."""
        return self._episode.lattice

    def render(self) -> np.ndarray | None:
        """An (H, W, 3) uint8 frame in "rgb_array" mode; draws to a window in "human" mode."""
        if self.render_mode is None:
            from gymnasium.logger import warn

            warn("render() was called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from swarm_marl.envs.rendering import render_swarm  # pygame is imported only here

        self._renderer, frame = render_swarm(self._renderer, self._episode, self.render_mode, self.metadata["render_fps"])
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a window does not pickle; it reopens lazily
        return state
