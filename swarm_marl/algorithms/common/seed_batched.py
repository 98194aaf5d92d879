"""What the seed-batched learners share: stacked networks, S replay buffers, per-seed records, policies.

A *seed group* is S independent training runs held in one process with a leading seed axis on
every array: parameters ``(S, out, in)``, optimiser state, replay buffers ``(S, capacity, ...)``.
One ``torch.bmm`` then does the S runs' matrix products of a layer at once, so the per-call
overhead of a small-network update (most of a DDPG step in Stable-Baselines3) is paid once per
group instead of once per seed. Each seed keeps its own parameters, optimiser state, buffer,
exploration noise and generators; the loss minimised is the *sum* of the S per-seed losses, whose
gradient with respect to seed s's parameters is seed s's own gradient, and every optimiser here
is element-wise, so seed s follows exactly the updates it would follow alone.

Activations are *feature-major*, ``(S, features, batch)``: every layer is ``W @ x`` with the
weight in torch's ``(out, in)`` layout, and a convolution is an index gather (im2col through a
fixed index table) followed by one batched product: on one CPU thread, faster per DDPG update
than ``torch.func.vmap`` over ``functional_call`` and than grouped convolutions (mkldnn's per-call
overhead is large next to the work on these 10 x 10 images), for S = 1 to 10
(``results/performance/training_speed_update_variants.md``, from
``benchmarks/training_speed.py --update-variants``).

Parameter layouts are torch's (``Conv2d.weight`` ``(out, in, kh, kw)``, ``Linear.weight``
``(out, in)``) with the seed axis in front, so one seed's slice is the state dict of the
corresponding ``nn`` module; the flatten order of the convolution features is torch's (C, H, W).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch as th
import torch.nn.functional as F

from swarm_marl.algorithms.common.checks import check_seed, check_total_steps, training_env
from swarm_marl.algorithms.common.episodes import SwarmEpisodeSums
from swarm_marl.algorithms.common.threads import torch_threads
from swarm_marl.algorithms.policy_io import (
    WEIGHTS_FILE,
    load_torch_state,
    own_policy_metadata,
    read_policy_metadata,
    save_policy_metadata_of,
    save_torch_state,
    spaces_of,
)
from swarm_marl.algorithms.registry import algorithm_spec
from swarm_marl.api import EnvFactory, Setting, TrainingCallback

Params = dict[str, th.Tensor]
"""A network's parameters by name, each with the seed axis first."""


# ------------------------------------------------------------------------------ checks
def checked_seeds(total_steps: int, seeds: Sequence[int], callbacks: Sequence[TrainingCallback | None] | None
                  ) -> tuple[list[int], list[TrainingCallback]]:
    """The group's seeds and one callback per seed; ``ValueError`` for a bad budget or seed list."""
    check_total_steps(total_steps)
    seeds = list(seeds)
    if not seeds:
        raise ValueError("seeds is empty: expected at least one seed")
    for seed in seeds:
        check_seed(seed)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds={seeds} repeat a seed: the runs of a group must be distinct")
    if callbacks is None:
        callbacks = [None] * len(seeds)
    callbacks = list(callbacks)
    if len(callbacks) != len(seeds):
        raise ValueError(f"{len(callbacks)} callbacks for {len(seeds)} seeds: expected one per seed (or None)")
    return [int(s) for s in seeds], [c if c is not None else TrainingCallback() for c in callbacks]


# ----------------------------------------------------------------------- initialisation
def linear_init(out_features: int, in_features: int, generator: th.Generator, scale: float | None = None
                ) -> tuple[th.Tensor, th.Tensor]:
    """One seed's (weight, bias) as ``nn.Linear``/``nn.Conv2d`` draw them: uniform(+-1/sqrt(fan_in)).

    ``in_features`` is the fan-in (``in * kh * kw`` for a convolution); ``scale`` replaces the bound
    (the paper's output layers: 3e-3 actor, 3e-4 critic).
    """
    bound = 1.0 / math.sqrt(in_features) if scale is None else scale
    weight = (th.rand(out_features, in_features, generator=generator) * 2 - 1) * bound
    bias = (th.rand(out_features, generator=generator) * 2 - 1) * bound
    return weight, bias


