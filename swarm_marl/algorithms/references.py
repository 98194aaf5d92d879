"""Non-learning references: the rows every results table needs beside the learners.

* :class:`FixedGains` ("fixed_gains"): the lab's hand-tuned gains k = 1, beta = 0.816, alpha = 0.181.
  alpha lies outside both of task v0's presets, so there this runs at *model level*: its policy
  declares ``env_overrides = {"action_bounds_override": gains}`` and always outputs the action 1,
  which maps to exactly those gains. Task v1's box holds them: ``model_level=False`` acts inside it.
* :class:`StaticGainSearch` ("static_search"): the best constant normalised action within the env's
  bounds found by black-box search on training seeds (a coarse grid, then compass search), the
  "automated hand-tuning" a learner must beat to be worth it.
* :class:`RandomActions` ("random"): uniform actions in [0, 1]^3, fresh every step (the floor).
* :class:`ConstantAction` ("constant"): one fixed action, mid-range (0.5, 0.5, 0.5) by default.

All four work in both settings (``setting=`` "centralised" or "decentralised"; in the decentralised
setting every robot gets the same action, except that random actions are drawn per robot).

Training seeds. Whatever a reference runs during ``train`` starts from episode seeds derived from
the run's seed by :func:`swarm_marl.seeding.training_seeds`; they are all >= 2**31, so evaluation seeds below 2**31
(for example 0 .. 999) are never training seeds.

Policies and ``env_overrides``: see :class:`ReferencePolicy`.
"""

from __future__ import annotations

import abc
import dataclasses
import itertools
import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np

from swarm_marl.algorithms.common.checks import checked_budget, training_env
from swarm_marl.algorithms.policy_io import (
    policy_env_options,
    read_policy_metadata,
    save_policy_metadata_of,
    write_text_atomically,
)
from swarm_marl.algorithms.registry import algorithm_spec, resolve_algorithm_class
from swarm_marl.api import SETTINGS, EnvFactory, EpisodeRecord, Setting, TrainingCallback
from swarm_marl.config import HAND_TUNED_GAINS, AESFlockConfig
from swarm_marl.engine import BatchedSwarms
from swarm_marl.rollout import episode_time_to_order, run_episode, swarm_reward
from swarm_marl.seeding import training_seeds

#: The file a reference policy writes beside ``policy.json``.
STATE_FILE = "reference.json"


def _checked_setting(setting: str) -> None:
    if setting not in SETTINGS:
        raise ValueError(f"setting={setting!r} is invalid: expected one of {SETTINGS}")


def _checked_action(values: Sequence[float], name: str, low: float = 0.0, high: float | None = 1.0) -> tuple[float, ...]:
    values = tuple(float(v) for v in values)
    if len(values) != 3 or not all(math.isfinite(v) and v >= low and (high is None or v <= high) for v in values):
        accepted = f"three finite numbers in [{low}, {high}]" if high is not None else f"three finite numbers >= {low}"
        raise ValueError(f"{name}={values!r} is invalid: expected {accepted}")
    return values


