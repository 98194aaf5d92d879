"""The episodes in progress of n swarms, summed step by step, and the record each one ends with.

One rule for every bundled learner's learning curve (the SB3 learners' ``EpisodeRecorder`` and the
seed-batched learners' ``SeedEpisodes``): an episode's return is the sum over its steps of the
swarm's reward (the mean over its robots), its mean force the mean over its steps of the swarm's
mean force, and its final polarisation and divergence those of its last step.
"""

from __future__ import annotations

import numpy as np

from swarm_marl.api import EpisodeRecord


class SwarmEpisodeSums:
    """Running sums of the current episode of each of ``swarms`` swarms."""

    def __init__(self, swarms: int) -> None:
        self.returns = np.zeros(swarms)
        self.force_sums = np.zeros(swarms)
        self.lengths = np.zeros(swarms, dtype=np.int64)

    def add(self, rewards: np.ndarray, mean_force: np.ndarray) -> None:
        """Account one step of every swarm: its reward and its mean force, ``(swarms,)`` each."""
        self.returns += rewards
        self.force_sums += mean_force
        self.lengths += 1

    def close(self, swarm: int | np.integer, *, episode: int | np.integer, env_steps: int, final_polarisation: float,
              diverged: bool) -> EpisodeRecord:
        """The record of swarm ``swarm``'s episode, which its last step ended; its sums start again."""
        length = int(self.lengths[swarm])
        record = EpisodeRecord(
            episode=int(episode),
            env_steps=int(env_steps),
            episode_return=float(self.returns[swarm]),
            mean_force=float(self.force_sums[swarm] / length),
            final_polarisation=float(final_polarisation),
            length=length,
            diverged=bool(diverged),
        )
        self.returns[swarm] = self.force_sums[swarm] = 0.0
        self.lengths[swarm] = 0
        return record

    def clear(self) -> None:
        """Drop the episodes in progress (the envs were reset)."""
        self.returns[:] = self.force_sums[:] = 0.0
        self.lengths[:] = 0
