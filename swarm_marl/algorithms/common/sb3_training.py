"""The training loop around an SB3 model: episode records, an exact budget, batched exploration noise.

* :class:`EpisodeRecorder` wraps an SB3 ``VecEnv`` and turns each finished episode into an
  :class:`~swarm_marl.api.EpisodeRecord`, for one swarm per env (centralised) or for
  groups of ``agents_per_swarm`` consecutive envs that are the robots of one swarm (decentralised).
  It also writes SB3's ``info["episode"]`` so SB3's own logger sees returns.
* :class:`BudgetCallback` forwards records and progress to a
  :class:`~swarm_marl.api.TrainingCallback` and holds the budget exact: a run takes
  exactly ``total_steps`` environment steps (swarm control steps), rounded up to a multiple of the
  number of swarms stepped in parallel. An on-policy learner collects its last, partial batch but
  does not train on it (SB3 would otherwise overshoot to a whole batch).
* :func:`run_learner` runs ``model.learn`` with both.
* :class:`BatchedNormalNoise`: i.i.d. Gaussian exploration noise for many sub-envs in one draw.
* :func:`centralised_training_env` and :func:`shared_training_env`: the learners' training envs,
  the package's own SB3 vector envs (:class:`~swarm_marl.vector.AESFlockSB3VecEnv`, one sub-env per
  swarm, and :class:`~swarm_marl.vector.AESFlockRobotVecEnv`, one per robot) under a recorder. They
  equal, step for step and bit for bit, SB3's ``DummyVecEnv`` over the single env and the ParallelEnv
  through SuperSuit (:mod:`~swarm_marl.integrations.supersuit`), on which the learners
  trained before: same seeds (swarm b of a vector seeded s starts from s + b, later episodes continue
  each swarm's generator), observations, float32 rewards, ``terminal_observation`` and
  ``TimeLimit.truncated``; ``tests/test_sb3_training_envs.py`` holds every learner's trained
  parameters and episode records to that.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise, VectorizedActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from swarm_marl.algorithms.common.episodes import SwarmEpisodeSums
from swarm_marl.algorithms.policy_io import env_kwargs
from swarm_marl.api import EpisodeRecord, TrainingCallback
from swarm_marl.seeding import training_seeds
from swarm_marl.vector.sb3 import AESFlockRobotVecEnv, AESFlockSB3VecEnv


def seed_training_envs(recorder: EpisodeRecorder, seed: int) -> None:
    """Seed the next reset with training seeds (never an evaluation seed below 2**31).

    Called after the SB3 model is built: SB3's own ``env.seed(seed)`` at construction would
    otherwise give the envs the run seed itself, which is an evaluation seed."""
    recorder.seed(training_seeds(seed, 1)[0])


def centralised_training_env(env_options: Mapping[str, Any], n_envs: int) -> EpisodeRecorder:
    """``n_envs`` centralised swarms with these env options, one SB3 sub-env each, recorded."""
    return EpisodeRecorder(AESFlockSB3VecEnv(int(n_envs), **env_kwargs(env_options)))


def shared_training_env(env_options: Mapping[str, Any], n_copies: int) -> EpisodeRecorder:
    """``n_copies`` swarms of N robots with these env options, one SB3 sub-env per robot (row
    ``copy * N + robot``), recorded per swarm: the parameter-shared learners' training env.

    Every robot acts from its own (obs_dim,) observation with one shared network, and every robot's
    transition is a training sample, so a policy learned on N robots applies to any N. Budgets stay
    in environment steps, one control step of a whole swarm: a budget of 100 000 steps of a
    100-robot swarm gives the learner 10 million robot transitions.
    """
    venv = AESFlockRobotVecEnv(int(n_copies), **env_kwargs(env_options))
    return EpisodeRecorder(venv, agents_per_swarm=venv.n_robots)


class EpisodeRecorder(VecEnvWrapper):
    """Builds an :class:`EpisodeRecord` per finished episode of the swarms in an SB3 ``VecEnv``.

    Env index ``j * agents_per_swarm + r`` is robot ``r`` of swarm ``j`` (the layout of
    :class:`~swarm_marl.vector.AESFlockRobotVecEnv` and of SuperSuit); with ``agents_per_swarm=1``
    every env is one centralised swarm. The episode return is the sum over steps of the swarm's mean
    reward over its robots (the team reward itself in "team" mode, as
    :func:`swarm_marl.rollout.run_episode` measures it); a swarm's episode ends when all its rows
    are done (a failed robot's row ends alone). The swarm metrics of each step (``mean_force``,
    ``polarisation``, ``diverged``) are read from ``AESFlockRobotVecEnv.swarm_infos``, or else from
    each swarm's first ``info``, which must then be the env's step info, not overwritten by the
    next episode's reset info (see :mod:`swarm_marl.integrations.supersuit`).
    """

    def __init__(self, venv: VecEnv, agents_per_swarm: int = 1) -> None:
        super().__init__(venv)
        if agents_per_swarm < 1 or venv.num_envs % agents_per_swarm:
            raise ValueError(f"agents_per_swarm={agents_per_swarm} must divide num_envs={venv.num_envs}")
        self.agents_per_swarm = agents_per_swarm
        self.n_swarms = venv.num_envs // agents_per_swarm
        self.env_steps = 0
        self.episodes = 0
        self.records: list[EpisodeRecord] = []
        self.action_components = 0
        """Action components sent to the envs so far."""
        self.bound_components = 0
        """Of those, the components exactly on the box's bounds (0 or 1: clipped by SB3 or the noise)."""
        assert isinstance(venv.action_space, spaces.Box)
        self._low, self._high = venv.action_space.low, venv.action_space.high
        self._sums = SwarmEpisodeSums(self.n_swarms)
        self._start = time.monotonic()
        robots = venv.unwrapped
        self._robot_env = robots if isinstance(robots, AESFlockRobotVecEnv) else None

    def reset(self) -> Any:
        self._sums.clear()
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self.action_components += actions.size
        self.bound_components += int(np.count_nonzero((actions <= self._low) | (actions >= self._high)))
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, dones, infos = self.venv.step_wait()
        per_swarm = self.agents_per_swarm
        self.env_steps += self.n_swarms
        if per_swarm == 1:
            swarm_rewards = rewards
            swarm_dones = np.asarray(dones)
        else:
            swarm_rewards = rewards.reshape(self.n_swarms, per_swarm).mean(axis=1)
            swarm_dones = np.asarray(np.asarray(dones).reshape(self.n_swarms, per_swarm).all(axis=1))
        swarm_infos = infos[::per_swarm]
        if self._robot_env is not None:
            columns = self._robot_env.swarm_infos
            forces, polarisations, diverged = columns["mean_force"], columns["polarisation"], columns["diverged"]
        else:
            forces = np.array([info["mean_force"] for info in swarm_infos])
            polarisations = np.array([info["polarisation"] for info in swarm_infos])
            diverged = np.array([bool(info.get("diverged", False)) for info in swarm_infos])
        self._sums.add(swarm_rewards, forces)
        for swarm in np.flatnonzero(swarm_dones):
            record = self._sums.close(swarm, episode=self.episodes, env_steps=self.env_steps,
                                      final_polarisation=polarisations[swarm], diverged=diverged[swarm])
            self.records.append(record)
            self.episodes += 1
            # SB3's logger (ep_rew_mean) reads this key, once per swarm episode.
            swarm_infos[swarm]["episode"] = {
                "r": record.episode_return, "l": record.length, "t": round(time.monotonic() - self._start, 6)
            }
        return observations, rewards, dones, infos

    def pop_records(self) -> list[EpisodeRecord]:
        """The records finished since the last call, oldest first."""
        records, self.records = self.records, []
        return records


