"""Seed-batched shared-parameter TD3 (``td3_shared_batched``): S seeds of ``td3_shared`` trained together.

The decentralised TD3 as :class:`swarm_marl.algorithms.td3.sb3.SharedTD3` has it (the same
:class:`~swarm_marl.algorithms.td3.hyperparameters.TD3Hyperparameters`; one actor and two critics
shared by every robot, Gaussian exploration per robot in SB3's [-1, 1] scale, uniform warm-up, one
gradient step per environment step), written out in one loop over S
seeds at once (see :mod:`swarm_marl.algorithms.common.seed_batched`):

* the S swarms of N robots are one :class:`~swarm_marl.vector.AESFlockRobotVecEnv` (S x N rows;
  swarm s seeded as seed s's SB3 run seeds its env), so no SuperSuit and no object per robot;
* each seed's actor and twin critics are stacked parameters (the critics as 2S networks);
* the S replay buffers (N robot transitions per step each) are one array.

As for ``ddpg_batched``, the random numbers come from per-seed generators (not the global ones
SB3 uses), and ``tests/test_batched_learners.py`` holds the update to SB3's on the same batch.
What ``SharedTD3`` adds to the shared hyperparameters (``n_copies``, ``train_freq``,
``gradient_steps``) is not offered, see :mod:`~swarm_marl.algorithms.td3.hyperparameters`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch as th

from swarm_marl.algorithms.common.networks import ACTOR_FINAL_INIT, CRITIC_FINAL_INIT
from swarm_marl.algorithms.common.seed_batched import (
    Params,
    SeedBatchedLearner,
    SeedEpisodes,
    SeedReplayBuffer,
    detached_copy,
    feature_major,
    linear_init,
    mlp,
    soft_update,
    stack,
)
from swarm_marl.algorithms.policy_io import env_kwargs
from swarm_marl.algorithms.td3.hyperparameters import TD3Hyperparameters
from swarm_marl.api import TrainingCallback
from swarm_marl.config import AESFlockConfig
from swarm_marl.seeding import training_seeds
from swarm_marl.vector.sb3 import AESFlockRobotVecEnv


def mlp_init(widths: Sequence[int], generator: th.Generator, final_scale: float) -> Params:
    """One seed's ``fc0 ... fc{L-1}`` layers, drawn as ``nn.Linear`` draws them (output: +-final_scale)."""
    params: Params = {}
    layers = len(widths) - 1
    for k in range(layers):
        scale = final_scale if k == layers - 1 else None
        params[f"fc{k}.weight"], params[f"fc{k}.bias"] = linear_init(widths[k + 1], widths[k], generator, scale)
    return params


class _Actor:
    """``(params, x) -> tanh(MLP(x))`` for feature-major inputs (a picklable callable the policy keeps)."""

    def __init__(self, layers: int) -> None:
        self.layers = layers

    def __call__(self, params: Params, x: th.Tensor) -> th.Tensor:
        return th.tanh(mlp(params, x, "fc", self.layers))


@dataclass
class TD3State:
    """The S runs' learnable state; critic tensors hold 2S networks, row 2 s + k is seed s's critic k."""

    layers: int
    actor: Params
    critics: Params
    actor_target: Params
    critics_target: Params
    actor_optimizer: th.optim.Adam
    critic_optimizer: th.optim.Adam
    updates: int = 0

    def __post_init__(self) -> None:
        self.actor_forward = _Actor(self.layers)

    def q_values(self, critics: Params, x: th.Tensor, action: th.Tensor) -> th.Tensor:
        """Both critics of every seed: (S, F, n), (S, 3, n) -> (S, 2, n)."""
        inputs = th.cat([x, action], dim=1)
        seeds = inputs.shape[0]
        twice = inputs.unsqueeze(1).expand(seeds, 2, *inputs.shape[1:]).reshape(2 * seeds, *inputs.shape[1:])
        return mlp(critics, twice, "fc", self.layers).view(seeds, 2, -1)

    def q1(self, critics: Params, x: th.Tensor, action: th.Tensor) -> th.Tensor:
        """Critic 0 of every seed only (the actor's objective): (S, 1, n)."""
        first = {name: tensor[0::2] for name, tensor in critics.items()}
        return mlp(first, th.cat([x, action], dim=1), "fc", self.layers)


