"""Run one episode of a policy through the public env API and measure it.

The same function serves both settings, so every method is measured by the same code:
centralised policies get the image observation, decentralised ones the per-robot observations
stacked to (N, obs_dim).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from swarm_marl.api import Policy
from swarm_marl.core import metrics
from swarm_marl.envs.aes_flock import AESFlockEnv
from swarm_marl.envs.centralised import AESFlockCentralisedEnv

#: Window of the "last-100-step mean polarisation" metric.
LAST_WINDOW = 100
#: Polarisation threshold of the time-to-order metric.
ORDER_THRESHOLD = 0.95


@dataclass
class EpisodeResult:
    """The metrics of one evaluation episode (see ``EPISODE_METRICS``) and, optionally, its trace."""

    metrics: dict[str, float]
    trace: dict[str, np.ndarray] = field(default_factory=dict)
    """Per-step series, index 0 the reset state: "polarisation", "mean_force", "mean_force_unit"."""
    snapshots: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Requested steps -> (positions (N, 2), headings (N,), alive (N,) bool) copies."""


EPISODE_METRICS = (
    "return",
    "length",
    "final_polarisation",
    "last100_polarisation",
    "final_mean_force",
    "final_mean_force_unit",
    "mean_abs_strain",
    "time_to_order",
    "radius_of_gyration",
    "largest_component_fraction",
    "min_pairwise_distance",
    "diverged",
)

#: Metrics of an episode with robot failures (added to ``EPISODE_METRICS``'s when the episode is
#: set up with failures: ``failure_fraction`` > 0 or a ``failures`` reset option):
#: ``recovery_time`` (``core.metrics.recovery_time`` of psi around the first failure step, in
#: control steps; -1 never, which includes a first failure on the episode's last step; 0 when no
#: robot fails within the episode) and ``n_failed`` (robots failed by the end; 0 when none).
#: With failures, psi is the survivors' (the envs' infos) and, with ``failure_mode="vanish"``,
#: ``largest_component_fraction`` is that of the survivors' proximity graph.
FAILURE_METRICS = ("recovery_time", "n_failed")


def swarm_reward(robot_rewards: np.ndarray) -> np.ndarray:
    """What a step adds to an episode's return when each robot is rewarded: the mean over the robots
    (last axis). Every robot's reward is the team reward unless ``reward_mode="local"``. The one rule
    of :func:`run_episode` and of the batched static-action episodes of the references."""
    return np.mean(robot_rewards, axis=-1)


def episode_time_to_order(polarisation_series: np.ndarray) -> np.ndarray:
    """The ``time_to_order`` metric of (B, T) or (T,) polarisation series (index 0 the reset state):
    control steps until psi stays >= :data:`ORDER_THRESHOLD` to the end, NaN when it never does."""
    steps = metrics.time_to_order(np.asarray(polarisation_series), ORDER_THRESHOLD)
    return np.where(steps >= 0, np.asarray(steps, dtype=np.float64), np.nan)


def make_env(setting: str, env_options: Mapping[str, Any]) -> AESFlockCentralisedEnv | AESFlockEnv:
    """A fresh env of the setting ("centralised" or "decentralised") with these options."""
    if setting == "centralised":
        return AESFlockCentralisedEnv(**env_options)
    if setting == "decentralised":
        return AESFlockEnv(**env_options)
    raise ValueError(f"setting={setting!r} is invalid: expected 'centralised' or 'decentralised'")