class BudgetCallback(BaseCallback):
    """Forwards records and progress to a ``TrainingCallback`` and stops on-policy runs at the budget."""

    def __init__(
        self, recorder: EpisodeRecorder, callback: TrainingCallback, total_steps: int, progress_every: int = 1000
    ) -> None:
        super().__init__()
        self.recorder = recorder
        self.callback = callback
        self.total_steps = int(total_steps)
        self.progress_every = int(progress_every)
        self._last_progress = 0

    def forward(self, final: bool = False) -> int:
        """Send the finished episodes' records, and progress now and then (always when ``final``)."""
        records = self.recorder.pop_records()
        for record in records:
            self.callback.on_episode(record)
        steps = self.recorder.env_steps
        if records or final or steps - self._last_progress >= self.progress_every:
            self.callback.on_progress(min(steps, self.total_steps), self.total_steps)
            self._last_progress = steps
        return steps

    def _on_step(self) -> bool:
        steps = self.forward()
        if steps >= self.total_steps and isinstance(self.model, OnPolicyAlgorithm):
            # Stop inside a rollout (SB3 would finish it first and overshoot), but not at its last
            # step, so that a batch completed exactly at the budget is still trained on.
            return self.locals["n_steps"] + 1 >= self.locals["n_rollout_steps"]
        return True


