"""The former home of the SB3 learners' shared pieces, kept as an import path for code that used it.

Each piece now lives in a module of its own concern:

* :mod:`swarm_marl.algorithms.sb3_training` — :class:`EpisodeRecorder`, :class:`BudgetCallback`,
  :func:`run_learner`, :class:`BatchedNormalNoise`, :func:`seed_training_envs` and the training envs;
* :mod:`swarm_marl.algorithms.sb3_td3` — :class:`LeanTD3TrainMixin` (SB3's ``TD3.train``, leaner);
* :mod:`swarm_marl.algorithms.sb3_trpo` — :class:`GaussianFisherTRPOMixin` (TRPO's closed-form curvature);
* :mod:`swarm_marl.algorithms.sb3_policy` — :class:`SB3Policy`, :func:`load_sb3_policy`, ``WEIGHTS_FILE``;
* :mod:`swarm_marl.algorithms.sb3_learner` — :class:`SB3Learner`, the four learners' base;
* :mod:`swarm_marl.algorithms.policy_io` — :func:`own_policy_metadata`, :func:`spaces_of`;
* :mod:`swarm_marl.algorithms.train_checks` — :func:`as_int_tuple`, :func:`check_positive`;
* :mod:`swarm_marl.algorithms.threads` — :func:`torch_threads`.
"""

from swarm_marl.algorithms.policy_io import own_policy_metadata, spaces_of
from swarm_marl.algorithms.sb3_learner import PolicyT, SB3Learner
from swarm_marl.algorithms.sb3_policy import WEIGHTS_FILE, SB3Policy, constant_schedule, load_sb3_policy
from swarm_marl.algorithms.sb3_td3 import LeanTD3TrainMixin
from swarm_marl.algorithms.sb3_training import (
    BatchedNormalNoise,
    BudgetCallback,
    EpisodeRecorder,
    run_learner,
    seed_training_envs,
)
from swarm_marl.algorithms.sb3_trpo import GaussianFisherTRPOMixin
from swarm_marl.algorithms.threads import torch_threads
from swarm_marl.algorithms.train_checks import as_int_tuple, check_positive

__all__ = [
    "WEIGHTS_FILE",
    "BatchedNormalNoise",
    "BudgetCallback",
    "EpisodeRecorder",
    "GaussianFisherTRPOMixin",
    "LeanTD3TrainMixin",
    "PolicyT",
    "SB3Learner",
    "SB3Policy",
    "as_int_tuple",
    "check_positive",
    "constant_schedule",
    "load_sb3_policy",
    "own_policy_metadata",
    "run_learner",
    "seed_training_envs",
    "spaces_of",
    "torch_threads",
]
