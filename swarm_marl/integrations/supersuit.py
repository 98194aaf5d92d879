"""The per-robot ParallelEnv as an SB3 ``VecEnv`` through SuperSuit, with SuperSuit 3.11's gaps fixed.

Parameter sharing the usual way: ``supersuit.pettingzoo_env_to_vec_env_v1`` turns the ParallelEnv
into a vector env with one sub-env per robot, ``supersuit.concat_vec_envs_v1`` concatenates copies
of it (index ``copy * N + robot``), and SB3 trains one network on all of them. With SuperSuit 3.11
and SB3 2.9 three things break, and :class:`SB3SuperSuitVecEnv` replaces SuperSuit's
``SB3VecEnvWrapper`` (whose inner vector env it reuses) to fix them:

1. Seeding. SB3 seeds with ``env.seed(seed)`` (``PPO(..., seed=s)`` does it at construction) and
   passes the seed at the next ``reset()``. SuperSuit's wrapper forwards ``seed`` to its inner
   ``ConcatVecEnv``, which has no ``seed`` method (``AttributeError: 'ConcatVecEnv' object has no
   attribute 'seed'``). Here ``seed`` stores the seed and the next ``reset`` calls the inner
   ``reset(seed=seed)``, which gives copy ``i`` the seed ``seed + i``. Episodes after the first
   continue each env's own generator, so a run is reproducible from its seed.
2. Time limits. SuperSuit returns ``dones = terminations | truncations`` and drops the
   truncations, so SB3 treats the time limit as a terminal state and never bootstraps from the
   value of the last state. Here ``info["TimeLimit.truncated"]`` is set for every robot whose
   episode ended by truncation and not by termination (what SB3 reads: on-policy learners add
   ``gamma * V(terminal_observation)`` to the last reward, off-policy replay buffers keep
   ``done = 0``). SuperSuit's ``info["terminal_observation"]`` (the robot's observation at the
   end, before the automatic reset) is kept and checked to be present.
3. Final infos. At the end of an episode SuperSuit merges the *next* episode's reset info into the
   last step's info (``{**step_info, **reset_info}``), so the last step's ``polarisation``,
   ``mean_force`` and ``step`` are replaced by the new episode's. :class:`ResetInfoUnder` wraps the
   ParallelEnv so that reset infos arrive under the key ``"reset_info"`` and the step's values
   survive; ``SB3SuperSuitVecEnv.reset_infos`` (SB3's attribute for them) holds them unwrapped.

Rewards, observations and actions pass through unchanged (SuperSuit already gives float32 rewards
and stacked float32 observations).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import supersuit as ss
from pettingzoo.utils.env import ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

#: Key under which :class:`ResetInfoUnder` puts each agent's reset info.
RESET_INFO_KEY = "reset_info"


class ResetInfoUnder(BaseParallelWrapper):
    """A ParallelEnv whose ``reset`` infos are ``{agent: {"reset_info": info}}``.

    So that SuperSuit's merge of the next episode's reset info into the last step's info (see the
    module docstring) cannot overwrite the step's own values.
    """

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        observations, infos = self.env.reset(seed=seed, options=options)
        return observations, {agent: {RESET_INFO_KEY: info} for agent, info in infos.items()}


class SB3SuperSuitVecEnv(VecEnv):
    """SB3 ``VecEnv`` over SuperSuit's concatenated vector env, with seeding and truncation fixed.

    ``venv`` is what ``concat_vec_envs_v1(..., base_class="stable_baselines3")`` returns (its
    ``.venv`` is used) or the Gymnasium-style vector env itself. ``agents_per_swarm`` is N.
    """

    def __init__(self, venv: Any, agents_per_swarm: int) -> None:
        inner = getattr(venv, "venv", venv)
        if inner.num_envs % agents_per_swarm:
            raise ValueError(f"agents_per_swarm={agents_per_swarm} must divide num_envs={inner.num_envs}")
        self.inner = inner  # before VecEnv.__init__, which reads render_mode through get_attr
        super().__init__(inner.num_envs, inner.observation_space, inner.action_space)
        self.agents_per_swarm = int(agents_per_swarm)
        self.n_swarms = inner.num_envs // agents_per_swarm
        self.render_mode = getattr(inner, "render_mode", None)
        self._next_seed: int | None = None
        self._actions: np.ndarray | None = None

    # -------------------------------------------------------------------------- seeding
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next ``reset``: copy ``i`` of the swarm gets ``seed + i`` (all its robots share it)."""
        self._next_seed = None if seed is None else int(seed)
        if seed is None:
            return [None] * self.num_envs
        return [int(seed) + index // self.agents_per_swarm for index in range(self.num_envs)]

    def reset(self) -> VecEnvObs:
        seed, self._next_seed = self._next_seed, None
        observations, infos = self.inner.reset(seed=seed)
        self.reset_infos = [info.get(RESET_INFO_KEY, info) for info in infos]
        self._reset_seeds()
        self._reset_options()
        return observations

    # ----------------------------------------------------------------------------- steps
    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, terminations, truncations, infos = self.inner.step(self._actions)
        terminations = np.asarray(terminations, dtype=bool)
        truncations = np.asarray(truncations, dtype=bool)
        dones = terminations | truncations
        for index in np.flatnonzero(dones):
            info = infos[index]
            if "terminal_observation" not in info:
                raise RuntimeError(f"SuperSuit gave no terminal_observation for env {index} at the end of its episode")
            info["TimeLimit.truncated"] = bool(truncations[index] and not terminations[index])
        return observations, np.asarray(rewards, dtype=np.float32), dones, infos

    # ------------------------------------------------------------------ the rest of VecEnv
    def close(self) -> None:
        self.inner.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.inner, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise NotImplementedError("SB3SuperSuitVecEnv does not set attributes of the robots' envs")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        raise NotImplementedError("SB3SuperSuitVecEnv does not call methods of the robots' envs")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


def make_shared_vec_env(parallel_env: ParallelEnv, n_copies: int = 1) -> SB3SuperSuitVecEnv:
    """``n_copies`` swarms of ``parallel_env`` as one SB3 ``VecEnv`` with one sub-env per robot.

    Goes through ``supersuit.pettingzoo_env_to_vec_env_v1`` and ``concat_vec_envs_v1`` (copies
    made by SuperSuit's cloudpickle round trip, stepped in this process), then fixes seeding,
    truncation flags and final infos (see the module docstring). Every robot of every copy must
    stay in the episode to its end: with robot failures, make the env with ``failed_agents="mask"``
    (SuperSuit refuses agents that leave); the copies keep the failures (docs/failures.md, Copies).
    """
    agents_per_swarm = len(parallel_env.possible_agents)
    venv = ss.pettingzoo_env_to_vec_env_v1(ResetInfoUnder(parallel_env))
    venv = ss.concat_vec_envs_v1(venv, int(n_copies), num_cpus=0, base_class="stable_baselines3")
    return SB3SuperSuitVecEnv(venv, agents_per_swarm)