@dataclass(frozen=True)
class BatchedSharedTD3(TD3Hyperparameters, SeedBatchedLearner):
    """Parameter-shared TD3 on per-robot observations, S seeds trained together (see the module doc)."""

    name: ClassVar[str] = "td3_shared_batched"

    def actor_forward(self, observation_shape: tuple[int, ...]) -> _Actor:
        return _Actor(len(self.hidden) + 1)

    def initial_actor(self, observation_shape: tuple[int, ...], generator: th.Generator) -> Params:
        return mlp_init([int(observation_shape[0]), *self.hidden, 3], generator, ACTOR_FINAL_INIT)

    # -------------------------------------------------------------------- the loop
    def init_state(self, obs_dim: int, seeds: Sequence[int]) -> TD3State:
        """The S runs' actor, twin critics (each seed's drawn from its own torch generator), targets, Adam."""
        generators = [th.Generator().manual_seed(int(seed)) for seed in seeds]
        actor = stack([self.initial_actor((obs_dim,), g) for g in generators])
        critics = stack([mlp_init([obs_dim + 3, *self.hidden, 1], g, CRITIC_FINAL_INIT)
                         for g in generators for _ in range(2)])
        # Adam is element-wise with one step count per tensor, and every seed steps together: each
        # seed's slice follows its own Adam exactly. foreach: SB3's setting for td3_shared.
        return TD3State(len(self.hidden) + 1, actor, critics, detached_copy(actor), detached_copy(critics),
                        th.optim.Adam(list(actor.values()), lr=self.learning_rate, foreach=True),
                        th.optim.Adam(list(critics.values()), lr=self.learning_rate, foreach=True))

    def update(self, state: TD3State, batch: dict[str, th.Tensor], generators: Sequence[th.Generator]) -> None:
        """One TD3 gradient step of every seed on its own batch (``(S, batch, ...)``, actions in [-1, 1]).

        SB3's TD3 step: both critics on r + gamma * (1 - terminated) * min_k Q'_k(s', clip(mu'(s') +
        clipped noise)); every ``policy_delay``-th step the actor on -Q_1(s, mu(s)) and the soft
        target updates.
        """
        state.updates += 1
        obs, next_obs = batch["obs"].transpose(1, 2), batch["next_obs"].transpose(1, 2)
        action = batch["action"].transpose(1, 2)
        with th.no_grad():
            # drawn (batch, 3) per seed, as SB3 draws it, so that a generator in SB3's state gives SB3's noise
            smoothing = th.stack([th.randn(obs.shape[2], 3, generator=g) for g in generators]).transpose(1, 2)
            smoothing = (smoothing * self.target_policy_noise).clamp(-self.target_noise_clip, self.target_noise_clip)
            next_action = (state.actor_forward(state.actor_target, next_obs) + smoothing).clamp(-1.0, 1.0)
            next_q = state.q_values(state.critics_target, next_obs, next_action).min(dim=1, keepdim=True).values
            reward, terminated = batch["reward"].transpose(1, 2), batch["terminated"].transpose(1, 2)
            target_q = reward + (1.0 - terminated) * self.gamma * next_q  # (S, 1, batch)
        q = state.q_values(state.critics, obs, action)
        critic_loss = ((q - target_q) ** 2).mean(dim=2).sum()  # sum over seeds and both critics of each MSE
        _adam_step(state.critic_optimizer, th.autograd.grad(critic_loss, list(state.critics.values())))

        if state.updates % self.policy_delay:
            return
        frozen = {name: t.detach() for name, t in state.critics.items()}
        actor_loss = -state.q1(frozen, obs, state.actor_forward(state.actor, obs)).mean(dim=(1, 2)).sum()
        _adam_step(state.actor_optimizer, th.autograd.grad(actor_loss, list(state.actor.values())))
        soft_update(state.critics_target, state.critics, self.tau)
        soft_update(state.actor_target, state.actor, self.tau)

    def run_seeds(self, env_options: dict[str, Any], total_steps: int, seeds: list[int],
                  callbacks: list[TrainingCallback]) -> Params:
        S = len(seeds)
        options = env_kwargs(env_options)
        env = AESFlockRobotVecEnv(S, **options)
        shape = env.observation_space.shape
        assert shape is not None  # a Box
        n, obs_dim = AESFlockConfig.from_kwargs(**options).n_robots, int(shape[0])
        state = self.init_state(obs_dim, seeds)
        rngs = [np.random.default_rng(seed) for seed in seeds]
        generators = [th.Generator().manual_seed(int(np.random.SeedSequence(seed).generate_state(1)[0]))
                      for seed in seeds]  # target smoothing noise; not the initialisation's stream
        buffer = SeedReplayBuffer(S, self.buffer_capacity(total_steps, n), n, {
            "obs": ((obs_dim,), np.float32), "next_obs": ((obs_dim,), np.float32),
            "action": ((3,), np.float32), "reward": ((1,), np.float32), "terminated": ((1,), np.float32),
        })
        episodes = SeedEpisodes(callbacks, total_steps)
        # Swarm s is seeded as seed s's SB3 run seeds its env (SB3's VecEnv takes next-reset seeds in _seeds).
        env._seeds = [training_seeds(seed, 1)[0] for seed in seeds] + [None] * (env.num_envs - S)
        observations = env.reset().reshape(S, n, obs_dim)
        episodes.start()

        for step in range(total_steps):
            # --- act: uniform warm-up, then the shared actor's tanh output plus Gaussian noise, in [-1, 1]
            if step < self.learning_starts:
                scaled = np.stack([2.0 * rng.uniform(0.0, 1.0, (n, 3)).astype(np.float32) - 1.0 for rng in rngs])
            else:
                with th.no_grad():
                    scaled = state.actor_forward(state.actor, feature_major(observations)).transpose(1, 2).numpy()
                draws = np.stack([rng.standard_normal((n, 3)) for rng in rngs])
                scaled = np.clip(scaled + self.noise_sigma * draws, -1.0, 1.0)
            scaled = scaled.astype(np.float32)

            # --- step the S swarms (S x N robots); an ended swarm is reset in the same step
            env.step_async(0.5 * (scaled.reshape(S * n, 3) + 1.0))
            next_flat, rewards, dones, infos = env.step_wait()
            next_observations = next_flat.reshape(S, n, obs_dim)
            swarm = env.swarm_infos
            done, terminated = dones.reshape(S, n)[:, 0], swarm["diverged"]
            real_next = next_observations.copy()
            for s in np.flatnonzero(done):
                real_next[s] = [infos[s * n + i]["terminal_observation"] for i in range(n)]
            rewards = rewards.reshape(S, n)
            buffer.add(obs=observations, next_obs=real_next, action=scaled, reward=rewards,
                       terminated=np.repeat(terminated.astype(np.float32)[:, None], n, axis=1))
            episodes.step(rewards.mean(axis=1), swarm["mean_force"], done, swarm["polarisation"], terminated)
            observations = next_observations

            if step + 1 > self.learning_starts:
                self.update(state, buffer.sample(rngs, self.batch_size), generators)

        episodes.end()
        env.close()
        return {name: t.detach() for name, t in state.actor.items()}


def _adam_step(optimizer: th.optim.Adam, grads: Sequence[th.Tensor]) -> None:
    for param, grad in zip(optimizer.param_groups[0]["params"], grads):
        param.grad = grad
    optimizer.step()
