"""The plug-in algorithm API: what every algorithm run through the benchmark implements.

Shared by both sides: the algorithms implement these protocols and the evaluation code
(:mod:`swarm_marl.rollout`, :mod:`swarm_marl.benchmark`) calls them, so they live at the top of the
package, below both and importing neither.

An *algorithm* trains from an environment factory, a budget in environment steps and a seed, and
returns a *policy*. A policy maps observations to normalised actions in [0, 1]^3 and can be saved
and loaded. Bundled baselines and third-party algorithms implement the same two protocols and are
found the same way (:func:`swarm_marl.algorithms.get_algorithm`): by entry point in the
``swarm_marl.algorithms`` group, or by a ``"package.module:Name"`` string.

Settings:

* ``"centralised"``: the env factory returns the Gymnasium env ``swarm_marl/AESFlock-v0``
  (:class:`swarm_marl.AESFlockCentralisedEnv`); a policy maps images (B, C, side, side) to
  actions (B, 3), one set of gains per swarm.
* ``"decentralised"``: the env factory returns the PettingZoo ParallelEnv ``aes_flock_v0``; a
  policy maps per-robot observations (M, obs_dim) to actions (M, 3), M robots in any number of
  swarms (so it applies to any N).

An *environment step* is one control step of one swarm (all its robots at once) in both settings,
so budgets are comparable.

Seed groups (optional): an algorithm that can train several seeds at once in one process defines
``train_seeds(env_factory, total_steps, seeds, callbacks) -> list[Policy]`` (see
:class:`SeedGroupAlgorithm`). ``swarm-marl bench`` then trains the pending runs that differ only by
seed in one such call; it calls ``train`` for algorithms without it. Each seed must stay exactly an
independent run: the policy of seed s must not depend on which other seeds share the call (the
bundled ``ddpg_batched`` and ``td3_shared_batched`` give bit-identical parameters either way), so
that a resumed sweep, which regroups the unfinished seeds, trains the same policies.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

Setting = Literal["centralised", "decentralised"]
SETTINGS: tuple[Setting, ...] = ("centralised", "decentralised")

#: Builds a fresh environment of the algorithm's setting; called with no arguments.
EnvFactory = Callable[[], Any]


@dataclass(frozen=True)
class EpisodeRecord:
    """Learning-curve data of one finished training episode (the paper's Fig. 5)."""

    episode: int
    """0-based index of the episode within the run (over all parallel envs, in finishing order)."""
    env_steps: int
    """Environment steps taken in the run when the episode finished."""
    episode_return: float
    """Sum of the (team) rewards of the episode."""
    mean_force: float
    """Mean over the episode's steps of F at the applied gains."""
    final_polarisation: float
    """Polarisation at the episode's last step."""
    length: int
    """Steps in the episode."""
    diverged: bool = False


class TrainingCallback:
    """Receives progress during training. Subclass and override what you need; all are no-ops."""

    def on_start(self, total_steps: int) -> None:
        """Called once before the first environment step."""

    def on_progress(self, env_steps: int, total_steps: int) -> None:
        """Called now and then (at least once per episode) with the steps taken so far."""

    def on_episode(self, record: EpisodeRecord) -> None:
        """Called once per finished training episode."""

    def on_end(self, env_steps: int) -> None:
        """Called once after training."""


@runtime_checkable
class Policy(Protocol):
    """A trained (or fixed) policy. Actions are normalised to [0, 1] like the envs' action spaces."""

    setting: Setting

    def act(self, observations: np.ndarray) -> np.ndarray:
        """Batched, deterministic actions: (B, C, side, side) -> (B, 3) centralised,
        (M, obs_dim) -> (M, 3) decentralised. float32, inside [0, 1]."""
        ...

    def save(self, path: str | Path) -> None:
        """Write the policy's own files (weights, config) under ``path`` (a directory), for its
        algorithm's ``load_policy(path)`` to read back. ``swarm-marl bench`` then writes
        ``policy.json`` (algorithm spec, setting, env options, hyperparameters) beside them if the
        policy did not (:func:`swarm_marl.algorithms.save_policy_metadata` writes one itself), so that
        :func:`swarm_marl.algorithms.load_policy`, ``swarm-marl eval`` and ``render`` find the algorithm."""
        ...


@runtime_checkable
class Algorithm(Protocol):
    """A training algorithm. Instances hold their hyperparameters; ``train`` may be called again.

    Optional attribute, read with ``getattr`` (so it is not part of the checked protocol):

    * ``allowed_env_overrides``: the env options (:class:`swarm_marl.config.AESFlockConfig` field
      names) that this algorithm's policies may carry in an ``env_overrides`` mapping, applied on top
      of the evaluation env's options (:func:`swarm_marl.algorithms.policy_env_options`). Empty when
      absent: the evaluation env is the scenario's, and ``load_policy`` refuses a saved policy
      carrying any other option, naming it. Only ``fixed_gains`` declares one
      (``action_bounds_override``, to act at model level).
    """

    name: str
    setting: Setting

    def train(
        self,
        env_factory: EnvFactory,
        total_steps: int,
        seed: int,
        callback: TrainingCallback | None = None,
    ) -> Policy:
        """Train for ``total_steps`` environment steps from ``seed`` and return the policy."""
        ...

    def load_policy(self, path: str | Path) -> Policy:
        """Load a policy written by :meth:`Policy.save` of this algorithm's policies."""
        ...


@runtime_checkable
class SeedGroupAlgorithm(Algorithm, Protocol):
    """An :class:`Algorithm` that also trains several independent seeds in one call."""

    def train_seeds(
        self,
        env_factory: EnvFactory,
        total_steps: int,
        seeds: Sequence[int],
        callbacks: Sequence[TrainingCallback | None] | None = None,
    ) -> list[Policy]:
        """Train one run per seed, ``total_steps`` environment steps each, and return their policies
        in the order of ``seeds``. ``callbacks[i]`` (one per seed, or None) receives seed i's
        progress and episodes exactly as ``train``'s callback would. Seed i's policy must equal, up
        to floating point, what a call with ``seeds=[seeds[i]]`` returns."""
        ...