# ------------------------------------------------------------------------------------ policies
class ReferencePolicy(abc.ABC):
    """A reference's policy: batched actions, saved as ``policy.json`` plus ``reference.json``.

    Beyond the :class:`~swarm_marl.api.Policy` protocol, every policy here has
    ``env_overrides``, a mapping of env options that the policy needs on top of the evaluation's own
    (empty for all but :class:`FixedGains`, whose ``{"action_bounds_override": (1.0, 0.816, 0.181)}``
    makes its action of 1 mean exactly the hand-tuned gains). Evaluation code builds the env for a
    policy with ``swarm_marl.algorithms.policy_env_options(policy, env_options)``, which merges them
    in; other algorithms may declare the same optional attribute.
    """

    kind: ClassVar[str]

    def __init__(
        self,
        setting: Setting,
        *,
        algorithm: str,
        hyperparameters: Mapping[str, Any],
        env_options: Mapping[str, Any],
        env_overrides: Mapping[str, Any] | None = None,
    ) -> None:
        _checked_setting(setting)
        self.setting: Setting = setting
        self.algorithm = algorithm
        self.hyperparameters = dict(hyperparameters)
        self.env_options = dict(env_options)
        self.env_overrides: dict[str, Any] = dict(env_overrides or {})

    def _rows(self, observations: np.ndarray) -> int:
        """Number of actions to return: swarms B (centralised) or robots M (decentralised)."""
        shape = np.shape(observations)
        expected = 4 if self.setting == "centralised" else 2
        if len(shape) != expected:
            wanted = "(B, C, side, side)" if self.setting == "centralised" else "(M, obs_dim)"
            raise ValueError(f"{self.setting} observations must have shape {wanted}, got {shape}")
        return int(shape[0])

    @abc.abstractmethod
    def act(self, observations: np.ndarray) -> np.ndarray:
        """(B, C, side, side) -> (B, 3) centralised, (M, obs_dim) -> (M, 3) decentralised; float32 in [0, 1]."""

    @abc.abstractmethod
    def _state(self) -> dict[str, Any]:
        """What the subclass needs to rebuild itself, JSON-safe."""

    def save(self, path: str | Path) -> None:
        """Write ``policy.json`` and ``reference.json`` (plain JSON: no pickle, safe to load)."""
        save_policy_metadata_of(self, path)
        state = {"kind": self.kind, "env_overrides": self.env_overrides, **self._state()}
        write_text_atomically(Path(path) / STATE_FILE, json.dumps(state, indent=2, sort_keys=True, allow_nan=False) + "\n")


class ConstantPolicy(ReferencePolicy):
    """The same normalised action for every swarm (centralised) or robot (decentralised)."""

    kind = "constant"

    def __init__(self, action: Sequence[float], setting: Setting, *, info: Mapping[str, Any] | None = None, **common: Any) -> None:
        super().__init__(setting, **common)
        self.action = np.asarray(_checked_action(action, "action"), dtype=np.float32)
        self.action.setflags(write=False)
        self.info: dict[str, Any] = dict(info or {})
        """JSON-safe notes saved with the policy (the search record of :class:`StaticGainSearch`)."""

    def act(self, observations: np.ndarray) -> np.ndarray:
        return np.tile(self.action, (self._rows(observations), 1))

    def _state(self) -> dict[str, Any]:
        return {"action": self.action.tolist(), "info": self.info}


class RandomPolicy(ReferencePolicy):
    """Uniform actions in [0, 1)^3, drawn fresh at every call from the policy's own generator.

    The stream starts at ``seed`` when the policy is built or loaded and runs on across episodes,
    so a freshly loaded policy reproduces the same actions.
    """

    kind = "random"

    def __init__(self, seed: int, setting: Setting, **common: Any) -> None:
        super().__init__(setting, **common)
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)

    def act(self, observations: np.ndarray) -> np.ndarray:
        return self._rng.random((self._rows(observations), 3), dtype=np.float32)

    def _state(self) -> dict[str, Any]:
        return {"seed": self.seed}


_POLICY_KINDS: dict[str, type[ReferencePolicy]] = {"constant": ConstantPolicy, "random": RandomPolicy}


_P = TypeVar("_P", bound=ReferencePolicy)


