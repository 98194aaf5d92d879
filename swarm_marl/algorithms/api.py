"""The plug-in algorithm API, at its old import path.

The protocols and types live in :mod:`swarm_marl.api` (where the evaluation code can see them without
importing the algorithms); this module re-exports each of them because third-party algorithms import
``swarm_marl.algorithms.api`` (the README named it before), and keeps doing so.
"""

from swarm_marl.api import (
    SETTINGS,
    Algorithm,
    EnvFactory,
    EpisodeRecord,
    Policy,
    SeedGroupAlgorithm,
    Setting,
    TrainingCallback,
)

__all__ = [
    "SETTINGS",
    "Algorithm",
    "EnvFactory",
    "EpisodeRecord",
    "Policy",
    "SeedGroupAlgorithm",
    "Setting",
    "TrainingCallback",
]