def run_learner(
    model: BaseAlgorithm,
    recorder: EpisodeRecorder,
    total_steps: int,
    callback: TrainingCallback | None,
) -> int:
    """``model.learn`` for ``total_steps`` environment steps with records sent to ``callback``.

    Returns the environment steps taken. SB3 counts a step of every sub-env, so its budget is
    ``total_steps * agents_per_swarm``, rounded up to whole parallel steps.
    """
    callback = callback or TrainingCallback()
    n_swarms = recorder.n_swarms
    parallel_steps = -(-int(total_steps) // n_swarms)
    callback.on_start(int(total_steps))
    bridge = BudgetCallback(recorder, callback, int(total_steps))
    # log_interval=None: SB3 accepts it (no log dumps) though its annotation says int.
    model.learn(total_timesteps=parallel_steps * recorder.num_envs, callback=bridge, log_interval=None)  # type: ignore[arg-type]
    if bridge.recorder.records or bridge._last_progress != recorder.env_steps:
        bridge.forward(final=True)  # what the last step finished
    callback.on_end(recorder.env_steps)
    # The returned policy keeps the model (to save it with SB3, or inspect it), not its replay
    # buffer: up to 100 000 images (240 MB) for DDPG, 10^6 robot transitions (420 MB) for TD3.
    if isinstance(model, OffPolicyAlgorithm):
        model.replay_buffer = None
    return recorder.env_steps


class BatchedNormalNoise(VectorizedActionNoise):
    """I.i.d. Gaussian exploration noise for all ``n_envs`` sub-envs, drawn in one call.

    The same distribution as SB3's ``VectorizedActionNoise`` over ``NormalActionNoise`` (which
    calls one noise object per sub-env: 1.7 ms per step for 100 robots), from numpy's global
    generator like SB3's noises (seeded by the learner's ``seed``). A ``VectorizedActionNoise`` so
    that SB3 does not wrap it once more per sub-env; it has no state to reset.
    """

    def __init__(self, n_envs: int, action_dim: int, sigma: float) -> None:
        ActionNoise.__init__(self)
        self.n_envs = int(n_envs)
        self.shape = (int(n_envs), int(action_dim))
        self.sigma = float(sigma)

    def reset(self, indices: Any = None) -> None:
        """Nothing to reset: the draws are independent."""

    def __call__(self) -> np.ndarray:
        return np.random.normal(0.0, self.sigma, size=self.shape).astype(np.float32)

    def __repr__(self) -> str:
        return f"BatchedNormalNoise(shape={self.shape}, sigma={self.sigma})"
