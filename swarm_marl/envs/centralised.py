"""
# AES Flock, centralised (the paper's single-entity setup)

| Import             | `gym.make("swarm_marl/AESFlock-v0")` (or `-v1`)            |
|--------------------|------------------------------------------------------------|
| Agents             | 1 (the whole swarm)                                        |
| Action Shape       | (3,)                                                       |
| Action Values      | [0, 1]                                                     |
| Observation Shape  | (3, 10, 10)                                                |
| Observation Values | [-10, 10]                                                  |
| Creation           | `swarm_marl.AESFlockCentralisedEnv(n_robots=100)`          |

(For the defaults: N = 100, so side = 10 and the bound is sqrt(N) = 10.)

The swarm of ``aes_flock_v0`` seen as one agent, as in "Learning to Flock with Policy Gradients":
the agent sees every robot's (x, y, theta) as a 10 x 10 x 3 image and chooses one set of gains
(k, beta, alpha) for all robots each step. Same dynamics, metrics and reward as the per-robot env
(both are adapters over one episode engine, :mod:`swarm_marl.engine`, over :mod:`swarm_marl.core`).
``swarm_marl/AESFlock-v0`` is task v0 (the paper's reward), ``swarm_marl/AESFlock-v1`` task v1; the
model and both tasks are specified in ``docs/tasks.md``.

### Observation

Box(-sqrt N, sqrt N, (C, side, side), float32), side = ceil(sqrt N). Robot i fills cell
(i // side, i % side). ``image_channels=3`` (the paper): channels x, y, theta (wrapped to
(-pi, pi]), each z-scored over the N robots with the current step's mean and population standard
deviation, (c - mean) / (std + 1e-6); so the image does not change when the swarm translates.
``image_channels=4``: z-scored x and y, then cos theta and sin theta unscaled (no wrap-around at
+-pi). Cells beyond N are zero. With a population standard deviation |z| <= sqrt(N - 1), so the
clip to +-sqrt N never binds for finite states.

### Action

Box(0, 1, (3,), float32): one normalised (k, beta, alpha) for every robot, times the preset's
bounds: on v0 (1, 4, 0.1) for "ddpg" and (2, 5, 0.1) for "trpo", on v1 (1, 100, 2). Float and int actions are accepted;
finite values outside [0, 1] are clipped (count in ``info["n_clipped_actions"]``); NaN or inf
raises ``ValueError``, bool, complex, string or object input ``TypeError``. A rejected ``step`` or
``reset`` leaves the env, and its generator, as it was.

### Reward

Task v0, "ddpg": ``r = -10 F + 3 psi + 0.5 (F_prev - F)``; "trpo": ``r = -3 F + 0.1 psi + 0.2 mean(a)``.
Task v1: ``r = -10 F_unit + 3 psi``, F_unit the same F at unit stiffness. F is the mean spring-force magnitude (1/N) sum_i |f_i| on the new state at the k just applied
(the paper's literal |sum_i f_i| is identically zero); psi the polarisation; F_prev the previous
step's F (the reset state's F at unit stiffness before the first step); mean(a) the mean of the
normalised action. ``info`` holds each weighted term (``reward_force``, ...) and their bounded
sum ``reward_total``. Because a policy can lower F by lowering k, ``info`` also reports
``mean_force_unit`` (F at k = 1) and ``mean_abs_strain``, which do not depend on the gains.

Rewards are clipped into [-1e6, 1e6] (NaN counts as -1e6) so that no inf or NaN reaches a
learner; only a swarm that has blown apart comes near that bound. No info value is NaN or inf
either: a metric that overflowed reports 1e300, a reward term the reward's bound.

### Starting state

As ``aes_flock_v0``: lattice plus jitter, uniform headings; ``reset(options={"positions": (N, 2),
"headings": (N,)})`` sets the exact state, ``options["failures"]`` the failure schedule (see
Robot failures). These are the only reset options (others, or options that are not a dict, raise
``ValueError``), and positions must be finite with |x|, |y| <= 1e12.

### Episode end

Truncation after ``max_cycles`` (1000) steps; termination with ``info["diverged"] = True`` for a
non-finite state or a swarm spread beyond ``divergence_factor`` times the lattice's radius of
gyration.

### Info

Exactly the keys, types and reset values of the per-robot env's Info table (``aes_flock_v0``) but
the per-agent ``active``: one flat dict of numpy scalars, the same keys after ``reset()`` and after
every step; equal to any agent's info of the per-robot env on the same swarm, less ``active``.

### Robot failures

As ``aes_flock_v0`` (``failure_fraction``, ``failure_step``, ``failure_mode``, the reset option
``failures``; ``alive``). The image keeps its shape: from the step after a robot's failure its cells
are 0 and the z-scores are over the active robots only. The swarm's action applies to the active
robots (``alive`` says which). When fewer than 2 remain after a step's failures, that step terminates the episode with ``info["too_few_active"] = True`` (False at reset and otherwise).

### Arguments

The same keyword options as ``aes_flock_v0`` (every field of
:class:`swarm_marl.config.AESFlockConfig`; ``reward_mode`` must stay "team" and ``state_format`` "image" here), plus
``render_mode`` ("rgb_array", or "human" where pygame is installed: ``docs/envs.md``, Rendering).

### Version History

The centralised env runs the same tasks on the same engine as the per-robot env, so it has the same
versions and changes as ``aes_flock_v0``'s Version History, where each is described:

* v0: initial release (swarm_marl 0.1.0), task v0 of ``docs/tasks.md``; since then, without a
  version bump: input checks, the flat info format, and robot failures (here: the failure options,
  the reset option ``failures``, ``alive``, and the info key ``too_few_active``).
* v1 (``swarm_marl/AESFlock-v1``): task v1 of ``docs/tasks.md``, as ``aes_flock_v1``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from swarm_marl.config import AESFlockConfig
from swarm_marl.engine.validation import numeric_array
from swarm_marl.envs._episode import SwarmEpisode, SwarmViewsMixin
from swarm_marl.envs.rendering import RENDER_MODES, check_render_mode


class AESFlockCentralisedEnv(SwarmViewsMixin, gym.Env[np.ndarray, np.ndarray]):
    """The paper's centralised AES flocking task as a Gymnasium env (see the module docstring)."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 30}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.config = AESFlockConfig.from_kwargs(**options)
        self.config.check_centralised()
        self.render_mode = render_mode
        self._episode = SwarmEpisode(self.config, per_robot_gains=False, action_names=["the swarm"])
        config = self.config
        self.observation_space = config.task_spec.image_space(config.n_robots, config.image_channels, config.side)
        self.action_space = config.task_spec.action_space()
        self._renderer = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        exact = self._episode.exact_state(options)  # a rejected reset changes nothing, not even the generator
        super().reset(seed=seed)
        info = self._episode.reset(self.np_random, exact)
        return self._observation(), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self._episode.check_can_step()
        array = numeric_array(action, "action")  # bool, complex, strings, objects: TypeError, not cast
        if array.shape != (3,):
            raise ValueError(f"action must have shape (3,), got {array.shape}")
        outcome = self._episode.step(array[None], self.np_random, want_image=True)
        assert outcome.image is not None  # asked for
        if self.render_mode == "human":
            self.render()
        return outcome.image, float(outcome.reward), outcome.terminated, outcome.truncated, outcome.info

    def _observation(self) -> np.ndarray:
        return self._episode.image()
