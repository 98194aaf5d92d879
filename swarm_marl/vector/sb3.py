"""Stable-Baselines3 ``VecEnv`` adapters over the batched core: SB3 and sb3-contrib train on them directly.

* :class:`AESFlockSB3VecEnv` — B centralised swarms, ``num_envs = B``; equal, swarm by swarm, to
  SB3's ``DummyVecEnv`` over B :class:`swarm_marl.envs.centralised.AESFlockCentralisedEnv`.
* :class:`AESFlockRobotVecEnv` — the batched per-robot API: B swarms of N robots as
  ``num_envs = B * N`` agents for parameter sharing (what SuperSuit's
  ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1`` give, without one Python env object per
  swarm or per robot). Row ``b * N + i`` is robot i of swarm b; its observation is robot i's
  observation in ``aes_flock_v0`` (one kernel call for all B x N robots), its reward the team
  reward of swarm b or, with ``reward_mode="local"``, its own. Equal to B ``aes_flock_v0``
  ParallelEnvs with seeds ``s + b``.

Both follow SB3's conventions: a finished swarm is reset in the same step (SB3 has no other mode);
its last observation is in ``infos[k]["terminal_observation"]`` and
``infos[k]["TimeLimit.truncated"]`` is True when the episode was cut by ``max_cycles`` rather than
ended by divergence. ``seed(s)`` then ``reset()`` seeds swarm b with ``s + b``; the reset options
(``set_options``) are the single envs' ``positions``, ``headings`` and ``failures`` (one mapping
robot -> step per swarm).

Robot failures in :class:`AESFlockRobotVecEnv`: in the step in which a robot fails, its row is done
with its ``terminal_observation``; after it, the row gets a zero observation, reward 0, done False
and ``info["active"] = False`` until its swarm's episode ends (its actions are ignored).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from swarm_marl.config import AESFlockConfig
from swarm_marl.engine import BatchedSwarms
from swarm_marl.engine.validation import action_batch, reset_options


class _BatchedVecEnv(VecEnv):
    """What both adapters share: seeds, options, attribute access, no sub-env objects."""

    swarms: BatchedSwarms
    config: AESFlockConfig
    render_mode = None

    def _reset_all(self) -> None:
        options = reset_options(self._options[0] if self._options else None, ("positions", "headings", "failures"))
        # Swarm b takes the seed of row b (seed(s) gives s + b, as for B single envs).
        seeds = list(self._seeds)[: self.swarms.num_swarms]
        self.swarms.reset(seeds=seeds, positions=options.get("positions"), headings=options.get("headings"),
                          failures=options.get("failures"))
        self._reset_seeds()
        self._reset_options()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.config, attr_name) if hasattr(self.config, attr_name) else getattr(self, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"{type(self).__name__} has no per-env attributes to set ({attr_name!r})")

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        raise AttributeError(f"{type(self).__name__} holds no sub-env objects to call {method_name!r} on")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


class AESFlockSB3VecEnv(_BatchedVecEnv):
    """B centralised AES tasks as one SB3 ``VecEnv`` (see the module docstring)."""

    def __init__(self, num_envs: int, *, rng_mode: str = "per_swarm", parallel_threshold: int | None = None,
                 **options: Any) -> None:
        self.config = AESFlockConfig.from_kwargs(**options)
        self.config.check_centralised()
        self.swarms = BatchedSwarms(self.config, num_envs, rng_mode=rng_mode, parallel_threshold=parallel_threshold)
        config = self.config
        observation_space = config.task_spec.image_space(config.n_robots, config.image_channels, config.side)
        super().__init__(num_envs, observation_space, config.task_spec.action_space())

    def reset(self) -> np.ndarray:
        self._reset_all()
        self.reset_infos = _info_rows(self.swarms.reset_info_columns(), self.num_envs)
        return self.swarms.centralised_images()

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        swarms = self.swarms
        results = swarms.step(action_batch(self._actions, (self.num_envs, 3))).results
        observations = swarms.centralised_images()
        terminated, truncated = results["terminated"], results["truncated"]
        infos = _info_rows(swarms.info_columns(results), self.num_envs)
        for b, info in enumerate(infos):
            info["TimeLimit.truncated"] = bool(truncated[b] and not terminated[b])
        done = terminated | truncated
        if done.any():
            index = np.flatnonzero(done)
            for b in index.tolist():
                infos[b]["terminal_observation"] = observations[b].copy()
            swarms.reset(done)
            observations = swarms.centralised_images()
            reset_rows = _info_rows(swarms.reset_info_columns(), self.num_envs)
            for b in index.tolist():
                self.reset_infos[b] = reset_rows[b]
        rewards = results["reward_total"].astype(np.float32)
        return observations, rewards, done.copy(), infos


class AESFlockRobotVecEnv(_BatchedVecEnv):
    """B swarms x N robots as one SB3 ``VecEnv`` of B * N agents (see the module docstring).

    ``infos`` are B * N dicts, empty except, for the robots of a swarm that just finished,
    ``terminal_observation`` and ``TimeLimit.truncated``; the swarm-level metrics of the last
    step are in ``swarm_infos`` (dict of (B,) arrays), so that no per-robot dict is filled.
    """

    def __init__(self, num_swarms: int, *, rng_mode: str = "per_swarm", parallel_threshold: int | None = None,
                 **options: Any) -> None:
        self.config = AESFlockConfig.from_kwargs(**options)
        self.swarms = BatchedSwarms(self.config, num_swarms, per_robot_gains=True, rng_mode=rng_mode,
                                    parallel_threshold=parallel_threshold)
        self.num_swarms = self.swarms.num_swarms
        self.n_robots = self.config.n_robots
        super().__init__(self.num_swarms * self.n_robots, self.config.task_spec.local_observation_space(self.swarms.lattice),
                         self.config.task_spec.action_space())
        self.swarm_infos: dict[str, np.ndarray] = {}
        self._failed = np.zeros(self.num_envs, dtype=bool)
        self._failed_index = np.zeros(0, dtype=np.intp)
        self._info_template: list[dict[str, Any]] = []

    def reset(self) -> np.ndarray:
        self._reset_all()
        self.swarm_infos = self.swarms.reset_info_columns()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._note_failed()
        return self._flat(self.swarms.local_observations())

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        swarms, b_count, n = self.swarms, self.num_swarms, self.n_robots
        actions = action_batch(self._actions, (self.num_envs, 3)).reshape(b_count, n, 3)
        local = self.config.reward_mode == "local"
        failing = swarms._failing
        outcome = swarms.step(actions, want_local_reward=local)
        results = outcome.results
        observations = swarms.local_observations()
        terminated, truncated = results["terminated"], results["truncated"]
        if local:
            assert outcome.local_reward is not None  # asked for
            rewards = outcome.local_reward.astype(np.float32).reshape(-1)
        else:
            rewards = np.repeat(results["reward_total"].astype(np.float32), n)
        self.swarm_infos = swarms.info_columns(results)
        done = terminated | truncated
        robot_done = np.repeat(done, n)
        any_done = np.count_nonzero(done) > 0
        newly_failed = False
        if failing:
            # A robot that failed before this step: zero observation (the engine's), reward 0, done
            # False and info["active"] False until its swarm's episode ends. (The failed rows change
            # only when robots fail or swarms reset, so their infos' template is kept between steps;
            # each row still gets its own dict.)
            infos = list(map(dict.copy, self._info_template))
            if self._failed_index.size:
                rewards[self._failed_index] = 0.0
            newly_failed = swarms.failed_in_last_step > 0
            if newly_failed:
                # Failed in this step: the robot's sub-episode ends, with its terminal_observation.
                newly = np.flatnonzero(~self._failed & ~swarms.alive.reshape(-1) & ~robot_done)
                flat = observations.reshape(-1, observations.shape[-1])
                for k in newly.tolist():
                    infos[k]["terminal_observation"] = flat[k].copy()
                    infos[k]["TimeLimit.truncated"] = False
                    infos[k]["active"] = np.False_
                flat[newly] = 0.0
                robot_done[newly] = True
        else:
            infos = [{} for _ in range(self.num_envs)]
        if any_done:
            index = np.flatnonzero(done)
            cut = truncated & ~terminated
            for b in index:
                for i in range(b * n, (b + 1) * n):
                    info = infos[i] = {}  # (a failed robot's "active" ends with its swarm's episode)
                    info["terminal_observation"] = observations[b, i - b * n].copy()
                    info["TimeLimit.truncated"] = bool(cut[b])
            swarms.reset(done)
            fresh = swarms.local_observations(index)
            observations[index] = fresh[index]
        if failing and (newly_failed or any_done):
            self._note_failed()
        return self._flat(observations), rewards, robot_done, infos

    def _note_failed(self) -> None:
        """The rows of robots failed so far in their swarms' episodes (from the engine's alive mask)."""
        self._failed = ~self.swarms.alive.reshape(-1)
        self._failed_index = np.flatnonzero(self._failed)
        inactive = {"active": np.False_}
        self._info_template = [inactive if failed else {} for failed in self._failed.tolist()]

    @staticmethod
    def _flat(observations: np.ndarray) -> np.ndarray:
        return observations.reshape(-1, observations.shape[-1])


def _info_rows(columns: dict[str, np.ndarray], count: int) -> list[dict[str, Any]]:
    """One dict of numpy scalars per env from (B,) columns (the single env's info of that swarm)."""
    keys = list(columns)
    return [dict(zip(keys, row)) for row in zip(*columns.values())] if keys else [{} for _ in range(count)]


__all__ = ["AESFlockRobotVecEnv", "AESFlockSB3VecEnv"]
