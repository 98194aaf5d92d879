"""Algorithms for the AES flocking benchmark: the plug-in surface, the bundled learners, the references.

    from swarm_marl.algorithms import get_algorithm, list_algorithms, load_policy

    list_algorithms()                        # registered names, e.g. ['constant', 'ddpg', ...]
    algo = get_algorithm("static_search", setting="centralised")
    policy = algo.train(env_factory, total_steps=100_000, seed=0)
    policy.save("runs/static")
    policy = load_policy("runs/static")      # in any process

The package, from what every algorithm uses to what implements one (docs/algorithms.md draws it):

* the plug-in surface, what a third-party algorithm sees: this module (the protocols of
  :mod:`swarm_marl.api` re-exported), :mod:`~swarm_marl.algorithms.registry` (names and specs to
  classes) and :mod:`~swarm_marl.algorithms.policy_io` (the saved-policy directory);
* :mod:`~swarm_marl.algorithms.references`: the non-learning rows (fixed gains, static search,
  random, constant), on the plug-in surface alone;
* one sub-package per learner family, each with its hyperparameters defined once and its
  Stable-Baselines3 and seed-batched implementations side by side: :mod:`~swarm_marl.algorithms.ddpg`
  (``sb3``, ``batched``), :mod:`~swarm_marl.algorithms.td3` (``sb3``, ``batched``, and the TD3
  update DDPG shares), :mod:`~swarm_marl.algorithms.trpo` and :mod:`~swarm_marl.algorithms.ppo`;
* :mod:`~swarm_marl.algorithms.common`: what the learners share (checks, networks, the SB3 loop and
  policy, the seed-batched machinery).

This package stays light: importing it loads neither torch nor stable-baselines3. The algorithms
themselves are imported only when a spec names them.
"""

from swarm_marl.algorithms.policy_io import (
    FORMAT_VERSION,
    METADATA_FILE,
    WEIGHTS_FILE,
    PolicyMetadata,
    env_options_of,
    load_policy,
    load_torch_state,
    policy_env_options,
    read_policy_metadata,
    save_policy_metadata,
    save_torch_state,
)
from swarm_marl.algorithms.registry import (
    ENTRY_POINT_GROUP,
    UnknownAlgorithmError,
    UntrustedCodeError,
    algorithm_spec,
    check_env_overrides,
    get_algorithm,
    is_trusted_spec,
    list_algorithms,
    resolve_algorithm_class,
)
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
    "ENTRY_POINT_GROUP",
    "FORMAT_VERSION",
    "METADATA_FILE",
    "SETTINGS",
    "WEIGHTS_FILE",
    "Algorithm",
    "EnvFactory",
    "EpisodeRecord",
    "Policy",
    "PolicyMetadata",
    "SeedGroupAlgorithm",
    "Setting",
    "TrainingCallback",
    "UnknownAlgorithmError",
    "UntrustedCodeError",
    "algorithm_spec",
    "check_env_overrides",
    "env_options_of",
    "get_algorithm",
    "is_trusted_spec",
    "list_algorithms",
    "load_policy",
    "load_torch_state",
    "policy_env_options",
    "read_policy_metadata",
    "resolve_algorithm_class",
    "save_policy_metadata",
    "save_torch_state",
]
