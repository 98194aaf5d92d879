"""``AESFlockVectorEnv``: B centralised AES tasks as one Gymnasium ``VectorEnv`` over the batched core.

Equal, swarm by swarm, to ``gymnasium.vector.SyncVectorEnv`` over B
:class:`swarm_marl.envs.centralised.AESFlockCentralisedEnv` (same observations, rewards, reward
terms, metrics, divergence and truncation rules, seeds ``s + b``), but stepped as one array
operation: no Python object per swarm, one kernel call per step.

Autoreset follows Gymnasium 1.x and is declared in ``metadata["autoreset_mode"]``:

* ``AutoresetMode.NEXT_STEP`` (default, as ``SyncVectorEnv``): a swarm whose episode ended in step t
  is reset by step t + 1, which ignores its action and returns its reset observation with reward 0,
  ``terminated = truncated = False`` and its reset info.
* ``AutoresetMode.SAME_STEP``: the ended swarm is reset within step t; its last observation and
  info are in ``info["final_obs"]`` (object array) and ``info["final_info"]``, and the returned
  observation and top-level info are those of the reset.

``info`` is Gymnasium's vector form: one (B,) array per key with a boolean ``"_key"`` mask; the
keys are those of the single env (flat and numeric, the same at reset and at every step; see the
single env's Info table). ``reset(options={"reset_mask": mask})`` resets
only some swarms; ``options["positions"]`` (N, 2) or (B, N, 2) and ``options["headings"]`` set
exact states, ``options["failures"]`` (a sequence of B mappings robot -> step, None entries drawing
as configured) the failure schedules (see the single env's Robot failures); other keys, or options that are not a dict, raise ``ValueError`` before anything
changes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from swarm_marl.config import AESFlockConfig
from swarm_marl.engine import BatchedSwarms, SeedLike, swarm_seeds
from swarm_marl.engine.validation import numeric_array, readonly, reset_options


class AESFlockVectorEnv(VectorEnv):
    """B copies of the centralised env (``swarm_marl/AESFlock-v0`` or ``-v1``, by ``task``) stepped together.

    Arguments: ``num_envs`` (B), ``autoreset_mode`` (NEXT_STEP or SAME_STEP), ``rng_mode``
    ("per_swarm": parity with single envs; "shared": one generator), ``parallel_threshold``
    (B x N from which threads are used; default the core's), and every
    :class:`swarm_marl.config.AESFlockConfig` option.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        rng_mode: str = "per_swarm",
        parallel_threshold: int | None = None,
        **options: Any,
    ) -> None:
        autoreset_mode = AutoresetMode(autoreset_mode)
        if autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode={autoreset_mode!r} is invalid: expected NEXT_STEP or SAME_STEP")
        self.config = AESFlockConfig.from_kwargs(**options)
        self.config.check_centralised()
        self.swarms = BatchedSwarms(self.config, num_envs, rng_mode=rng_mode, parallel_threshold=parallel_threshold)
        self.num_envs = self.swarms.num_swarms
        self.autoreset_mode = autoreset_mode
        self.metadata = {**type(self).metadata, "autoreset_mode": autoreset_mode}
        self.render_mode = None
        config = self.config
        self.single_observation_space = config.task_spec.image_space(config.n_robots, config.image_channels,
                                                                     config.side)
        self.single_action_space = config.task_spec.action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    # ------------------------------------------------------------------------------- API
    def reset(
        self, *, seed: SeedLike = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        given = reset_options(options, ("reset_mask", "positions", "headings", "failures"))
        mask = given.get("reset_mask")
        if mask is None:
            mask = np.ones(self.num_envs, dtype=bool)
        elif not (isinstance(mask, np.ndarray) and mask.shape == (self.num_envs,) and mask.dtype == np.bool_
                  and mask.any()):
            raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) with a True")
        index = self.swarms.reset(mask, swarm_seeds(seed, self.num_envs), given.get("positions"),
                                  given.get("headings"), given.get("failures"))
        self._started = True
        self._autoreset[index] = False
        infos = _merge({}, _reset_columns(self.swarms), mask)
        return self.swarms.centralised_images(), infos

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise ResetNeeded("Cannot call step() before calling reset()")
        swarms = self.swarms
        actions = numeric_array(actions, "actions")  # bool, complex, strings, objects: TypeError, not cast
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            resetting = self._autoreset.copy()
            active = ~resetting
            if resetting.any():
                actions = np.where(resetting[:, None], 0.5, actions) if actions.shape == (self.num_envs, 3) else actions
            outcome = swarms.step(actions, active) if active.any() else None
            if resetting.any():
                swarms.reset(resetting)
            observations = swarms.centralised_images()
            rewards = np.zeros(self.num_envs)
            terminated = np.zeros(self.num_envs, dtype=bool)
            truncated = np.zeros(self.num_envs, dtype=bool)
            infos: dict[str, Any] = {}
            if outcome is not None:
                results = outcome.results
                rewards[active] = results["reward_total"][active]
                terminated[active] = results["terminated"][active]
                truncated[active] = results["truncated"][active]
                _merge(infos, _step_infos(swarms, results), active)
            if resetting.any():
                _merge(infos, _reset_columns(swarms), resetting)
            self._autoreset = terminated | truncated
            return observations, rewards, terminated, truncated, infos

        results = swarms.step(actions).results
        rewards = results["reward_total"].copy()
        terminated, truncated = results["terminated"].copy(), results["truncated"].copy()
        observations = swarms.centralised_images()
        infos = {}
        step_infos = _step_infos(swarms, results)
        done = terminated | truncated
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for b in np.flatnonzero(done):
                final_obs[b] = observations[b].copy()
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = _merge({}, step_infos, done), done.copy()
            swarms.reset(done)
            observations = swarms.centralised_images()
            live = ~done
            if live.any():
                _merge(infos, step_infos, live)
            _merge(infos, _reset_columns(swarms), done)
        else:
            _merge(infos, step_infos, np.ones(self.num_envs, dtype=bool))
        return observations, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        pass

    # ---------------------------------------------------------------- exact-state views
    @property
    def positions(self) -> np.ndarray:
        """(B, N, 2) read-only robot positions."""
        return readonly(self.swarms.positions)

    @property
    def headings(self) -> np.ndarray:
        """(B, N) read-only headings in (-pi, pi]."""
        return readonly(self.swarms.headings)


# ------------------------------------------------------------------------------ infos
def _reset_columns(swarms: BatchedSwarms) -> dict[str, Any]:
    """The single env's reset info as (B,) columns (valid for the swarms just reset)."""
    return swarms.reset_info_columns()


def _step_infos(swarms: BatchedSwarms, results: np.ndarray) -> dict[str, Any]:
    """The single env's step info as full (B,) columns (masks are added by :func:`_merge`)."""
    return swarms.info_columns(results)


def _merge(infos: dict[str, Any], columns: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """Write ``columns[key][mask]`` into ``infos`` in Gymnasium's vector-info form (value + ``_key`` mask)."""
    everyone = bool(mask.all())
    for key, value in columns.items():
        if everyone and key not in infos:  # the common case: a copy, no masked writes
            infos[key] = np.array(value)
        else:
            value = np.asarray(value)
            if key not in infos:
                infos[key] = np.zeros_like(value)
            infos[key][mask] = value[mask]
        previous = infos.get(f"_{key}")
        infos[f"_{key}"] = mask.copy() if previous is None else previous | mask
    return infos