def _load_reference_policy(algorithm: Any, path: str | Path, cls: type[_P]) -> _P:
    """Rebuild a reference policy of class ``cls`` saved by ``algorithm``'s class from ``path``."""
    kind = next(kind for kind, known in _POLICY_KINDS.items() if known is cls)
    setting, name = algorithm.setting, algorithm.name
    metadata = read_policy_metadata(path)
    if resolve_algorithm_class(metadata.algorithm) is not type(algorithm):
        raise ValueError(f"policy at {path} was saved by {metadata.algorithm!r}, not by {type(algorithm).__name__}")
    if metadata.setting != setting:
        raise ValueError(f"policy at {path} is {metadata.setting}, but this {name} is {setting}")
    state = json.loads((Path(path) / STATE_FILE).read_text())
    if state.get("kind") != kind:
        raise ValueError(f"{Path(path) / STATE_FILE} holds a {state.get('kind')!r} policy, expected {kind!r}")
    overrides = {
        name: tuple(value) if isinstance(value, list) else value for name, value in state.get("env_overrides", {}).items()
    }
    common = {
        "algorithm": metadata.algorithm,
        "hyperparameters": metadata.hyperparameters,
        "env_options": metadata.env_options,
        "env_overrides": overrides,
    }
    policy: ReferencePolicy
    if kind == "constant":
        policy = ConstantPolicy(state["action"], metadata.setting, info=state.get("info"), **common)
    else:
        policy = RandomPolicy(state["seed"], metadata.setting, **common)
    assert isinstance(policy, cls)
    return policy


def _run_fixed_policy(
    policy: ReferencePolicy,
    env_options: Mapping[str, Any],
    max_cycles: int,
    total_steps: int,
    seed: int,
    callback: TrainingCallback,
    record_episodes: bool,
) -> None:
    """The ``train`` loop of a policy that does not learn: run whole episodes on training seeds
    while a full-length episode still fits the budget, and report each one, so that learning-curve
    plots get a reference line measured the same way as a learner's episodes."""
    callback.on_start(total_steps)
    steps = 0
    episodes = total_steps // max_cycles if record_episodes else 0
    for index, episode_seed in enumerate(training_seeds(seed, episodes)):
        result = run_episode(policy, policy_env_options(policy, env_options), episode_seed)
        length = int(result.metrics["length"])
        steps += length
        callback.on_episode(
            EpisodeRecord(
                episode=index,
                env_steps=steps,
                episode_return=result.metrics["return"],
                mean_force=float(np.mean(result.trace["mean_force"][1:])),
                final_polarisation=result.metrics["final_polarisation"],
                length=length,
                diverged=bool(result.metrics["diverged"]),
            )
        )
        callback.on_progress(steps, total_steps)
    callback.on_end(steps)


# ------------------------------------------------------------------------ fixed references
class _ConstantReference:
    """``train`` and ``load_policy`` of a reference whose policy is one constant action (:class:`ConstantAction`,
    :class:`FixedGains`): the action that ``action_for(config)`` gives for the training env, and the
    ``env_overrides`` the reference declares (none by default)."""

    setting: Setting
    record_episodes: bool

    @property
    def env_overrides(self) -> dict[str, Any]:
        """The env options its policies need on top of the evaluation's own: none."""
        return {}

    def action_for(self, config: AESFlockConfig) -> tuple[float, float, float]:  # pragma: no cover - provided by the reference
        raise NotImplementedError

    def train(self, env_factory: EnvFactory, total_steps: int, seed: int, callback: TrainingCallback | None = None) -> ConstantPolicy:
        """Return the constant policy, after running ``total_steps // max_cycles`` reported episodes."""
        checked_budget(total_steps, seed, minimum=0)
        config, options = training_env(env_factory, self.setting)
        policy = ConstantPolicy(
            self.action_for(config),
            self.setting,
            algorithm=algorithm_spec(self),
            hyperparameters=dataclasses.asdict(self),  # type: ignore[call-overload]
            env_options=options,
            env_overrides=self.env_overrides,
        )
        _run_fixed_policy(policy, options, config.max_cycles, total_steps, seed, callback or TrainingCallback(), self.record_episodes)
        return policy

    def load_policy(self, path: str | Path) -> ConstantPolicy:
        return _load_reference_policy(self, path, ConstantPolicy)


@dataclass(frozen=True)
class ConstantAction(_ConstantReference):
    """One constant normalised action, mid-range by default: the "no tuning at all" row."""

    name: ClassVar[str] = "constant"
    setting: Setting = "centralised"
    """"centralised" (one action per swarm) or "decentralised" (the same action for every robot)."""
    action: tuple[float, float, float] = (0.5, 0.5, 0.5)
    """Normalised (k, beta, alpha) in [0, 1]^3; times the preset's bounds gives the gains."""
    record_episodes: bool = True
    """``train`` runs whole episodes for the budget to report a flat learning curve; False: none."""

    def __post_init__(self) -> None:
        _checked_setting(self.setting)
        object.__setattr__(self, "action", _checked_action(self.action, "action"))

    def action_for(self, config: AESFlockConfig) -> tuple[float, float, float]:
        return self.action