def stack(per_seed: Sequence[Params]) -> Params:
    """Stack S seeds' parameter dicts along a new leading axis (new tensors, gradients on)."""
    return {name: th.stack([p[name] for p in per_seed]).requires_grad_() for name in per_seed[0]}


def detached_copy(params: Params) -> Params:
    """A target network: a copy without gradients."""
    return {name: tensor.detach().clone() for name, tensor in params.items()}


# ------------------------------------------------------------------------------ layers
def patch_index(channels: int, height: int, width: int, kernel: int) -> th.Tensor:
    """im2col as an index table: row (c, dy, dx, i, j) of the gathered features is input feature
    ``(c, i + dy, j + dx)`` of a (C, H, W) image flattened in torch's order."""
    out_h, out_w = height - kernel + 1, width - kernel + 1
    c, dy, dx, i, j = np.meshgrid(np.arange(channels), np.arange(kernel), np.arange(kernel),
                                  np.arange(out_h), np.arange(out_w), indexing="ij")
    return th.as_tensor((c * height * width + (i + dy) * width + (j + dx)).reshape(-1))


def conv_layer(x: th.Tensor, weight: th.Tensor, bias: th.Tensor, index: th.Tensor) -> th.Tensor:
    """A valid, stride-1 convolution of feature-major images: (S, C*H*W, n) -> (S, out*H'*W', n).

    ``weight`` (S, out, C, k, k), ``index`` from :func:`patch_index`; the output is flattened in
    torch's (out, H', W') order, so it feeds the next layer (or a Linear) directly.
    """
    seeds, _, n = x.shape
    out, fan_in = weight.shape[1], weight[0].numel() // weight.shape[1]
    cols = x.index_select(1, index).view(seeds, fan_in, -1)  # (S, C*k*k, H'*W'*n)
    y = th.baddbmm(bias.unsqueeze(2), weight.reshape(seeds, out, fan_in), cols)  # (S, out, H'*W'*n)
    return y.view(seeds, -1, n)