def run_episode(
    policy: Policy,
    env_options: Mapping[str, Any],
    seed: int,
    reset_options: Mapping[str, Any] | None = None,
    snapshot_steps: tuple[int, ...] = (),
) -> EpisodeResult:
    """Run ``policy`` for one full episode from ``reset(seed=seed, options=reset_options)``.

    ``time_to_order`` is in control steps, NaN when the swarm never stays ordered (psi >= 0.95 to
    the end). ``diverged`` is 1.0 or 0.0.
    """
    env = make_env(policy.setting, env_options)
    options = None if reset_options is None else dict(reset_options)
    # One of the two is None. isinstance cannot narrow the union for mypy: AESFlockEnv's base
    # (pettingzoo's ParallelEnv) is untyped, so it might also subclass the centralised env.
    central = cast(AESFlockCentralisedEnv, env) if isinstance(env, AESFlockCentralisedEnv) else None
    parallel = None if central is not None else cast(AESFlockEnv, env)
    info: dict[str, Any]
    if central is not None:
        image, info = central.reset(seed=seed, options=options)
    else:
        assert parallel is not None
        observations, agent_infos = parallel.reset(seed=seed, options=options)
        info = agent_infos[parallel.possible_agents[0]]
    # Infos hold numpy float64 scalars; the metrics are Python floats of the same values.
    polarisation = [float(info["polarisation"])]
    force = [float(info["mean_force"])]
    force_unit = [float(info["mean_force_unit"])]
    snapshots: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    if 0 in snapshot_steps:
        snapshots[0] = (np.array(env.positions), np.array(env.headings), np.array(env.alive))
    total_return, steps, done, diverged = 0.0, 0, False, False
    while not done:
        if central is not None:
            action = policy.act(image[None])[0]
            image, reward, terminated, truncated, info = central.step(action)
        else:
            assert parallel is not None
            agents = parallel.agents
            actions = policy.act(np.stack([observations[agent] for agent in agents]))
            observations, rewards, terminations, truncations, agent_infos = parallel.step(dict(zip(agents, actions)))
            info = agent_infos[agents[0]]
            reward = float(swarm_reward(np.asarray([rewards[agent] for agent in agents])))
            # (with robot failures an agent may terminate alone; the episode ends when none is left)
            terminated = not parallel.agents and terminations[agents[0]]
            truncated = truncations[agents[0]]
        steps += 1
        total_return += float(reward)
        polarisation.append(float(info["polarisation"]))
        force.append(float(info["mean_force"]))
        force_unit.append(float(info["mean_force_unit"]))
        diverged = diverged or bool(info["diverged"])
        if steps in snapshot_steps:
            snapshots[steps] = (np.array(env.positions), np.array(env.headings), np.array(env.alive))
        done = terminated or truncated
    positions = np.asarray(env.positions)[None]
    failure_steps = env._episode.engine.failure_steps[0]
    first_failure = int(failure_steps.min())
    failing = first_failure <= env.config.max_cycles
    survivors = np.asarray(env.alive)[None] if failing and env.config.failure_mode == "vanish" else None
    _, largest = metrics.connected_components(positions, env.config.cutoff, survivors)
    result = {
        "return": total_return,
        "length": float(steps),
        "final_polarisation": polarisation[-1],
        "last100_polarisation": float(np.mean(polarisation[-LAST_WINDOW:])),
        "final_mean_force": force[-1],
        "final_mean_force_unit": force_unit[-1],
        "mean_abs_strain": float(info["mean_abs_strain"]),
        "time_to_order": float(episode_time_to_order(np.asarray(polarisation))),
        "radius_of_gyration": float(info["radius_of_gyration"]),
        "largest_component_fraction": float(largest[0]),
        "min_pairwise_distance": float(metrics.min_pairwise_distance(positions)[0]),
        "diverged": float(diverged),
    }
    # Failure metrics whenever the episode was set up with failures, so every episode of a failure
    # scenario has the same metrics: none failing (none drawn, or all after the episode's end) is 0 and 0.
    if env.config.failure_fraction > 0 or (options or {}).get("failures") is not None:
        failed = first_failure < len(polarisation)  # t_f within the episode (the last step included)
        recovery = metrics.recovery_time(np.asarray(polarisation), first_failure) if failed else 0
        result["recovery_time"] = float(recovery)
        result["n_failed"] = float(np.count_nonzero(~np.asarray(env.alive)))
    env.close()
    trace = {
        "polarisation": np.asarray(polarisation),
        "mean_force": np.asarray(force),
        "mean_force_unit": np.asarray(force_unit),
    }
    return EpisodeResult(metrics=result, trace=trace, snapshots=snapshots)