@dataclass(frozen=True)
class FixedGains(_ConstantReference):
    """Fixed physical gains; by default the lab's hand-tuned k = 1, beta = 0.816, alpha = 0.181.

    ``model_level=True`` (default): the gains need not lie inside the preset's bounds: the policy's
    ``env_overrides`` set the env's ``action_bounds_override`` to the gains themselves and the
    policy always outputs the action (1, 1, 1), so the env applies exactly these gains (no
    rounding: 1.0 * g == g). The reward's mean-action term (TRPO preset) then sees mean(a) = 1;
    compare this row with in-bounds rows on the force and polarisation metrics rather than on the
    return. ``model_level=False``: the gains must lie inside the training env's box (as the
    hand-tuned ones do in task v1's); the policy outputs the normalised action gains / bounds, in
    float32 as every policy's output, so the applied gains equal these to float32 rounding, and the
    env keeps its own bounds.
    """

    name: ClassVar[str] = "fixed_gains"
    allowed_env_overrides: ClassVar[tuple[str, ...]] = ("action_bounds_override",)
    """The only env option its policies may carry in ``env_overrides`` (see the Algorithm protocol)."""
    setting: Setting = "centralised"
    """"centralised" or "decentralised" (every robot gets the same gains)."""
    gains: tuple[float, float, float] = HAND_TUNED_GAINS
    """Physical (k, beta, alpha), each finite and >= 0."""
    record_episodes: bool = True
    """``train`` runs whole episodes for the budget to report a flat learning curve; False: none."""
    model_level: bool = True
    """True: set the env's action bounds to the gains (any gains); False: act within the env's own
    bounds, which must contain the gains."""

    def __post_init__(self) -> None:
        _checked_setting(self.setting)
        object.__setattr__(self, "gains", _checked_action(self.gains, "gains", high=None))

    @property
    def env_overrides(self) -> dict[str, Any]:
        """The env options its policies need: action bounds equal to the gains at model level, else none."""
        return {"action_bounds_override": self.gains} if self.model_level else {}

    def action_for(self, config: AESFlockConfig) -> tuple[float, float, float]:
        if self.model_level:
            return (1.0, 1.0, 1.0)
        bounds = config.action_bounds
        inside = all((g == 0.0) or (0.0 < g <= b) for g, b in zip(self.gains, bounds))
        if not inside:
            raise ValueError(f"gains={self.gains!r} lie outside the env's action bounds {tuple(bounds.tolist())}: "
                             "expected model_level=True for them")
        k, beta, alpha = (float(g / b) if b > 0.0 else 0.0 for g, b in zip(self.gains, bounds, strict=True))
        return (k, beta, alpha)


@dataclass(frozen=True)
class RandomActions:
    """Uniform random actions in [0, 1]^3 every step (per robot when decentralised): the floor."""

    name: ClassVar[str] = "random"
    setting: Setting = "centralised"
    """"centralised" (one random action per swarm) or "decentralised" (one per robot)."""
    record_episodes: bool = True
    """``train`` runs whole episodes for the budget to report a learning curve; False: none."""

    def __post_init__(self) -> None:
        _checked_setting(self.setting)

    def train(self, env_factory: EnvFactory, total_steps: int, seed: int, callback: TrainingCallback | None = None) -> RandomPolicy:
        """Return a random policy whose stream starts at ``seed`` (the reported episodes use their own)."""
        checked_budget(total_steps, seed, minimum=0)
        config, options = training_env(env_factory, self.setting)
        common = {"algorithm": algorithm_spec(self), "hyperparameters": dataclasses.asdict(self), "env_options": options}
        # The reported episodes draw from a separate stream so the returned policy starts fresh at ``seed``.
        episode_policy = RandomPolicy(training_seeds(seed, 1)[0], self.setting, **common)
        _run_fixed_policy(episode_policy, options, config.max_cycles, total_steps, seed, callback or TrainingCallback(), self.record_episodes)
        return RandomPolicy(int(seed), self.setting, **common)

    def load_policy(self, path: str | Path) -> RandomPolicy:
        return _load_reference_policy(self, path, RandomPolicy)


