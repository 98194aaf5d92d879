"""
# AES Flock (per-robot)

| Import             | `from swarm_marl import aes_flock_v0` (or `aes_flock_v1`)   |
|--------------------|------------------------------------------------------------|
| Actions            | Continuous                                                 |
| Parallel API       | Yes                                                        |
| Manual Control     | No                                                         |
| Agents             | `agents= ['robot_0', 'robot_1', ..., 'robot_99']`          |
| Agents             | 100                                                        |
| Action Shape       | (3,)                                                       |
| Action Values      | [0, 1]                                                     |
| Observation Shape  | (50,)                                                      |
| Observation Values | see the table below; finite, clipped                       |
| State Shape        | (3, 10, 10)                                                |
| State Values       | [-10, 10]                                                  |
| Creation           | `aes_flock_v0.parallel_env(n_robots=100)`                  |

(The numbers are for the defaults: N = 100 robots on the square lattice, whose maximum degree is
D = 8. The hex lattice has D = 6 and observations of shape (38,).)

A swarm of N robots that move by the Active Elastic Sheet (AES) model: each robot is bonded by
linear springs to its lattice neighbours, always drives forward at speed v0 plus alpha times the
force along its heading, and turns at beta times the force across it. Each robot is an agent that
chooses its own gains (k, beta, alpha) every step from what it senses on board. The aim is a
cohesive, aligned flock: low spring force, polarisation near 1. ``aes_flock_v0`` is task v0 (the
paper's reward), ``aes_flock_v1`` task v1; they differ in reward and presets only. The model, both
tasks and every fixed detail are specified in ``docs/tasks.md``.

### Observation

Robot i observes, in its own frame (x along its heading, y to its left), for each of its D
neighbour slots s = 0 .. D-1 (its bonded neighbours in increasing index order, then padding):

| Index       | Meaning                                                    | Min     | Max    |
|-------------|------------------------------------------------------------|---------|--------|
| 6s          | slot holds a bond (1) or is padding (0)                    | 0       | 1      |
| 6s + 1      | neighbour's relative position, forward                     | -1e4    | 1e4    |
| 6s + 2      | neighbour's relative position, left                        | -1e4    | 1e4    |
| 6s + 3      | cos(neighbour's heading - own heading)                     | -1      | 1      |
| 6s + 4      | sin(neighbour's heading - own heading)                     | -1      | 1      |
| 6s + 5      | bond strain (distance - rest length) / rest length         | -1      | 1e3    |
| 6D          | sensed spring force at unit stiffness, forward             | -1e4    | 1e4    |
| 6D + 1      | sensed spring force at unit stiffness, left                | -1e4    | 1e4    |

Padding slots are all zero. The force is computed at unit stiffness (so that an observation does
not depend on the previous action) plus sensing noise D_r c / sqrt(h) when ``sensing_noise`` > 0.
Values are clipped into the bounds, which are generous enough for a swarm that has come apart.

`state()` is the paper's centralised image (see `swarm_marl/AESFlock-v0`), for centralised
critics, with side = ceil(sqrt N) and C = ``image_channels``, in the layout ``state_format`` names:

| state_format | `state()` and `state_space` shape | for                                          |
|--------------|-----------------------------------|----------------------------------------------|
| "image"      | (C, side, side)                   | the paper's layout; CNNs that read (C, H, W) |
| "hwc"        | (side, side, C)                   | CNNs that read (H, W, C) (BenchMARL's)       |
| "flat"       | (C * side * side,)                | MLP critics (MAPPO's global state)           |

The values are the same in every layout (only the axes move); observations, actions and rewards
do not depend on ``state_format``.

### Action

Box(0, 1, (3,), float32) per robot: normalised gains, multiplied by the preset's bounds

| Index | Gain  | v0 "ddpg" range | v0 "trpo" range | v1 "v1" range |
|-------|-------|-----------------|-----------------|---------------|
| 0     | k     | [0, 1]          | [0, 2]          | [0, 1]        |
| 1     | beta  | [0, 4]          | [0, 5]          | [0, 100]      |
| 2     | alpha | [0, 0.1]        | [0, 0.1]        | [0, 2]        |

Float and int actions are accepted; finite values outside [0, 1] are clipped and each agent's info
reports ``n_clipped_actions`` (the count of clipped components in the step, over all robots). A
NaN or infinite action raises ``ValueError``, a bool, complex, string or object one ``TypeError``,
both naming the agent; the AEC form (``aes_flock_v0.env()``) checks each action at its own agent's
step. A rejected ``step`` or ``reset`` leaves the env, and its generator, as it was.

### Rewards

``reward_mode="team"`` (default): every robot receives the centralised reward of the step. Task v0:
``r = -w_f F + w_psi psi + w_d (F_prev - F) + w_a mean(a)`` with F the mean spring-force magnitude
at the gains just applied, psi the polarisation, F_prev the previous step's F and mean(a) the mean
normalised action; "ddpg": w = (10, 3, 0.5, 0), "trpo": w = (3, 0.1, 0, 0.2). Task v1:
``r = -10 F_unit + 3 psi`` with F_unit the mean force magnitude at unit stiffness, which no gain
changes (so switching the springs off does not remove the penalty).

``reward_mode="local"``: robot i receives the same formula on its own quantities: v0
``r_i = -w_f |f_i| + w_psi psi_i + w_d (|f_i|_prev - |f_i|) + w_a mean(a_i)``, where f_i is its
spring force at its gain k_i; v1 ``r_i = -10 |f_i|_{k=1} + 3 psi_i``; psi_i is the polarisation of
robot i and its bonded neighbours.

Rewards are clipped into [-1e6, 1e6] (NaN counts as -1e6) so that no inf or NaN reaches a
learner; only a swarm that has blown apart comes near that bound. No info value is NaN or inf
either: a metric that overflowed reports 1e300, a reward term the reward's bound.

### Starting state

Robots on the nominal lattice (square: ((i % side) l0, (i // side) l0)) plus Gaussian jitter of
standard deviation ``position_noise`` per coordinate; headings uniform on (-pi, pi]. Bonds are all
pairs nearer than ``cutoff`` on the nominal lattice and are kept for the episode.
``reset(options={"positions": (N, 2), "headings": (N,)})`` starts from that exact state, and
``options["failures"]`` sets the failure schedule (see Robot failures); these are the only reset
options (others, or options that are not a dict, raise ``ValueError``; PettingZoo's
``api_test`` probe key ``"options"`` is ignored), and positions must be finite with |x|, |y| <= 1e12.

### Episode end

Truncation after ``max_cycles`` steps (all agents together, and ``agents`` is emptied in that
step). Termination with ``info["diverged"] = True`` when the state is not finite (the last finite
state is kept) or the radius of gyration exceeds ``divergence_factor`` times the lattice's.

### Robot failures

Off by default. ``failure_fraction`` > 0: at each reset round(fraction x N) robots, drawn from the
env's generator after the initial state, fail at step ``failure_step``;
``reset(options={"failures": {5: 3, 17: 3}})`` gives the exact schedule (robot index -> step >= 1)
instead. A robot scheduled for step t takes part in step t normally (physics, metrics, rewards,
its neighbours' observations); in step t's return its ``info["active"]`` is False (its last
observation and reward are given); before step t + 1 it is removed. ``failure_mode="vanish"``: it
leaves the physics, its bonds are cut (no force on or from it), its neighbours' slots for it become
padding and it is left out of every metric and reward. ``"freeze"``: it stays bonded but never moves
or turns; it is left out of psi (and psi_i) and kept in F, strain and R_g. Means divide by the
robots they include. ``env.unwrapped.alive`` is the (N,) read-only mask of robots not failed.

``failed_agents="remove"`` (default, PettingZoo's agent death): the robot's ``terminations`` entry is
True in step t's return and its agent leaves ``agents`` (an action for it is then an unknown-agent
error that names ``failed_agents="mask"``). A consumer that keeps a fixed agent list (TorchRL's
``PettingZooWrapper``) reads that termination as the end of the episode: a ``reset()`` called right
after a step in which robots left, with the episode not over, warns once per env (``UserWarning``
naming ``failed_agents="mask"``), since the episode was cut at the failure. ``failed_agents="mask"`` (a fixed group, for TorchRL, BenchMARL, SB3): every agent stays, a
failed one gets a zero observation, reward 0 and ``info["active"] = False``, its actions are
ignored, and its terminations and truncations stay False until the episode ends for everyone.
Fewer than 2 active robots after a step's failures terminate the episode (``too_few_active``).

### Info

Every agent's info is one flat dict of numpy scalars (float64, int64, bool), the same for all
agents but ``active``, with the same keys after ``reset()`` and after every step (``reset()`` gives
the values in the last column). The reward keys (``reward_<term>`` for each of the task's
``reward_terms``, then ``reward_total``; also in ``reward_mode="local"``) belong to the task: each
task module's docstring has their Info table (:mod:`swarm_marl.tasks.v0`, :mod:`swarm_marl.tasks.v1`),
and they stand where the row ``reward_...`` stands.

| Key                 | Type    | Meaning                                                        | At reset |
|---------------------|---------|----------------------------------------------------------------|----------|
| polarisation        | float64 | psi, abs(mean of exp(i theta)) over the robots                 | measured |
| mean_force          | float64 | F, (1/N) sum_i abs(k_i f_i) at the gains applied last (k = 1 at reset) | measured |
| mean_force_unit     | float64 | F at unit stiffness: (1/N) sum_i abs(f_i), whatever the gains  | measured |
| mean_abs_strain     | float64 | mean over bonds of abs(length - rest length) / rest length     | measured |
| radius_of_gyration  | float64 | root-mean-square distance of the robots from their centroid    | measured |
| mean_action_k       | float64 | the clipped normalised action's k component, mean over robots  | 0        |
| mean_action_beta    | float64 | the same for beta                                              | 0        |
| mean_action_alpha   | float64 | the same for alpha                                             | 0        |
| mean_gain_k         | float64 | the gain k that mean action maps to (times the bound)          | 0        |
| mean_gain_beta      | float64 | the same for beta                                              | 0        |
| mean_gain_alpha     | float64 | the same for alpha                                             | 0        |
| reward_...          | float64 | the task's team-reward terms and their bounded total: the Info table of its module | 0 |
| step                | int64   | control steps taken in this episode                            | 0        |
| n_clipped_actions   | int64   | action components clipped into [0, 1] in the step              | 0        |
| diverged            | bool    | the step ended the episode by divergence (termination)         | False    |
| too_few_active      | bool    | fewer than 2 robots active after the step's failures (termination) | False |
| active              | bool    | per agent: this robot has not failed (per-robot env only)      | True     |

### Arguments

``aes_flock_v0.parallel_env(render_mode=None, failed_agents="remove", **options)``;
``render_mode`` is None, "rgb_array" or, where pygame is installed, "human" (the modes in
``metadata["render_modes"]``); ``failed_agents`` is "remove" or "mask" (see Robot failures); every other option is a field of
:class:`swarm_marl.config.AESFlockConfig` (unknown names raise ``UnknownOptionError``, a
``ValueError`` and ``TypeError``; a swarm whose estimated memory exceeds the available memory, or
``SWARM_MARL_MAX_BYTES``, raises ``InsufficientMemoryError`` before anything is allocated):

| Argument          | Default          | Meaning                                                   |
|-------------------|------------------|-----------------------------------------------------------|
| task              | "v0"             | task version: "v0" or "v1" (``docs/tasks.md``)            |
| n_robots          | 100              | number of robots N (>= 2)                                 |
| lattice           | "square"         | "square" or "hex"                                         |
| spacing           | 5.0              | lattice spacing l0                                        |
| cutoff            | 7.1              | bond cut-off r_c on the nominal lattice                   |
| position_noise    | 0.5              | initial jitter, standard deviation per coordinate         |
| v0                | 0.02             | self-propulsion speed                                     |
| dt                | 1.0              | control-step length                                       |
| substeps          | 1                | integration sub-steps per control step                    |
| integrator        | "semi_implicit"  | "semi_implicit" or "explicit" Euler                       |
| sensing_noise     | 0.0              | D_r, force-sensing noise                                  |
| heading_noise     | 0.0              | D_theta, heading noise                                    |
| max_speed         | None             | optional speed limit                                      |
| max_turn_rate     | None             | optional turn-rate limit                                  |
| max_cycles        | 1000             | steps per episode                                         |
| preset            | None             | the task's action bounds and reward weights: "ddpg" (the  |
|                   |                  | v0 default) or "trpo" on v0, "v1" on v1; None: the default |
| action_bounds_override | None        | model-level runs: gains at action 1, replacing the preset's |
| reward_mode       | "team"           | "team" or "local"                                         |
| image_channels    | 3                | channels of ``state()``: 3 or 4                           |
| state_format      | "image"          | layout of ``state()``: "image", "hwc" or "flat"           |
| divergence_factor | 1000.0           | divergence threshold on the radius of gyration            |
| failure_fraction  | 0.0              | robots that fail, round(fraction x N), in [0, 1)          |
| failure_step      | 300              | the step at which they fail (>= 1; after max_cycles: never) |
| failure_mode      | "vanish"         | "vanish" (leaves the physics) or "freeze" (stays bonded, inert) |

### Version History

* v0: initial release (swarm_marl 0.1.0), task v0 of ``docs/tasks.md``. Later input checks
  (reset option keys, non-numeric actions, position and memory bounds, finite infos) changed no
  dynamics, space or reward of valid input.
* v0, info format only (no version bump: dynamics, spaces and rewards unchanged): infos are flat
  dicts of numpy scalars with the same keys at reset and at every step; ``reward_terms`` became
  ``reward_force``, ``reward_polarisation``, ``reward_force_change``, ``reward_action`` and
  ``reward_total``, ``mean_gains`` became ``mean_gain_k``/``_beta``/``_alpha``, and
  ``mean_action_*`` were added.
* v1 (``aes_flock_v1``): task v1 of ``docs/tasks.md``: the reward ``-10 F_unit + 3 psi`` and the one
  preset "v1", bounds (1, 100, 2); dynamics, observations and options as v0.
* v0 and v1, robot failures (no version bump: off by default, and with them off every dynamics,
  space, reward and random stream is unchanged): ``failure_fraction``, ``failure_step``,
  ``failure_mode``, the reset option ``failures``, ``failed_agents``, and the info keys
  ``too_few_active`` and ``active``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from swarm_marl.config import AESFlockConfig
from swarm_marl.engine.validation import NUMERIC_KINDS, action_row, check_memory
from swarm_marl.envs._episode import SwarmEpisode, SwarmViewsMixin
from swarm_marl.envs.rendering import RENDER_MODES, check_render_mode

_BOOL = np.dtype(bool)

#: ``failed_agents``: "remove" (PettingZoo's agent death) or "mask" (a fixed group of agents).
FAILED_AGENTS = ("remove", "mask")

AgentID = str


def in_state_format(image: np.ndarray, state_format: str) -> np.ndarray:
    """A (C, H, W) array in the ``state_format`` layout: the same values, with the axes moved."""
    if state_format == "hwc":
        return np.ascontiguousarray(image.transpose(1, 2, 0))
    if state_format == "flat":
        return image.reshape(-1)
    return image


class AESFlockEnv(SwarmViewsMixin, ParallelEnv[AgentID, np.ndarray, np.ndarray]):
    """The per-robot AES flocking task as a PettingZoo ParallelEnv (see the module docstring)."""

    metadata = {
        "name": "aes_flock_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 30,
        "is_parallelizable": True,
    }

    def __init__(self, render_mode: str | None = None, failed_agents: str = "remove", **options: Any) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        if failed_agents not in FAILED_AGENTS:
            raise ValueError(f"failed_agents={failed_agents!r} is invalid: expected one of {FAILED_AGENTS}")
        self.failed_agents = failed_agents
        self.config = AESFlockConfig.from_kwargs(**options)
        self.metadata = {**type(self).metadata, "name": self.config.task_spec.ids.module}
        check_memory(self.config, 1, per_robot_agents=True)  # before the per-agent lists below
        self.render_mode = render_mode
        self.possible_agents = [f"robot_{i}" for i in range(self.config.n_robots)]
        self._episode = SwarmEpisode(self.config, per_robot_gains=True, action_names=self.possible_agents)
        self.agents: list[AgentID] = []
        self._agent_index = {agent: i for i, agent in enumerate(self.possible_agents)}
        # What depends only on which robots are alive, kept between steps (see _note_alive).
        self._failed_list: list[int] = []
        self._alive_rows: np.ndarray | None = None
        self._action_rows = np.zeros((self.config.n_robots, 3))
        self._live_keys: dict[AgentID, Any] = self._agent_index
        # Robots removed by the last step of an episode still running (a reset now cuts it at the failure).
        self._just_removed: list[AgentID] = []
        self._warned_cut = False
        task = self.config.task_spec
        observation_space = task.local_observation_space(self._episode.lattice)
        action_space = task.action_space()
        # One space object per agent, returned every call (spaces are cached, as PettingZoo expects).
        self.observation_spaces = {agent: observation_space for agent in self.possible_agents}
        self.action_spaces = {agent: action_space for agent in self.possible_agents}
        image = task.image_space(self.config.n_robots, self.config.image_channels, self.config.side)
        layout = self.config.state_format
        self.state_space = spaces.Box(in_state_format(image.low, layout), in_state_format(image.high, layout),
                                      dtype=np.float32)
        self._np_random, self._np_random_seed = seeding.np_random(None)
        self._renderer = None

    # PettingZoo asks for these as methods; they return the same cached object every call.
    def observation_space(self, agent: AgentID) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: AgentID) -> spaces.Box:
        return self.action_spaces[agent]

    @property
    def np_random(self) -> np.random.Generator:
        """The env's only source of randomness."""
        return self._np_random

    # ------------------------------------------------------------------------------- API
    def reset(
        self, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[AgentID, np.ndarray], dict[AgentID, dict[str, Any]]]:
        exact = self._episode.exact_state(options)  # a rejected reset changes nothing, not even the generator
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        if self._just_removed and not self._warned_cut:
            self._warned_cut = True
            warnings.warn(
                f"reset() right after {', '.join(self._just_removed)} failed and left the episode "
                '(failed_agents="remove"): a consumer with a fixed agent list, such as TorchRL\'s '
                "PettingZooWrapper, ends every episode at the first failure this way; pass "
                'failed_agents="mask" to keep failed robots in the group (info["active"] False) to the end',
                UserWarning, stacklevel=2)
        self._just_removed = []
        common = self._episode.reset(self._np_random, exact)
        common["active"] = np.True_
        self.agents = list(self.possible_agents)
        self._note_alive()
        return self._observations(), {agent: dict(common) for agent in self.agents}

    def step(self, actions: Mapping[AgentID, Any]) -> tuple[
        dict[AgentID, np.ndarray],
        dict[AgentID, float],
        dict[AgentID, bool],
        dict[AgentID, bool],
        dict[AgentID, dict[str, Any]],
    ]:
        """One step of every live agent (see the module docstring's Robot failures for failed robots).

        ``agents`` are the robots alive before the step with ``failed_agents="remove"``, every robot
        with "mask"; the engine ignores the actions of robots failed before the step. What depends
        only on which robots are alive is kept between steps (:meth:`_note_alive`), as robots fail
        in few steps; without failures every robot is alive and the failure branches do nothing.
        """
        episode, names = self._episode, self.possible_agents
        episode.check_can_step()
        agents = self.agents
        remove = self.failed_agents == "remove"
        rows = self._alive_rows  # robots alive before the step; None: all of them
        if remove and rows is not None:
            full = self._action_rows  # failed robots' rows hold zeros
            full[rows] = self._stack_actions(actions)  # agents are the alive robots, in index order
        else:
            full = self._stack_actions(actions)
        local = self.config.reward_mode == "local"
        outcome = episode.step(full[None], self._np_random, want_local_reward=local)
        observed = episode.observations(self._np_random)  # rows of robots failed before the step are zero
        if remove and rows is not None:
            observations = dict(zip(agents, observed[rows]))
        else:
            observations = dict(zip(names, observed))
        if outcome.local_reward is not None:
            local_reward = outcome.local_reward if not remove or rows is None else outcome.local_reward[rows]
            rewards = dict(zip(agents, local_reward.tolist()))  # (failed robots' local rewards are 0)
        else:
            rewards = dict.fromkeys(agents, float(outcome.reward))
            if not remove:
                for i in self._failed_list:
                    rewards[names[i]] = 0.0
        terminations = dict.fromkeys(agents, outcome.terminated)
        truncations = dict.fromkeys(agents, outcome.truncated)
        info = outcome.info
        info["active"] = np.True_
        infos = {agent: info.copy() for agent in agents}
        newly = self._note_alive() if episode.newly_failed else ()  # robots failed in this step
        if remove:
            # PettingZoo's agent death: True in the failure step's return, then gone from agents.
            for i in newly:
                infos[names[i]]["active"] = np.False_
                terminations[names[i]] = True
        else:
            for i in self._failed_list:
                infos[names[i]]["active"] = np.False_
        self._just_removed = []
        if outcome.terminated or outcome.truncated:
            self.agents = []
        elif remove and newly:
            assert self._alive_rows is not None  # robots failed
            self.agents = [names[i] for i in self._alive_rows.tolist()]
            self._just_removed = [names[i] for i in newly]
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _note_alive(self) -> list[int]:
        """Keep what depends only on which robots are alive (at reset, and after a step in which
        robots failed); returns the robots failed since the last call, in index order."""
        alive = self._episode.alive
        failed = np.flatnonzero(~alive).tolist()
        known = set(self._failed_list)
        newly = [i for i in failed if i not in known]
        self._failed_list = failed
        rows = np.flatnonzero(alive)
        self._alive_rows = rows if failed else None
        self._action_rows = np.zeros((self.config.n_robots, 3))
        remove = self.failed_agents == "remove"
        self._live_keys = (dict.fromkeys([self.possible_agents[i] for i in rows.tolist()])
                           if remove and failed else self._agent_index)
        return newly

    def _stack_actions(self, actions: Mapping[AgentID, Any]) -> np.ndarray:
        """(len(agents), 3) float64 actions in agent order; ValueError on wrong keys, shapes or non-finite
        values (the engine finds those), TypeError on non-numeric ones (bool, complex, strings, objects)."""
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict from agent name to a (3,) array, got {type(actions).__name__}")
        live = self._live_keys if len(self._live_keys) == len(self.agents) else dict.fromkeys(self.agents)
        if len(actions) != len(self.agents) or actions.keys() != live.keys():
            missing = [agent for agent in self.agents if agent not in actions]
            unknown = [key for key in actions if key not in live]
            message = f"actions must hold one entry per live agent: missing {missing}, unknown {unknown}"
            failed = [key for key in unknown if key in self._agent_index]  # robots removed by their failure
            if failed:
                message += (f"; {', '.join(map(str, failed))} failed and left the episode (failed_agents=\"remove\"): "
                            'a consumer that acts for a fixed agent list, such as TorchRL\'s PettingZooWrapper, '
                            'needs failed_agents="mask"')
            raise ValueError(message)
        rows = [actions[agent] for agent in self.agents]
        try:
            stacked = np.asarray(rows)
        except (ValueError, TypeError):
            stacked = None
        # A bool row among float rows would be cast silently by the stacking, so dtypes are checked per row.
        if (
            stacked is None
            or stacked.dtype.kind not in NUMERIC_KINDS
            or stacked.shape != (len(self.agents), 3)
            or _BOOL in {getattr(row, "dtype", None) for row in rows}
        ):
            for agent, row in zip(self.agents, rows):
                action_row(row, agent)  # raises for the first malformed action, naming its agent
            shape = () if stacked is None else stacked.shape  # np.shape(None) is ()
            raise ValueError(f"each action must have shape (3,); the actions stack to {shape}")
        return stacked.astype(np.float64, copy=False)

    def _observations(self) -> dict[AgentID, np.ndarray]:
        return dict(zip(self.possible_agents, self._episode.observations(self._np_random)))

    def state(self) -> np.ndarray:
        """The global state: the paper's centralised image, float32, in the ``state_format`` layout."""
        return in_state_format(self._episode.image(), self.config.state_format)


class AESFlockAECEnv(parallel_to_aec_wrapper):
    """The AEC form of :class:`AESFlockEnv`: PettingZoo's ``parallel_to_aec`` wrapper, which collects
    the agents' actions and steps the ParallelEnv at the last agent, with each action checked at
    its own agent's step (by the ParallelEnv's per-agent check), so a malformed action is refused
    there and leaves the env as it was, instead of failing at the last agent's step and every
    step after it."""

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            action_row(action, agent)
        super().step(action)
