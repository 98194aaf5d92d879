"""The :class:`~swarm_marl.api.Policy` of every SB3 learner, saved as tensors and loaded without pickles.

:class:`SB3Policy` acts with batched deterministic actions and is saved as ``policy.json`` plus
``weights.pt`` (tensors only, loaded with ``torch.load(weights_only=True)``, so loading a saved
policy unpickles nothing).

Pickles: SB3's own ``model.save`` writes a ``.zip`` whose objects ``model.load`` unpickles, which can
run arbitrary code. ``SB3Policy.model`` (the trained SB3 model without its replay buffer, ``None`` after
loading) can still be saved that way, but load such zips only from trusted sources.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy

from swarm_marl.algorithms.policy_io import (
    WEIGHTS_FILE,
    load_torch_state,
    own_policy_metadata,
    save_policy_metadata_of,
    save_torch_state,
    spaces_of,
)
from swarm_marl.api import Setting


class SB3Policy:
    """A trained SB3 policy as a swarm_marl :class:`~swarm_marl.api.Policy`.

    ``act`` is deterministic: the actor's output for DDPG/TD3, the Gaussian's mean for TRPO/PPO.
    ``model`` is the SB3 model after training, without its replay buffer (None for a loaded
    policy); ``model.save`` writes a pickle-based zip (trusted sources only), ``save`` writes
    tensors only.
    """

    def __init__(
        self,
        policy: BasePolicy,
        setting: Setting,
        *,
        algorithm: str,
        hyperparameters: Mapping[str, Any],
        env_options: Mapping[str, Any],
        model: BaseAlgorithm | None = None,
    ) -> None:
        self.policy = policy
        self.setting: Setting = setting
        self.algorithm = algorithm
        self.hyperparameters = dict(hyperparameters)
        self.env_options = dict(env_options)
        self.model = model
        self.policy.set_training_mode(False)
        box, observation_space = policy.action_space, policy.observation_space
        assert isinstance(box, spaces.Box) and isinstance(observation_space, spaces.Box)
        self._low = box.low.astype(np.float32)
        self._high = box.high.astype(np.float32)
        self._obs_shape = tuple(observation_space.shape)

    def act(self, observations: np.ndarray) -> np.ndarray:
        """(B, C, side, side) -> (B, 3) centralised, (M, obs_dim) -> (M, 3) decentralised; float32 in [0, 1]."""
        observations = np.asarray(observations, dtype=np.float32)
        if observations.ndim != len(self._obs_shape) + 1 or observations.shape[1:] != self._obs_shape:
            raise ValueError(
                f"{self.setting} observations must have shape (batch, *{self._obs_shape}), got {observations.shape}"
            )
        self.policy.set_training_mode(False)
        with th.no_grad():
            actions = self.policy._predict(th.as_tensor(observations), deterministic=True).numpy()
        if self.policy.squash_output:
            actions = self.policy.unscale_action(actions)
        return np.clip(actions, self._low, self._high).astype(np.float32, copy=False)

    def save(self, path: str | Path) -> None:
        """Write ``policy.json`` and ``weights.pt`` (the SB3 policy's state dict) under ``path``."""
        save_policy_metadata_of(self, path)
        state = {name: tensor.detach().cpu().clone() for name, tensor in self.policy.state_dict().items()}
        save_torch_state(Path(path) / WEIGHTS_FILE, {"policy": state})


def load_sb3_policy(
    algorithm: Any, path: str | Path, build: Callable[[spaces.Box, spaces.Box], BasePolicy]
) -> SB3Policy:
    """Rebuild the policy that ``algorithm``'s class saved under ``path`` (no pickle is loaded).

    ``build(observation_space, action_space)`` must construct the same SB3 policy class with the
    same architecture; the spaces come from the saved env options.
    """
    metadata = own_policy_metadata(path, algorithm)
    observation_space, action_space = spaces_of(metadata.setting, metadata.env_options)
    policy = build(observation_space, action_space)
    state = load_torch_state(Path(path) / WEIGHTS_FILE)
    policy.load_state_dict(state["policy"])
    return SB3Policy(
        policy,
        metadata.setting,
        algorithm=metadata.algorithm,
        hyperparameters=metadata.hyperparameters,
        env_options=metadata.env_options,
    )


def constant_schedule(value: float) -> Callable[[float], float]:
    """SB3's learning-rate schedule for a constant rate (a picklable callable)."""
    from stable_baselines3.common.utils import ConstantSchedule

    return ConstantSchedule(value)