# --------------------------------------------------------------- batched static-action episodes
@dataclass(frozen=True)
class StaticEpisodes:
    """Outcomes of episodes that hold one normalised action fixed, one entry per (action, seed) pair."""

    returns: np.ndarray
    """(P,) episode return, exactly what :func:`swarm_marl.rollout.run_episode` reports."""
    lengths: np.ndarray
    """(P,) int64 steps in the episode (fewer than max_cycles when it diverged)."""
    mean_force: np.ndarray
    """(P,) mean over the episode's steps of F at the applied gains."""
    final_polarisation: np.ndarray
    """(P,) polarisation after the last step."""
    diverged: np.ndarray
    """(P,) bool, True when the episode ended by divergence."""
    time_to_order: np.ndarray
    """(P,) control steps until psi stays >= ``ORDER_THRESHOLD`` to the episode's end, NaN if it
    never does: :func:`swarm_marl.rollout.run_episode`'s metric."""


def static_action_episodes(
    config: AESFlockConfig,
    actions: np.ndarray,
    seeds: Sequence[int],
    setting: Setting = "centralised",
    max_batch: int = 256,
) -> StaticEpisodes:
    """Run P episodes, pair p holding action ``actions[p]`` fixed from ``reset(seed=seeds[p])``.

    Why: a static-gain search evaluates hundreds of (gains, seed) episodes, and stepping many
    swarms per call costs several times less per env step than stepping envs one at a time (the
    vector-env rows of ``results/performance/speed.md``, by swarms per call). For a noise-free config
    (``sensing_noise == heading_noise == 0``) the episodes run as a batch of swarms through the
    envs' own episode engine (:class:`swarm_marl.engine.BatchedSwarms`: the same reset draws,
    rewards, bound, divergence rule and "keep the last finite state"), so every return equals the
    env's (bit for bit centralised; to rounding decentralised, where the env averages N equal
    actions). With noise, the envs' random streams depend on the setting (the per-robot env also
    draws observation noise), so each pair runs through :func:`swarm_marl.rollout.run_episode`.

    ``actions`` (P, 3) are normalised and must lie in [0, 1]; they are rounded to float32 first, as
    a policy's output is. ``setting`` matters only on the env path and for ``reward_mode="local"``
    (the mean of the robots' local rewards, as ``run_episode`` reports it).
    """
    _checked_setting(setting)
    actions = np.asarray(np.asarray(actions, dtype=np.float32), dtype=np.float64)
    seeds = [int(s) for s in seeds]
    if actions.ndim != 2 or actions.shape[1] != 3 or len(actions) != len(seeds):
        raise ValueError(f"actions must be (P, 3) with one seed each; got {actions.shape} and {len(seeds)} seeds")
    if not (np.isfinite(actions).all() and (actions >= 0.0).all() and (actions <= 1.0).all()):
        raise ValueError("actions must be finite and inside [0, 1]")
    if config.sensing_noise > 0.0 or config.heading_noise > 0.0:
        return _env_episodes(config, actions, seeds, setting)
    parts = [
        _batched_episodes(config, actions[start : start + max_batch], seeds[start : start + max_batch])
        for start in range(0, len(seeds), max_batch)
    ]
    return StaticEpisodes(*(np.concatenate([part[i] for part in parts]) if parts else np.empty(0) for i in range(6)))


