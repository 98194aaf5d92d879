"""What every Stable-Baselines3 learner of swarm_marl shares: episode records, the budget, policies.

* :class:`EpisodeRecorder` wraps an SB3 ``VecEnv`` and turns each finished episode into an
  :class:`~swarm_marl.api.EpisodeRecord`, for one swarm per env (centralised) or for
  groups of ``agents_per_swarm`` consecutive envs that are the robots of one swarm (decentralised,
  through SuperSuit). It also writes SB3's ``info["episode"]`` so SB3's own logger sees returns.
* :class:`BudgetCallback` forwards records and progress to a
  :class:`~swarm_marl.api.TrainingCallback` and holds the budget exact: a run takes
  exactly ``total_steps`` environment steps (swarm control steps), rounded up to a multiple of the
  number of swarms stepped in parallel. An on-policy learner collects its last, partial batch but
  does not train on it (SB3 would otherwise overshoot to a whole batch).
* :class:`LeanTD3TrainMixin` is SB3's ``TD3.train`` (hence DDPG's) with the same arithmetic and less
  overhead (a few percent per DDPG step); ``tests/test_learners_common.py`` holds it to SB3's own
  ``train`` parameter for parameter.
* :class:`GaussianFisherTRPOMixin` gives sb3-contrib's TRPO its curvature in closed form (the same
  matrix; 1.4x the steps per second of the paper's TRPO here), also held to sb3-contrib's own.
* :class:`SB3Policy` is the :class:`~swarm_marl.api.Policy` of every SB3 learner: batched
  deterministic actions, saved as ``policy.json`` plus ``weights.pt`` (tensors only, loaded with
  ``torch.load(weights_only=True)``, so loading a saved policy unpickles nothing).

Pickles: SB3's own ``model.save`` writes a ``.zip`` whose objects ``model.load`` unpickles, which can
run arbitrary code. ``SB3Policy.model`` (the trained SB3 model without its replay buffer, ``None`` after loading)
can still be saved that way, but load such zips only from trusted sources.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeVar

import numpy as np
import torch as th
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise, VectorizedActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from swarm_marl.algorithms.policy_io import (
    PolicyMetadata,
    load_torch_state,
    read_policy_metadata,
    save_policy_metadata_of,
    save_torch_state,
)
from swarm_marl.algorithms.registry import algorithm_spec, resolve_algorithm_class
from swarm_marl.algorithms.train_checks import checked_budget, training_env
from swarm_marl.api import EnvFactory, EpisodeRecord, Setting, TrainingCallback
from swarm_marl.envs.aes_flock import AESFlockEnv
from swarm_marl.envs.centralised import AESFlockCentralisedEnv
from swarm_marl.seeding import training_seeds

if TYPE_CHECKING:  # the mixins below are only ever mixed into these classes
    from sb3_contrib import TRPO as _TRPOBase
    from stable_baselines3 import TD3 as _TD3Base
else:
    _TD3Base = _TRPOBase = object

#: File holding a saved policy's tensors, beside ``policy.json``.
WEIGHTS_FILE = "weights.pt"


# ----------------------------------------------------------------------------- set-up helpers
@contextlib.contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the block with ``torch.set_num_threads(count)`` and restore the previous count after.

    One thread: for these small networks it measured several times faster than two on the 2-core
    development machine (intra-op threading costs more than it saves at batch 32).
    """
    previous = th.get_num_threads()
    th.set_num_threads(int(count))
    try:
        yield
    finally:
        th.set_num_threads(previous)


def as_int_tuple(instance: Any, *names: str) -> None:
    """Frozen-dataclass fields given as lists (from JSON) become tuples of ints."""
    for name in names:
        object.__setattr__(instance, name, tuple(int(v) for v in getattr(instance, name)))


