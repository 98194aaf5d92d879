"""The held-out evaluation protocol, the same for every method.

* Evaluation episode e of a scenario starts from ``reset(seed=eval_seed_base + e)``. The seeds are
  disjoint from every training seed, from the seeds an algorithm may derive from its run seed
  (``seed + i`` for its i-th parallel env, as SB3's ``VecEnv.seed`` does, for i below
  ``DERIVED_SEED_SPAN``) and from the bundled algorithms' training episode seeds (>= 2**31):
  ``check_seeds_disjoint`` refuses a suite where they could meet. These seed rules live in
  :mod:`swarm_marl.seeding`, which the algorithms read too; :mod:`swarm_marl.benchmark` re-exports
  ``DERIVED_SEED_SPAN``, ``evaluation_seeds`` and ``check_seeds_disjoint``.
* Every method gets the same initial states: they are drawn once per scenario from a reference env
  (:func:`initial_states`) and passed to each episode as ``reset(options={"positions", "headings"})``,
  so two methods' episodes start from identical robots whatever their env's setting or options.
  The episode's own noise comes from the env's generator, seeded by the same evaluation seed.
* Each episode is one call of :func:`swarm_marl.rollout.run_episode`, which measures
  :data:`swarm_marl.rollout.EPISODE_METRICS`; the policy's env options come from
  :func:`swarm_marl.algorithms.policy_env_options` (its optional ``env_overrides``).
* A policy is evaluated on a scenario only where the scenario's observation has the shape of its
  training env's (:func:`applicability`). Per-robot observations do not depend on N, so
  decentralised policies apply at any N; a centralised policy's image has side ceil(sqrt N), so it
  applies only at the N with its training image size. This is a rule about observation spaces, the
  same for every algorithm, not a list of algorithms.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarm_marl.api import Policy, Setting
from swarm_marl.config import CONFIG_DEFAULTS
from swarm_marl.envs.aes_flock import AESFlockEnv
from swarm_marl.rollout import EPISODE_METRICS, FAILURE_METRICS, EpisodeResult, make_env, run_episode

#: Evaluation episodes per policy and scenario unless a suite or ``swarm-marl eval`` says otherwise.
EVAL_EPISODES = 10

#: Per-step series of an evaluation episode kept for the plots (see ``EpisodeResult.trace``).
TRACE_KEYS = ("polarisation", "mean_force", "mean_force_unit")


def initial_states(env_options: Mapping[str, Any], seeds: Sequence[int]) -> list[dict[str, Any]]:
    """The initial positions and headings of ``reset(seed)`` for each seed, from a reference env,
    and, when the options configure robot failures, the failure schedule that reset drew
    (``"failures"``: robot -> step), so that every method meets the same failures.

    Both settings draw the start (and the failures) from the same core functions with the same
    generator, so the decentralised env serves as the reference for either.
    """
    env = make_env("decentralised", env_options)
    states = []
    for seed in seeds:
        env.reset(seed=int(seed))
        state: dict[str, Any] = {"positions": np.array(env.positions), "headings": np.array(env.headings)}
        if env.config.failure_fraction > 0:
            steps = env._episode.engine.failure_steps[0]
            state["failures"] = {int(i): int(steps[i]) for i in np.flatnonzero(steps <= env.config.max_cycles)}
        states.append(state)
    env.close()
    return states


def observation_shape(setting: Setting, env_options: Mapping[str, Any]) -> tuple[int, ...]:
    """The shape of what a policy of ``setting`` sees in an env with these options (per robot when
    decentralised)."""
    env = make_env(setting, env_options)
    try:
        space: Any
        if isinstance(env, AESFlockEnv):
            space = env.observation_space(env.possible_agents[0])
        else:
            space = env.observation_space
        assert space.shape is not None
        return tuple(space.shape)
    finally:
        env.close()


def applicability(setting: Setting, train_options: Mapping[str, Any], eval_options: Mapping[str, Any]) -> str | None:
    """None when a policy trained with ``train_options`` can act in ``eval_options``; else the reason."""
    trained, evaluated = observation_shape(setting, train_options), observation_shape(setting, eval_options)
    if trained == evaluated:
        return None
    return f"not applicable: {setting} observation shape {evaluated} differs from the training shape {trained}"


@dataclass
class ScenarioEvaluation:
    """Every evaluation episode of one policy on one scenario."""

    eval_seeds: tuple[int, ...]
    metrics: list[dict[str, float]]
    """Per episode, :data:`EPISODE_METRICS` by name (and ``FAILURE_METRICS`` when robots fail)."""
    traces: dict[str, np.ndarray] = field(default_factory=dict)
    """Per :data:`TRACE_KEYS` name, (episodes, max_cycles + 1) float32, NaN after an early end."""
    snapshot_steps: tuple[int, ...] = ()
    """The steps of ``positions`` and ``headings`` (of the first episode) that the episode reached."""
    positions: np.ndarray | None = None
    """(snapshots, N, 2) float32."""
    headings: np.ndarray | None = None
    """(snapshots, N) float32."""


def evaluate_policy(
    make_policy: Callable[[], Policy],
    env_options: Mapping[str, Any],
    eval_seeds: Sequence[int],
    snapshot_steps: Sequence[int] = (),
) -> ScenarioEvaluation:
    """Run the held-out episodes of one scenario: same seeds and initial states for every policy.

    ``make_policy`` is called once per episode (the benchmark passes ``load_policy`` of the saved
    policy): so every episode starts from the same policy state, even for a policy with internal
    state such as a random-action stream, and an episode's numbers depend only on the saved policy,
    the options and its seed (``swarm-marl eval`` reproduces any of them). ``env_options`` are the
    scenario's options; the policy's ``env_overrides`` are applied on top. Snapshots are kept from
    the first episode only.
    """
    from swarm_marl.algorithms import policy_env_options

    metrics: list[dict[str, float]] = []
    traces: dict[str, np.ndarray] = {}
    starts: list[dict[str, np.ndarray]] = []
    first: EpisodeResult | None = None
    wanted: tuple[int, ...] = ()
    horizon = 0
    for index, seed in enumerate(eval_seeds):
        policy = make_policy()
        options = policy_env_options(policy, env_options)
        if index == 0:
            horizon = int(options.get("max_cycles", CONFIG_DEFAULTS["max_cycles"]))
            starts = initial_states(options, eval_seeds)
            wanted = tuple(sorted({int(step) for step in snapshot_steps if 0 <= step <= horizon}))
            traces = {key: np.full((len(eval_seeds), horizon + 1), np.nan, dtype=np.float32) for key in TRACE_KEYS}
        result = run_episode(
            policy, options, int(seed), reset_options=starts[index], snapshot_steps=wanted if index == 0 else ()
        )
        names = EPISODE_METRICS + tuple(name for name in FAILURE_METRICS if name in result.metrics)
        metrics.append({name: float(result.metrics[name]) for name in names})
        for key in TRACE_KEYS:
            series = np.asarray(result.trace[key], dtype=np.float32)[: horizon + 1]
            traces[key][index, : series.shape[0]] = series
        if index == 0:
            first = result
    evaluation = ScenarioEvaluation(eval_seeds=tuple(int(s) for s in eval_seeds), metrics=metrics, traces=traces)
    if first is not None and first.snapshots:
        reached = tuple(step for step in wanted if step in first.snapshots)
        evaluation.snapshot_steps = reached
        evaluation.positions = np.stack([first.snapshots[s][0] for s in reached]).astype(np.float32)
        evaluation.headings = np.stack([first.snapshots[s][1] for s in reached]).astype(np.float32)
    return evaluation