def _env_episodes(config: AESFlockConfig, actions: np.ndarray, seeds: list[int], setting: Setting) -> StaticEpisodes:
    options = dataclasses.asdict(config)
    rows = []
    for action, seed in zip(actions, seeds):
        policy = ConstantPolicy(action, setting, algorithm="constant", hyperparameters={}, env_options=options)
        result = run_episode(policy, options, seed)
        rows.append((result.metrics["return"], result.metrics["length"], np.mean(result.trace["mean_force"][1:]),
                     result.metrics["final_polarisation"], result.metrics["diverged"], result.metrics["time_to_order"]))
    columns = list(zip(*rows)) if rows else [()] * 6
    return StaticEpisodes(
        returns=np.asarray(columns[0], dtype=np.float64),
        lengths=np.asarray(columns[1], dtype=np.int64),
        mean_force=np.asarray(columns[2], dtype=np.float64),
        final_polarisation=np.asarray(columns[3], dtype=np.float64),
        diverged=np.asarray(columns[4], dtype=bool),
        time_to_order=np.asarray(columns[5], dtype=np.float64),
    )


def _batched_episodes(config: AESFlockConfig, actions: np.ndarray, seeds: list[int]) -> tuple[np.ndarray, ...]:
    """One batch of noise-free episodes through the envs' own episode engine, one swarm per pair."""
    pairs = len(seeds)
    # reset(seed=s) in either env: a generator from gymnasium's seeding, then initial_state's draws.
    swarms = BatchedSwarms(config, pairs)
    swarms.reset(seeds=seeds)
    local = config.reward_mode == "local"
    returns = np.zeros(pairs)
    force_sum = np.zeros(pairs)
    lengths = np.zeros(pairs, dtype=np.int64)
    final_polarisation = np.zeros(pairs)
    diverged = np.zeros(pairs, dtype=bool)
    # Each pair's polarisation series from the reset state on; a finished pair repeats its last
    # value, which leaves its time to order unchanged (the last sample below the threshold stays).
    series = [swarms.summary()[:, 0].copy()]
    active = np.ones(pairs, dtype=bool)
    while active.any():
        outcome = swarms.step(actions, active, want_local_reward=local)
        results = outcome.results
        if local:
            assert outcome.local_reward is not None  # asked for
            reward = swarm_reward(outcome.local_reward)
        else:
            reward = results["reward_total"]
        returns[active] += reward[active]
        force_sum[active] += results["mean_force"][active]
        lengths[active] += 1
        final_polarisation[active] = results["polarisation"][active]
        series.append(np.where(active, results["polarisation"], series[-1]))
        diverged |= results["diverged"]
        active &= ~(results["terminated"] | results["truncated"])
    time_to_order = episode_time_to_order(np.stack(series, axis=1))
    return returns, lengths, force_sum / np.maximum(lengths, 1), final_polarisation, diverged, time_to_order


# ------------------------------------------------------------------------ static gain search
@dataclass(frozen=True)
class SearchRecord:
    """What a :class:`StaticGainSearch` run did, saved with its policy."""

    action: tuple[float, ...]
    """Best normalised action found (three values, as the search's points)."""
    gains: tuple[float, ...]
    """The physical (k, beta, alpha) it maps to under the training env's bounds."""
    score: float
    """Its mean episode return over the training seeds."""
    training_seeds: tuple[int, ...]
    """The only seeds any episode of the search started from."""
    grid_points: int
    """Grid points per axis actually used (reduced from the hyperparameter when the budget is short)."""
    final_step: float
    """Compass step when the search stopped (below min_step: converged; else the budget ran out)."""
    episodes: int
    """(gain set, seed) episodes evaluated."""
    env_steps: int
    """Environment steps those episodes took (<= total_steps)."""
    total_steps: int
    """The budget it was given."""
    wall_seconds: float
    """Wall-clock time of the search (machine-dependent, not part of the result)."""
    evaluations: tuple[tuple[tuple[float, ...], float], ...] = field(repr=False)
    """Every evaluated action and its mean training return, in evaluation order."""