def check_positive(instance: Any, *names: str) -> None:
    """``ValueError`` naming the first field of ``names`` that is not a number > 0."""
    for name in names:
        value = getattr(instance, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise ValueError(f"{name}={value!r} is invalid: expected a number > 0")


def seed_training_envs(recorder: EpisodeRecorder, seed: int) -> None:
    """Seed the next reset with training seeds (never an evaluation seed below 2**31).

    Called after the SB3 model is built: SB3's own ``env.seed(seed)`` at construction would
    otherwise give the envs the run seed itself, which is an evaluation seed."""
    recorder.seed(training_seeds(seed, 1)[0])


def spaces_of(setting: Setting, env_options: Mapping[str, Any]) -> tuple[spaces.Box, spaces.Box]:
    """(observation space, action space) of one agent of the setting's env with these options."""
    options: dict[str, Any] = {
        name: tuple(value) if isinstance(value, list) else value for name, value in env_options.items()
    }
    if setting == "centralised":
        centralised = AESFlockCentralisedEnv(**options)
        observation_space, action_space = centralised.observation_space, centralised.action_space
    else:
        env = AESFlockEnv(**options)
        agent = env.possible_agents[0]
        observation_space, action_space = env.observation_space(agent), env.action_space(agent)
    assert isinstance(observation_space, spaces.Box) and isinstance(action_space, spaces.Box)
    return observation_space, action_space


# --------------------------------------------------------------------------- episode records
class EpisodeRecorder(VecEnvWrapper):
    """Builds an :class:`EpisodeRecord` per finished episode of the swarms in an SB3 ``VecEnv``.

    Env index ``j * agents_per_swarm + r`` is robot ``r`` of swarm ``j`` (SuperSuit's layout); with
    ``agents_per_swarm=1`` every env is one centralised swarm. The episode return is the sum over
    steps of the swarm's mean reward over its robots (the team reward itself in "team" mode, as
    :func:`swarm_marl.rollout.run_episode` measures it). Each step's ``info`` must be the env's
    step info (``mean_force``, ``polarisation``, ``diverged``); the final step's ``info`` must not be
    overwritten by the next episode's reset info (see ``supersuit_adapter``).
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
        self._returns = np.zeros(self.n_swarms)
        self._force_sums = np.zeros(self.n_swarms)
        self._lengths = np.zeros(self.n_swarms, dtype=np.int64)
        self._start = time.monotonic()

    def reset(self) -> Any:
        self._returns[:] = 0.0
        self._force_sums[:] = 0.0
        self._lengths[:] = 0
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
            self._returns += rewards
            swarm_infos = infos
            swarm_dones = dones
        else:
            self._returns += rewards.reshape(self.n_swarms, per_swarm).mean(axis=1)
            swarm_infos = infos[::per_swarm]
            swarm_dones = dones[::per_swarm]
        self._force_sums += [info["mean_force"] for info in swarm_infos]
        self._lengths += 1
        for swarm in np.flatnonzero(swarm_dones):
            info = swarm_infos[swarm]
            length = int(self._lengths[swarm])
            record = EpisodeRecord(
                episode=self.episodes,
                env_steps=self.env_steps,
                episode_return=float(self._returns[swarm]),
                mean_force=float(self._force_sums[swarm] / length),
                final_polarisation=float(info["polarisation"]),
                length=length,
                diverged=bool(info.get("diverged", False)),
            )
            self.records.append(record)
            self.episodes += 1
            # SB3's logger (ep_rew_mean) reads this key, once per swarm episode.
            info["episode"] = {"r": record.episode_return, "l": length, "t": round(time.monotonic() - self._start, 6)}
            self._returns[swarm] = self._force_sums[swarm] = 0.0
            self._lengths[swarm] = 0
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


# ------------------------------------------------------------------------ the lean TD3 update
class LeanTD3TrainMixin(_TD3Base):
    """``TD3.train`` (and so DDPG's) with the same updates and less overhead per gradient step.

    Differences from SB3 2.9's ``TD3.train``, none of which changes a parameter:

    * the actor loss is computed with the critic's parameters frozen (``requires_grad_(False)``),
      so the backward pass computes only dQ/da, not the critic-parameter gradients that SB3 computes
      and then discards at the critic's next ``zero_grad``; since the action joins the critic after
      its convolutions, this also skips the critic's conv backward;
    * the soft target update uses ``torch._foreach_mul_`` / ``_foreach_add_`` over all tensors at
      once, the same two operations SB3's ``polyak_update`` performs tensor by tensor;
    * the target-policy noise is drawn only when it can be non-zero (DDPG sets ``target_noise_clip``
      to 0, so SB3 draws it and clamps it to 0);
    * losses are logged as the mean of detached tensors, converted once per call.
    """

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        assert self.replay_buffer is not None
        if not hasattr(self, "_lean_targets"):
            self._lean_targets: tuple[list[th.Tensor], ...] = (
                list(self.critic.parameters()),
                list(self.critic_target.parameters()),
                list(self.actor.parameters()),
                list(self.actor_target.parameters()),
            )
        critic_params, critic_target_params, actor_params, actor_target_params = self._lean_targets
        target_noise = self.target_policy_noise > 0 and self.target_noise_clip > 0
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            with th.no_grad():
                next_actions = self.actor_target(replay_data.next_observations)
                if target_noise:
                    noise = replay_data.actions.clone().data.normal_(0, self.target_policy_noise)
                    noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                    next_actions = (next_actions + noise).clamp(-1, 1)
                next_q_values = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
                next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
                target_q_values = replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values

            current_q_values = self.critic(replay_data.observations, replay_data.actions)
            critic_loss = sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.detach())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            if self._n_updates % self.policy_delay == 0:
                for param in critic_params:
                    param.requires_grad_(False)
                try:
                    actor_loss = -self.critic.q1_forward(
                        replay_data.observations, self.actor(replay_data.observations)
                    ).mean()
                    actor_losses.append(actor_loss.detach())
                    self.actor.optimizer.zero_grad()
                    actor_loss.backward()
                finally:
                    for param in critic_params:
                        param.requires_grad_(True)
                self.actor.optimizer.step()

                with th.no_grad():
                    th._foreach_mul_(critic_target_params, 1 - self.tau)
                    th._foreach_add_(critic_target_params, critic_params, alpha=self.tau)
                    th._foreach_mul_(actor_target_params, 1 - self.tau)
                    th._foreach_add_(actor_target_params, actor_params, alpha=self.tau)
                if self.critic_batch_norm_stats:
                    polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
                if self.actor_batch_norm_stats:
                    polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", th.stack(actor_losses).mean().item())
        if critic_losses:
            self.logger.record("train/critic_loss", th.stack(critic_losses).mean().item())


# ------------------------------------------------------------------- the fast TRPO curvature
class GaussianFisherTRPOMixin(_TRPOBase):
    """sb3-contrib TRPO with the Fisher-vector product computed in closed form (same matrix).

    sb3-contrib forms the curvature of its KL constraint by differentiating the KL gradient a second
    time (double backward through the whole network), the costliest part of an update with a CNN.
    For a diagonal Gaussian with state-independent log-std, evaluated at the old parameters (where
    CG runs), that Hessian is exactly the Fisher matrix ``J^T diag(1/sigma^2) J`` for the mean's
    Jacobian J, plus 2 on the diagonal for each log-std; so ``F v`` is one forward-mode
    Jacobian-vector product and one backward pass. The scale follows sb3-contrib's KL, which is
    averaged over the batch *and* the action dimensions. ``tests/test_learners_common.py`` holds it
    to sb3-contrib's own product. Needs a policy with ``action_mean(obs)`` (for example
    :class:`~swarm_marl.algorithms.networks.SigmoidGaussianPolicy`) and ``sub_sampling_factor=1``;
    otherwise sb3-contrib's product is used.
    """

    def train(self) -> None:
        self._fisher_cache: _GaussianFisher | None = None
        try:
            super().train()
        finally:
            self._fisher_cache = None

    def hessian_vector_product(
        self, params: list[th.nn.Parameter], grad_kl: th.Tensor, vector: th.Tensor, retain_graph: bool = True
    ) -> th.Tensor:
        if self.sub_sampling_factor != 1 or not hasattr(self.policy, "action_mean"):
            return super().hessian_vector_product(params, grad_kl, vector, retain_graph)
        fisher = getattr(self, "_fisher_cache", None)
        if fisher is None:
            shape = self.observation_space.shape
            assert shape is not None
            observations = np.asarray(self.rollout_buffer.observations).reshape(
                -1, *shape
            )  # the whole batch: the KL's mean
            fisher = self._fisher_cache = _GaussianFisher(
                self.policy, params, th.as_tensor(observations, device=self.device)
            )
        return fisher.product(vector) + self.cg_damping * vector


class _GaussianFisher:
    """Fisher-vector products of a diagonal-Gaussian policy on one batch of observations."""

    def __init__(self, policy: Any, params: list[th.nn.Parameter], observations: th.Tensor) -> None:
        # policy: an ActorCriticPolicy with ``action_mean`` and ``log_std`` (SigmoidGaussianPolicy).
        log_std = policy.log_std
        self.params = params
        self.is_log_std = [param is log_std for param in params]
        self.mean_params = [param for param, is_std in zip(params, self.is_log_std) if not is_std]
        # Where each mean parameter lives, once per (module, attribute): SB3 registers the actor's
        # features extractor under two names, and torch.func.functional_call leaves such aliased
        # parameters as plain tensors afterwards (torch 2.13), so the swap is done here by hand.
        position = {id(param): index for index, param in enumerate(self.mean_params)}
        self.slots = [
            (module, attribute, position[id(param)])
            for module in policy.modules()
            for attribute, param in module._parameters.items()
            if param is not None and id(param) in position
        ]
        self.policy = policy
        self.observations = observations
        self.mean = policy.action_mean(observations)  # graph kept for the vector-Jacobian products
        batch, action_dim = self.mean.shape
        # sb3-contrib's KL is a mean over batch and action dimensions.
        self.mean_weight = th.exp(-2.0 * log_std.detach()) / (batch * action_dim)
        self.log_std_weight = 2.0 / action_dim

    def _mean_tangent(self, tangents: tuple[th.Tensor, ...]) -> th.Tensor:
        """J v: the mean's forward-mode derivative along the parameter tangents ``v``."""
        from torch.autograd import forward_ad

        with forward_ad.dual_level():
            try:
                for module, attribute, index in self.slots:
                    module._parameters[attribute] = forward_ad.make_dual(
                        self.mean_params[index].detach(), tangents[index]
                    )
                tangent = forward_ad.unpack_dual(self.policy.action_mean(self.observations)).tangent
            finally:
                for module, attribute, index in self.slots:
                    module._parameters[attribute] = self.mean_params[index]
        return tangent

    def product(self, vector: th.Tensor) -> th.Tensor:
        pieces, start = [], 0
        for param in self.params:
            pieces.append(vector[start : start + param.numel()].view_as(param))
            start += param.numel()
        tangents = tuple(piece for piece, is_std in zip(pieces, self.is_log_std) if not is_std)
        mean_tangent = self._mean_tangent(tangents)
        mean_products = iter(
            th.autograd.grad(
                self.mean, self.mean_params, grad_outputs=mean_tangent * self.mean_weight, retain_graph=True
            )
        )
        out = [
            (self.log_std_weight * piece if is_std else next(mean_products)).reshape(-1)
            for piece, is_std in zip(pieces, self.is_log_std)
        ]
        return th.cat(out)


# ------------------------------------------------------------------------------------ policies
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


def own_policy_metadata(path: str | Path, algorithm: Any) -> PolicyMetadata:
    """The metadata of the policy under ``path``, which ``algorithm``'s own class must have saved in
    ``algorithm``'s setting; ``ValueError`` naming the path otherwise (every learner's loader checks this)."""
    metadata = read_policy_metadata(path)
    saved_by, this_class = resolve_algorithm_class(metadata.algorithm), type(algorithm)
    if saved_by is not this_class:
        raise ValueError(f"policy at {path} was saved by {metadata.algorithm!r}, not by {this_class.__name__}")
    if metadata.setting != algorithm.setting:
        raise ValueError(f"policy at {path} is {metadata.setting}, but {algorithm.name} is {algorithm.setting}")
    return metadata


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


#: A learner's SB3 policy class (what its ``policy_spec`` names and its ``make_model`` receives).
PolicyT = TypeVar("PolicyT", bound=BasePolicy)


class SB3Learner(Generic[PolicyT]):
    """What the four SB3 learners share: the training loop around their model, and their policies.

    A learner (a frozen dataclass) provides ``setting``, ``torch_threads``, ``policy_spec()``,
    ``make_recorder(env_factory)`` (its vectorised, episode-recording training env) and
    ``make_model(recorder, policy_class, policy_kwargs, total_steps, seed)`` (the SB3 algorithm with
    its hyperparameters); ``policy_learning_rate`` is the rate of the policy object's optimiser.
    """

    setting: ClassVar[Setting]
    torch_threads: int

    @property
    def policy_learning_rate(self) -> float:
        return self.learning_rate  # type: ignore[attr-defined]

    def policy_spec(self) -> tuple[type[PolicyT], dict[str, Any]]:  # pragma: no cover - provided by the learner
        raise NotImplementedError

    def make_recorder(self, env_factory: EnvFactory) -> EpisodeRecorder:  # pragma: no cover - provided by the learner
        raise NotImplementedError

    def make_model(
        self, recorder: EpisodeRecorder, policy_class: type[PolicyT], policy_kwargs: dict[str, Any], total_steps: int, seed: int
    ) -> BaseAlgorithm:  # pragma: no cover - provided by the learner
        raise NotImplementedError

    def train(
        self, env_factory: EnvFactory, total_steps: int, seed: int, callback: TrainingCallback | None = None
    ) -> SB3Policy:
        """Train for ``total_steps`` environment steps (swarm control steps) from ``seed``."""
        checked_budget(total_steps, seed)
        env_options = training_env(env_factory, self.setting)[1]
        with torch_threads(self.torch_threads):
            recorder = self.make_recorder(env_factory)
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
