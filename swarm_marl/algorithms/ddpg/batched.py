"""Seed-batched centralised DDPG (``ddpg_batched``): S seeds of the paper's DDPG trained together.

The paper's DDPG as :class:`swarm_marl.algorithms.ddpg.sb3.PaperDDPG` has it (the same
:class:`~swarm_marl.algorithms.ddpg.hyperparameters.DDPGHyperparameters`, networks, OU noise in
SB3's [-1, 1] scale, uniform warm-up, one gradient step per environment step, tanh output rescaled
to the box), written out in one loop over S seeds at once (see :mod:`swarm_marl.algorithms.common.seed_batched` for
how, and why each seed is exactly an independent run):

* the S swarms are one :class:`~swarm_marl.vector.AESFlockVectorEnv` (swarm s seeded as seed s's
  SB3 run seeds its env), stepped as one array operation;
* the S actors and critics (and their targets) are stacked parameters, ``(S, ...)``;
* the S replay buffers are one array; each seed samples its own batch with its own generator.

Where this differs from the SB3 learner (none of it changes the algorithm): the random numbers
come from per-seed ``numpy``/``torch`` generators rather than the global ones, so a seed's run is
not SB3's run with the same seed but one with the same distribution; ``tests/test_batched_learners.py``
holds one update to SB3's on the same batch and parameters. What ``PaperDDPG`` adds to the shared
hyperparameters (``batch_norm`` and the cadence) is not offered, see
:mod:`~swarm_marl.algorithms.ddpg.hyperparameters`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch as th
import torch.nn.functional as F
from gymnasium.vector import AutoresetMode

from swarm_marl.algorithms.common.networks import ACTOR_FINAL_INIT, CRITIC_FINAL_INIT
from swarm_marl.algorithms.common.seed_batched import (
    Params,
    SeedBatchedLearner,
    SeedEpisodes,
    SeedReplayBuffer,
    StackedSGD,
    conv_layer,
    detached_copy,
    feature_major,
    linear_init,
    mlp,
    patch_index,
    soft_update,
    stack,
)
from swarm_marl.algorithms.ddpg.hyperparameters import DDPGHyperparameters
from swarm_marl.algorithms.policy_io import env_kwargs
from swarm_marl.api import TrainingCallback
from swarm_marl.seeding import training_seeds
from swarm_marl.vector import AESFlockVectorEnv


# ------------------------------------------------------------------------------ networks
@dataclass(frozen=True)
class PaperNets:
    """The paper's actor and critic on a (C, side, side) image, for stacked parameters.

    conv 3x3 -> ReLU -> conv 2x2 -> ReLU -> flatten -> FC -> ReLU -> FC -> ReLU -> output; the
    critic's action joins after the convolutions. Parameter names: ``conv1``, ``conv2``, ``fc0``,
    ``fc1``, ``fc2`` (the output layer), each ``.weight`` and ``.bias``.
    """

    channels: tuple[int, int]
    hidden: tuple[int, int]
    image: tuple[int, int, int]

    @property
    def features(self) -> int:
        _, side_h, side_w = self.image
        return self.channels[1] * (side_h - 3) * (side_w - 3)

    def init(self, generator: th.Generator, extra_inputs: int, outputs: int, final_scale: float) -> Params:
        """One seed's parameters, drawn as torch's modules draw them (final layer: +-final_scale)."""
        c_in, _, _ = self.image
        c1, c2 = self.channels
        params: Params = {}
        for name, (out, fan_in, shape) in {
            "conv1": (c1, c_in * 9, (c1, c_in, 3, 3)),
            "conv2": (c2, c1 * 4, (c2, c1, 2, 2)),
        }.items():
            weight, bias = linear_init(out, fan_in, generator)
            params[f"{name}.weight"], params[f"{name}.bias"] = weight.view(shape), bias
        widths = [self.features + extra_inputs, *self.hidden, outputs]
        for k in range(3):
            scale = final_scale if k == 2 else None
            params[f"fc{k}.weight"], params[f"fc{k}.bias"] = linear_init(widths[k + 1], widths[k], generator, scale)
        return params

    def index(self) -> tuple[th.Tensor, th.Tensor]:
        c_in, side_h, side_w = self.image
        return patch_index(c_in, side_h, side_w, 3), patch_index(self.channels[0], side_h - 2, side_w - 2, 2)

    def conv_features(self, params: Params, x: th.Tensor, index: tuple[th.Tensor, th.Tensor]) -> th.Tensor:
        """(S, C*side*side, n) -> (S, features, n)."""
        h = F.relu(conv_layer(x, params["conv1.weight"], params["conv1.bias"], index[0]))
        return F.relu(conv_layer(h, params["conv2.weight"], params["conv2.bias"], index[1]))


class _Actor:
    """The actor as a picklable callable ``(params, x) -> tanh output`` (what the policy keeps)."""

    def __init__(self, nets: PaperNets) -> None:
        self.nets, self.index = nets, nets.index()

    def __call__(self, params: Params, x: th.Tensor) -> th.Tensor:
        return th.tanh(mlp(params, self.nets.conv_features(params, x, self.index), "fc", 3))


# -------------------------------------------------------------------------------- learner
@dataclass(frozen=True)
class BatchedDDPG(DDPGHyperparameters, SeedBatchedLearner):
    """The paper's centralised DDPG, S seeds trained together in one process (see the module doc)."""

    name: ClassVar[str] = "ddpg_batched"
    #: The paper's CNN needs an image of at least 4 x 4 cells: ceil(sqrt N) >= 4 (read by the benchmark's planner).
    min_robots: ClassVar[int] = 10

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.hidden) != 2:
            raise ValueError(f"hidden={self.hidden} is invalid: the seed-batched networks hold the paper's two FC layers")

    def nets(self, image: tuple[int, ...]) -> PaperNets:
        c, h, w = (int(v) for v in image)
        if h < 4 or w < 4:
            raise ValueError(f"the paper's CNN needs an image of at least 4 x 4 cells (N >= 10 robots), got {h} x {w}")
        first, second = self.hidden  # two widths, checked when built
        return PaperNets(self.channels, (first, second), (c, h, w))

    def actor_forward(self, observation_shape: tuple[int, ...]) -> _Actor:
        return _Actor(self.nets(observation_shape))

    def initial_actor(self, observation_shape: tuple[int, ...], generator: th.Generator) -> Params:
        return self.nets(observation_shape).init(generator, 0, 3, ACTOR_FINAL_INIT)

    # -------------------------------------------------------------------- the loop
    def init_state(self, nets: PaperNets, seeds: Sequence[int]) -> DDPGState:
        """The S runs' networks (each seed's drawn from its own torch generator), targets and optimisers."""
        generators = [th.Generator().manual_seed(int(seed)) for seed in seeds]
        actor = stack([nets.init(g, 0, 3, ACTOR_FINAL_INIT) for g in generators])
        critic = stack([nets.init(g, 3, 1, CRITIC_FINAL_INIT) for g in generators])
        return DDPGState(nets, actor, critic, detached_copy(actor), detached_copy(critic),
                         StackedSGD(actor.values(), self.learning_rate, self.momentum),
                         StackedSGD(critic.values(), self.learning_rate, self.momentum))

    def update(self, state: DDPGState, batch: dict[str, th.Tensor]) -> None:
        """One gradient step of every seed on its own batch (``(S, batch, ...)`` tensors, actions in [-1, 1]).

        SB3's DDPG step: critic on r + gamma * (1 - terminated) * Q'(s', mu'(s')), then the actor on
        -Q(s, mu(s)) with the *updated* critic, then both soft target updates.
        """
        # (S, features, batch), contiguous: the convolutions gather feature rows (6% faster per update here)
        obs, next_obs = batch["obs"].transpose(1, 2).contiguous(), batch["next_obs"].transpose(1, 2).contiguous()
        action = batch["action"].transpose(1, 2)
        with th.no_grad():
            next_q = state.critic_q(state.critic_target, next_obs, state.actor_forward(state.actor_target, next_obs))
            reward, terminated = batch["reward"].transpose(1, 2), batch["terminated"].transpose(1, 2)
            target_q = reward + (1.0 - terminated) * self.gamma * next_q
        q = state.critic_q(state.critic, obs, action)
        critic_loss = ((q - target_q) ** 2).mean(dim=(1, 2)).sum()  # sum over seeds of each seed's MSE
        state.critic_optimizer.step(th.autograd.grad(critic_loss, list(state.critic.values())))

        # dQ/da only: the critic is frozen, and its convolutions see no action (no gradient there)
        frozen = {name: t.detach() for name, t in state.critic.items()}
        with th.no_grad():
            features = state.nets.conv_features(frozen, obs, state.index)
        actor_q = state.critic_q(frozen, obs, state.actor_forward(state.actor, obs), features)
        actor_loss = -actor_q.mean(dim=(1, 2)).sum()
        state.actor_optimizer.step(th.autograd.grad(actor_loss, list(state.actor.values())))

        soft_update(state.critic_target, state.critic, self.tau)
        soft_update(state.actor_target, state.actor, self.tau)

    def run_seeds(self, env_options: dict[str, Any], total_steps: int, seeds: list[int],
                  callbacks: list[TrainingCallback]) -> Params:
        S = len(seeds)
        env = AESFlockVectorEnv(S, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs(env_options))
        shape = env.single_observation_space.shape
        assert shape is not None  # a Box
        image = tuple(shape)
        state = self.init_state(self.nets(image), seeds)
        # Per-seed generators: parameters from torch's (above), everything else (warm-up actions,
        # noise, minibatch rows) from numpy's, each seed drawing only from its own, in a fixed order.
        rngs = [np.random.default_rng(seed) for seed in seeds]
        obs_dim = int(np.prod(image))
        buffer = SeedReplayBuffer(S, self.buffer_capacity(total_steps), 1, {
            "obs": ((obs_dim,), np.float32), "next_obs": ((obs_dim,), np.float32),
            "action": ((3,), np.float32), "reward": ((1,), np.float32), "terminated": ((1,), np.float32),
        })
        episodes = SeedEpisodes(callbacks, total_steps)
        noise = np.zeros((S, 3))
        observations, _ = env.reset(seed=[training_seeds(seed, 1)[0] for seed in seeds])
        episodes.start()

        for step in range(total_steps):
            # --- act: uniform warm-up, then the actor's tanh output plus noise, in [-1, 1]
            if step < self.learning_starts:
                scaled = np.stack([2.0 * rng.uniform(0.0, 1.0, 3).astype(np.float32) - 1.0 for rng in rngs])
            else:
                with th.no_grad():
                    scaled = state.actor_forward(state.actor, feature_major(observations[:, None]))[:, :, 0].numpy()
                if self.noise != "none":
                    draws = np.stack([rng.standard_normal(3) for rng in rngs])
                    # OU with dt = 1: x <- x - theta * x + sigma * N(0, 1) (SB3's process); normal: sigma * N(0, 1)
                    noise = noise - self.noise_theta * noise + self.noise_sigma * draws if self.noise == "ou" \
                        else self.noise_sigma * draws
                    scaled = np.clip(scaled + noise, -1.0, 1.0)
            scaled = scaled.astype(np.float32)

            # --- step the S swarms; an ended swarm is reset in the same step (final obs in info)
            next_observations, rewards, terminated, truncated, infos = env.step(0.5 * (scaled + 1.0))
            done = terminated | truncated
            real_next, polarisation, force = next_observations.copy(), infos["polarisation"], infos["mean_force"]
            if done.any():
                final = infos["final_info"]
                for s in np.flatnonzero(done):
                    real_next[s] = infos["final_obs"][s]
                polarisation = np.where(done, final["polarisation"], polarisation)
                force = np.where(done, final["mean_force"], force)
            buffer.add(obs=observations.reshape(S, -1), next_obs=real_next.reshape(S, -1), action=scaled,
                       reward=rewards.astype(np.float32), terminated=terminated.astype(np.float32))
            episodes.step(rewards, force, done, polarisation, terminated)
            noise[done] = 0.0  # SB3 resets the noise process at each episode's end
            observations = next_observations

            # --- SB3 trains once more than learning_starts transitions are stored
            if step + 1 > self.learning_starts:
                self.update(state, buffer.sample(rngs, self.batch_size))

        episodes.end()
        env.close()
        return {name: t.detach() for name, t in state.actor.items()}


@dataclass
class DDPGState:
    """The S runs' learnable state: networks, targets and optimisers, all stacked over seeds."""

    nets: PaperNets
    actor: Params
    critic: Params
    actor_target: Params
    critic_target: Params
    actor_optimizer: StackedSGD
    critic_optimizer: StackedSGD

    def __post_init__(self) -> None:
        self.index = self.nets.index()
        self.actor_forward = _Actor(self.nets)

    def critic_q(self, params: Params, x: th.Tensor, action: th.Tensor, features: th.Tensor | None = None) -> th.Tensor:
        """Q(s, a), (S, 1, n); ``features``: the convolution features of ``x`` when already computed."""
        if features is None:
            features = self.nets.conv_features(params, x, self.index)
        return mlp(params, th.cat([features, action], dim=1), "fc", 3)