def linear_layer(x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
    """(S, in, n) -> (S, out, n) with weight (S, out, in)."""
    return th.baddbmm(bias.unsqueeze(2), weight, x)


def mlp(params: Params, x: th.Tensor, prefix: str, layers: int) -> th.Tensor:
    """``layers`` Linear layers ``{prefix}{k}`` with ReLU between them (none after the last)."""
    for k in range(layers):
        x = linear_layer(x, params[f"{prefix}{k}.weight"], params[f"{prefix}{k}.bias"])
        if k < layers - 1:
            x = F.relu(x)
    return x


def feature_major(observations: np.ndarray | th.Tensor) -> th.Tensor:
    """(S, n, *obs_shape) observations -> (S, features, n) float32 tensor."""
    x = th.as_tensor(observations, dtype=th.float32)
    return x.reshape(x.shape[0], x.shape[1], -1).transpose(1, 2).contiguous()


# ---------------------------------------------------------------------------- optimisers
class StackedSGD:
    """SGD with momentum over stacked parameters: ``torch.optim.SGD``'s arithmetic, written out.

    torch's first step sets the buffer to the gradient and later steps ``buf = momentum * buf +
    grad``; a zero-initialised buffer gives the same numbers. Then ``p -= lr * buf``. Written
    with ``torch._foreach_*`` calls, which avoid ``torch.optim.SGD.step``'s per-call overhead;
    element-wise, so each seed's slice is that seed's own SGD.
    """

    def __init__(self, params: Iterable[th.Tensor], lr: float, momentum: float) -> None:
        self.params = list(params)
        self.lr, self.momentum = float(lr), float(momentum)
        self.buffers = [th.zeros_like(p, requires_grad=False) for p in self.params]

    @th.no_grad()
    def step(self, grads: Sequence[th.Tensor]) -> None:
        if self.momentum:
            th._foreach_mul_(self.buffers, self.momentum)
            th._foreach_add_(self.buffers, list(grads))
            th._foreach_add_(self.params, self.buffers, alpha=-self.lr)
        else:
            th._foreach_add_(self.params, list(grads), alpha=-self.lr)


@th.no_grad()
def soft_update(target: Params, online: Params, tau: float) -> None:
    """``target = (1 - tau) * target + tau * online`` (SB3's ``polyak_update``, the same two operations)."""
    targets, sources = list(target.values()), [online[name] for name in target]
    th._foreach_mul_(targets, 1.0 - tau)
    th._foreach_add_(targets, sources, alpha=tau)


# ----------------------------------------------------------------------------- replay
class SeedReplayBuffer:
    """S replay buffers in one set of arrays, ``(S, capacity, ...)``; the seeds add in lockstep.

    ``rows_per_step`` rows are added per seed and step (1 swarm transition, or N robot
    transitions for parameter sharing); a full buffer overwrites its oldest rows (a ring, as SB3's).
    Each seed samples its own rows with its own generator, uniformly over what it holds (SB3 draws
    the step and then the sub-env: the same distribution).
    """

    def __init__(self, seeds: int, capacity: int, rows_per_step: int, fields: Mapping[str, tuple[tuple[int, ...], Any]]
                 ) -> None:
        capacity = max(rows_per_step, capacity // rows_per_step * rows_per_step)
        self.capacity, self.rows_per_step = capacity, rows_per_step
        # np.zeros maps untouched pages lazily: memory grows with what is stored.
        self.data = {name: np.zeros((seeds, capacity, *shape), dtype=dtype) for name, (shape, dtype) in fields.items()}
        self.pos = self.size = 0
        self._seed_index = np.arange(seeds)[:, None]

    def add(self, **rows: np.ndarray) -> None:
        """Store one step: each field ``(S, rows_per_step, ...)`` (or ``(S, ...)`` for one row)."""
        end = self.pos + self.rows_per_step
        for name, array in self.data.items():
            array[:, self.pos:end] = np.asarray(rows[name]).reshape(array.shape[0], self.rows_per_step, *array.shape[2:])
        self.pos = end % self.capacity
        self.size = min(self.size + self.rows_per_step, self.capacity)

    def sample(self, rngs: Sequence[np.random.Generator], batch_size: int) -> dict[str, th.Tensor]:
        """Each seed's ``batch_size`` rows drawn by its generator: a dict of ``(S, batch, ...)`` tensors."""
        index = np.stack([rng.integers(0, self.size, size=batch_size) for rng in rngs])
        return {name: th.from_numpy(array[self._seed_index, index]) for name, array in self.data.items()}


# --------------------------------------------------------------------------- records
class SeedEpisodes:
    """Per-seed episode accounting and callbacks: one :class:`EpisodeRecord` per finished episode.

    The same records and progress cadence as the SB3 learners' ``EpisodeRecorder`` and
    ``BudgetCallback``: the return is the sum over steps of the swarm's mean reward over its robots,
    progress is reported when an episode ends and at least every ``progress_every`` steps.
    """

    def __init__(self, callbacks: Sequence[TrainingCallback], total_steps: int, progress_every: int = 1000) -> None:
        self.callbacks = list(callbacks)
        self.total_steps = int(total_steps)
        self.progress_every = int(progress_every)
        count = len(self.callbacks)
        self.env_steps = 0
        self.episodes = np.zeros(count, dtype=np.int64)
        self._sums = SwarmEpisodeSums(count)
        self._last_progress = 0

    def start(self) -> None:
        for callback in self.callbacks:
            callback.on_start(self.total_steps)

    def step(self, rewards: np.ndarray, mean_force: np.ndarray, done: np.ndarray, final_polarisation: np.ndarray,
             diverged: np.ndarray) -> None:
        """Account one lockstep env step of every seed; (S,) arrays, polarisation of the step's end state."""
        self.env_steps += 1
        self._sums.add(rewards, mean_force)
        ended = np.flatnonzero(done)
        for s in ended:
            self.callbacks[s].on_episode(self._sums.close(s, episode=self.episodes[s], env_steps=self.env_steps,
                                                          final_polarisation=final_polarisation[s], diverged=diverged[s]))
            self.episodes[s] += 1
        if len(ended) or self.env_steps - self._last_progress >= self.progress_every:
            self._progress()

    def _progress(self) -> None:
        for callback in self.callbacks:  # the seeds advance together
            callback.on_progress(min(self.env_steps, self.total_steps), self.total_steps)
        self._last_progress = self.env_steps

    def end(self) -> None:
        if self._last_progress != self.env_steps:
            self._progress()
        for callback in self.callbacks:
            callback.on_end(self.env_steps)


# --------------------------------------------------------------------------- policies
class StackedActorPolicy:
    """One seed's trained actor as a :class:`~swarm_marl.api.Policy`.

    ``forward(params, x)`` is the learner's actor on feature-major inputs ``(1, features, n)``
    returning tanh outputs ``(1, 3, n)``; the action is SB3's rescaling of tanh onto the [0, 1]
    box, (tanh + 1) / 2. Saved as ``policy.json`` plus ``weights.pt`` (tensors only, loaded with
    ``torch.load(weights_only=True)``).
    """

    def __init__(
        self,
        params: Params,
        forward: Callable[[Params, th.Tensor], th.Tensor],
        observation_shape: tuple[int, ...],
        setting: Setting,
        *,
        algorithm: str,
        hyperparameters: Mapping[str, Any],
        env_options: Mapping[str, Any],
    ) -> None:
        self.params = {name: tensor.detach().clone().contiguous() for name, tensor in params.items()}
        self.forward = forward
        self.setting: Setting = setting
        self.algorithm = algorithm
        self.hyperparameters = dict(hyperparameters)
        self.env_options = dict(env_options)
        self._obs_shape = tuple(observation_shape)

    def act(self, observations: np.ndarray) -> np.ndarray:
        """(B, C, side, side) -> (B, 3) centralised, (M, obs_dim) -> (M, 3) decentralised; float32 in [0, 1]."""
        observations = np.asarray(observations, dtype=np.float32)
        if observations.ndim != len(self._obs_shape) + 1 or observations.shape[1:] != self._obs_shape:
            raise ValueError(
                f"{self.setting} observations must have shape (batch, *{self._obs_shape}), got {observations.shape}"
            )
        with th.no_grad():
            tanh = self.forward(self.params, feature_major(observations[None]))[0].T.numpy()
        return np.clip(0.5 * (tanh + 1.0), 0.0, 1.0).astype(np.float32, copy=False)

    def save(self, path: str | Path) -> None:
        """Write ``policy.json`` and ``weights.pt`` (the actor's parameters, seed axis of 1) under ``path``."""
        save_policy_metadata_of(self, path)
        save_torch_state(Path(path) / WEIGHTS_FILE, {"actor": dict(self.params)})


def load_stacked_policy(algorithm: Any, path: str | Path, forward: Callable[[Params, th.Tensor], th.Tensor],
                        expected: Params) -> StackedActorPolicy:
    """Rebuild a policy that ``algorithm``'s class saved under ``path`` (no pickle is loaded).

    ``expected`` holds a freshly initialised actor of the saved architecture (seed axis of 1): the
    saved tensors must have exactly its names and shapes.
    """
    metadata = own_policy_metadata(path, algorithm)
    observation_space, _ = spaces_of(metadata.setting, metadata.env_options)
    actor = load_torch_state(Path(path) / WEIGHTS_FILE)["actor"]
    shapes = {name: tuple(t.shape) for name, t in actor.items()}
    wanted = {name: tuple(t.shape) for name, t in expected.items()}
    if shapes != wanted:
        raise ValueError(f"{path}/{WEIGHTS_FILE} holds tensors {shapes}, but the hyperparameters build {wanted}")
    return StackedActorPolicy(
        actor, forward, tuple(observation_space.shape), metadata.setting, algorithm=metadata.algorithm,
        hyperparameters=metadata.hyperparameters, env_options=metadata.env_options,
    )


def seed_slice(params: Params, s: int) -> Params:
    """Seed s's parameters with a seed axis of 1."""
    return {name: tensor[s:s + 1] for name, tensor in params.items()}


class SeedBatchedLearner:
    """The protocol around a seed-batched learner's loop: ``train`` (a group of one), ``train_seeds``
    and ``load_policy``.

    A learner (a frozen dataclass of its hyperparameters) provides ``setting``, ``torch_threads``,
    ``actor_forward(observation_shape)`` (its actor as a picklable ``(params, x) -> tanh`` callable),
    ``initial_actor(observation_shape, generator)`` (one seed's freshly drawn actor) and
    ``run_seeds(env_options, total_steps, seeds, callbacks)`` (the training loop, returning the S
    actors' stacked parameters).
    """

    setting: ClassVar[Setting]
    torch_threads: int

    def actor_forward(self, observation_shape: tuple[int, ...]) -> Callable[[Params, th.Tensor], th.Tensor]:  # pragma: no cover - provided by the learner
        raise NotImplementedError

    def initial_actor(self, observation_shape: tuple[int, ...], generator: th.Generator) -> Params:  # pragma: no cover - provided by the learner
        raise NotImplementedError

    def run_seeds(self, env_options: dict[str, Any], total_steps: int, seeds: list[int],
                  callbacks: list[TrainingCallback]) -> Params:  # pragma: no cover - provided by the learner
        raise NotImplementedError

    def train(self, env_factory: EnvFactory, total_steps: int, seed: int,
              callback: TrainingCallback | None = None) -> StackedActorPolicy:
        """Train one seed (a group of one)."""
        return self.train_seeds(env_factory, total_steps, [seed], [callback])[0]

    def train_seeds(self, env_factory: EnvFactory, total_steps: int, seeds: Sequence[int],
                    callbacks: Sequence[TrainingCallback | None] | None = None) -> list[StackedActorPolicy]:
        """Train one independent run per seed, all in one loop; returns one policy per seed, in order."""
        seeds, callbacks = checked_seeds(total_steps, seeds, callbacks)
        env_options = training_env(env_factory, self.setting)[1]
        with torch_threads(self.torch_threads):
            actor = self.run_seeds(env_options, int(total_steps), seeds, callbacks)
        observation_shape = tuple(spaces_of(self.setting, env_options)[0].shape)
        forward = self.actor_forward(observation_shape)
        hyperparameters = dataclasses.asdict(self)  # type: ignore[call-overload]
        return [
            StackedActorPolicy(seed_slice(actor, s), forward, observation_shape, self.setting,
                               algorithm=algorithm_spec(self), hyperparameters=hyperparameters,
                               env_options=env_options)
            for s in range(len(seeds))
        ]

    def load_policy(self, path: str | Path) -> StackedActorPolicy:
        """Load a policy saved by one of this learner's policies (tensors only, no pickle)."""
        observation_shape = tuple(spaces_of(self.setting, read_policy_metadata(path).env_options)[0].shape)
        fresh = stack([self.initial_actor(observation_shape, th.Generator().manual_seed(0))])
        return load_stacked_policy(self, path, self.actor_forward(observation_shape), fresh)
