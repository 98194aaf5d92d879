"""The base of the four SB3 learners: the training loop around their SB3 model, and their policies."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar

from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy

from swarm_marl.algorithms.common.checks import checked_budget, training_env
from swarm_marl.algorithms.common.sb3_policy import SB3Policy, constant_schedule, load_sb3_policy
from swarm_marl.algorithms.common.sb3_training import EpisodeRecorder, run_learner, seed_training_envs
from swarm_marl.algorithms.common.threads import torch_threads
from swarm_marl.algorithms.registry import algorithm_spec
from swarm_marl.api import EnvFactory, Setting, TrainingCallback

#: A learner's SB3 policy class (what its ``policy_spec`` names and its ``make_model`` receives).
PolicyT = TypeVar("PolicyT", bound=BasePolicy)


class SB3Learner(Generic[PolicyT]):
    """What the four SB3 learners share: the training loop around their model, and their policies.

    A learner (a frozen dataclass) provides ``setting``, ``torch_threads``, ``policy_spec()``,
    ``make_recorder(env_options)`` (its vectorised, episode-recording training env, built from the
    factory env's options), ``model_class`` (the SB3 algorithm) and
    ``model_options(recorder, total_steps)`` (its hyperparameters under SB3's names);
    ``policy_learning_rate`` is the rate of the policy object's optimiser.
    """

    setting: ClassVar[Setting]
    model_class: ClassVar[type[BaseAlgorithm]]
    #: SB3 seeds numpy's global generator, which takes seeds below 2**32 (read by the benchmark's planner,
    #: so a suite with a larger training seed fails when planned, not mid-sweep).
    max_seed: ClassVar[int] = 2**32 - 1
    torch_threads: int

    @property
    def policy_learning_rate(self) -> float:
        return self.learning_rate  # type: ignore[attr-defined]

    def policy_spec(self) -> tuple[type[PolicyT], dict[str, Any]]:  # pragma: no cover - provided by the learner
        raise NotImplementedError

    def make_recorder(self, env_options: dict[str, Any]) -> EpisodeRecorder:  # pragma: no cover - provided by the learner
        raise NotImplementedError

    def model_options(self, recorder: EpisodeRecorder, total_steps: int) -> dict[str, Any]:  # pragma: no cover - provided by the learner
        raise NotImplementedError

    def make_model(
        self, recorder: EpisodeRecorder, policy_class: type[PolicyT], policy_kwargs: dict[str, Any], total_steps: int, seed: int
    ) -> BaseAlgorithm:
        """The SB3 model of a run: every learner's on CPU, seeded with the run's seed."""
        return self.model_class(policy_class, recorder, policy_kwargs=policy_kwargs, seed=seed, device="cpu",
                                **self.model_options(recorder, total_steps))

    def train(
        self, env_factory: EnvFactory, total_steps: int, seed: int, callback: TrainingCallback | None = None
    ) -> SB3Policy:
        """Train for ``total_steps`` environment steps (swarm control steps) from ``seed``."""
        checked_budget(total_steps, seed)
        env_options = training_env(env_factory, self.setting)[1]
        with torch_threads(self.torch_threads):
            recorder = self.make_recorder(env_options)
            policy_class, policy_kwargs = self.policy_spec()
            model = self.make_model(recorder, policy_class, policy_kwargs, total_steps, int(seed))
            seed_training_envs(recorder, seed)
            run_learner(model, recorder, total_steps, callback)
        return SB3Policy(
            model.policy,
            self.setting,
            algorithm=algorithm_spec(self),
            hyperparameters=dataclasses.asdict(self),  # type: ignore[call-overload]
            env_options=env_options,
            model=model,
        )

    def build_policy(self, observation_space: spaces.Box, action_space: spaces.Box) -> BasePolicy:
        """A fresh policy network of this learner's architecture (what loading fills with weights)."""
        policy_class, policy_kwargs = self.policy_spec()
        return policy_class(observation_space, action_space, constant_schedule(self.policy_learning_rate), **policy_kwargs)

    def load_policy(self, path: str | Path) -> SB3Policy:
        """Load a policy saved by one of this learner's policies (tensors only, no pickle)."""
        return load_sb3_policy(self, path, self.build_policy)