@dataclass(frozen=True)
class StaticGainSearch:
    """The best static normalised action within the env's bounds, by black-box search on training seeds.

    Search (deterministic given the seed):

    1. Coarse grid: the cell centres ``low + (i + 0.5) / g * (high - low)``, i = 0 .. g-1, on each
       axis of the box [low, high] (default [0, 1]^3; g^3 points), with g = ``grid_points``,
       reduced until the grid takes at most ``grid_fraction`` of the budget (at least g = 1, the
       centre).
    2. Compass search (a pattern search; Kolda, Lewis & Torczon, SIAM Review 45, 2003) from the
       best grid point: poll the 6 points +-step * (high - low) along each axis (clipped to the
       box), move to the best one if it beats the current point (ties keep the current one),
       otherwise halve the step; start at half the grid spacing, stop when the step falls below
       ``min_step`` or the next poll would not fit.

    Measured at N = 100, 1000 steps: in both presets the best static action in the full box has
    k = 0 (springs off, so F = 0 and the force terms vanish) and does not flock; in the DDPG
    preset every k = 0 action ties, so beta and alpha there are arbitrary. Raise ``low[0]`` to
    search among gains that keep the springs on; measured with ``low=(0.5, 0, 0)``, the best
    static action by return still does not flock (polarisation about 0.1), although gains in the
    TRPO box that do (k = 2, beta = 1, alpha = 0.1: polarisation 0.99) exist with a lower return.

    A candidate's score is its mean episode return (the env's team reward; the mean local reward
    when ``reward_mode="local"``) over ``n_seeds`` training seeds, the same seeds for every
    candidate; the episodes run batched (:func:`static_action_episodes`). Each round is started only
    if all its episodes fit the remaining budget at full length, so ``env_steps <= total_steps``.
    Every evaluated episode is reported to the callback. The record is ``policy.info["search"]``.
    """

    name: ClassVar[str] = "static_search"
    setting: Setting = "centralised"
    """"centralised" or "decentralised" (the found action is applied by every robot)."""
    grid_points: int = 5
    """Coarse-grid points per axis (cell centres), before any reduction for the budget."""
    n_seeds: int = 2
    """Training seeds every candidate is scored on."""
    grid_fraction: float = 0.5
    """Largest fraction of the budget the coarse grid may use; the rest goes to refinement."""
    min_step: float = 0.01
    """Compass search stops once its step is below this (as a fraction of the box's width)."""
    low: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Lower corner of the searched box of normalised actions, e.g. (0.5, 0, 0) to keep k >= half its bound."""
    high: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Upper corner of the searched box (an axis with low == high is held fixed)."""
    max_batch: int = 256
    """Most swarms stepped together in one core call (bounds memory at large N)."""

    def __post_init__(self) -> None:
        _checked_setting(self.setting)
        for name in ("grid_points", "n_seeds", "max_batch"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}={value!r} is invalid: expected an integer >= 1")
        if not 0.0 < self.grid_fraction <= 1.0:
            raise ValueError(f"grid_fraction={self.grid_fraction!r} is invalid: expected a number in (0, 1]")
        if not 0.0 < self.min_step < 1.0:
            raise ValueError(f"min_step={self.min_step!r} is invalid: expected a number in (0, 1)")
        low, high = _checked_action(self.low, "low"), _checked_action(self.high, "high")
        if any(a > b for a, b in zip(low, high)):
            raise ValueError(f"low={low!r} is invalid: expected low <= high={high!r} on every axis")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def train(self, env_factory: EnvFactory, total_steps: int, seed: int, callback: TrainingCallback | None = None) -> ConstantPolicy:
        """Search within ``total_steps`` env steps on seeds from ``training_seeds(seed, n_seeds)``."""
        checked_budget(total_steps, seed, minimum=0)
        started = time.perf_counter()
        callback = callback or TrainingCallback()
        config, options = training_env(env_factory, self.setting)
        candidate_cost = self.n_seeds * config.max_cycles  # steps of one candidate at full length
        if total_steps < candidate_cost:
            raise ValueError(
                f"total_steps={total_steps} is too small: one candidate on n_seeds={self.n_seeds} seeds of "
                f"max_cycles={config.max_cycles} needs {candidate_cost} steps"
            )
        seeds = training_seeds(seed, self.n_seeds)
        grid = self.grid_points
        while grid > 1 and grid**3 * candidate_cost > self.grid_fraction * total_steps:
            grid -= 1
        scores: dict[tuple[float, ...], float] = {}
        progress = {"episodes": 0, "env_steps": 0}
        callback.on_start(total_steps)

        def evaluate(points: list[tuple[float, ...]]) -> None:
            """Score the points not yet scored (one batch) and report their episodes."""
            fresh = [p for p in dict.fromkeys(points) if p not in scores]
            if not fresh:
                return
            actions = np.repeat(np.asarray(fresh), self.n_seeds, axis=0)
            outcome = static_action_episodes(config, actions, seeds * len(fresh), self.setting, self.max_batch)
            for point, row in zip(fresh, outcome.returns.reshape(len(fresh), self.n_seeds)):
                scores[point] = float(row.mean())
            before = progress["env_steps"]
            for pair in np.lexsort((np.arange(len(actions)), outcome.lengths)):  # finishing order
                steps_then = before + int(np.minimum(outcome.lengths, outcome.lengths[pair]).sum())
                callback.on_episode(
                    EpisodeRecord(
                        episode=progress["episodes"],
                        env_steps=steps_then,
                        episode_return=float(outcome.returns[pair]),
                        mean_force=float(outcome.mean_force[pair]),
                        final_polarisation=float(outcome.final_polarisation[pair]),
                        length=int(outcome.lengths[pair]),
                        diverged=bool(outcome.diverged[pair]),
                    )
                )
                progress["episodes"] += 1
                callback.on_progress(steps_then, total_steps)
            progress["env_steps"] = before + int(outcome.lengths.sum())

        def as_point(values: Sequence[float]) -> tuple[float, ...]:
            # Rounded to float32 like a policy's output, so equal points compare equal.
            return tuple(float(v) for v in np.asarray(values, dtype=np.float32))

        width = np.asarray(self.high) - np.asarray(self.low)
        axes = [[self.low[dim] + (i + 0.5) / grid * width[dim] for i in range(grid)] for dim in range(3)]
        grid_list = [as_point(p) for p in itertools.product(*axes)]
        evaluate(grid_list)
        best = max(grid_list, key=lambda p: scores[p])  # first of equals, in grid order
        compass = 0.5 / grid
        while compass >= self.min_step:
            poll = []
            for dim, sign in itertools.product(range(3), (1.0, -1.0)):
                moved = list(best)
                moved[dim] = min(self.high[dim], max(self.low[dim], moved[dim] + sign * compass * width[dim]))
                point = as_point(moved)
                if point != best:
                    poll.append(point)
            unscored = [p for p in dict.fromkeys(poll) if p not in scores]
            if progress["env_steps"] + len(unscored) * candidate_cost > total_steps:
                break
            evaluate(unscored)
            challenger = max(poll, key=lambda p: scores[p]) if poll else best
            if scores[challenger] > scores[best]:
                best = challenger
            else:
                compass /= 2.0

        record = SearchRecord(
            action=best,
            gains=tuple(float(g) for g in np.asarray(best) * config.action_bounds),
            score=scores[best],
            training_seeds=tuple(seeds),
            grid_points=grid,
            final_step=compass,
            episodes=progress["episodes"],
            env_steps=progress["env_steps"],
            total_steps=int(total_steps),
            wall_seconds=time.perf_counter() - started,
            evaluations=tuple((point, score) for point, score in scores.items()),
        )
        callback.on_end(progress["env_steps"])
        return ConstantPolicy(
            best,
            self.setting,
            algorithm=algorithm_spec(self),
            hyperparameters=dataclasses.asdict(self),
            env_options=options,
            info={"search": dataclasses.asdict(record)},
        )

    def load_policy(self, path: str | Path) -> ConstantPolicy:
        return _load_reference_policy(self, path, ConstantPolicy)
