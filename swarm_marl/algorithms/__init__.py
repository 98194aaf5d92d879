"""Algorithms for the AES flocking benchmark: the plug-in protocol, the registry and saved policies.

    from swarm_marl.algorithms import get_algorithm, list_algorithms, load_policy

    list_algorithms()                        # registered names, e.g. ['constant', 'ddpg', ...]
    algo = get_algorithm("static_search", setting="centralised")
    policy = algo.train(env_factory, total_steps=100_000, seed=0)
    policy.save("runs/static")
    policy = load_policy("runs/static")      # in any process

This package stays light: importing it loads neither torch nor stable-baselines3. The algorithms
themselves (``references``, and the learners) are imported only when a spec names them.
"""

from swarm_marl.algorithms.policy_io import (
    FORMAT_VERSION,
    METADATA_FILE,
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
