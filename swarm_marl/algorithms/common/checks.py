"""What every bundled algorithm checks: its settings when built, the budget, the seed and the env in ``train``.

One copy of each rule, so that the references, the SB3 learners and the seed-batched learners refuse
the same arguments with the same words.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_marl.algorithms.policy_io import env_options_of
from swarm_marl.api import EnvFactory, Setting
from swarm_marl.config import AESFlockConfig
from swarm_marl.envs.aes_flock import AESFlockEnv
from swarm_marl.envs.centralised import AESFlockCentralisedEnv


def as_int_tuple(instance: Any, *names: str) -> None:
    """Frozen-dataclass fields given as lists (from JSON) become tuples of ints."""
    for name in names:
        object.__setattr__(instance, name, tuple(int(v) for v in getattr(instance, name)))


def check_positive(instance: Any, *names: str) -> None:
    """``ValueError`` naming the first field of ``names`` that is not a number > 0."""
    for name in names:
        value = getattr(instance, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise ValueError(f"{name}={value!r} is invalid: expected a number > 0")


def check_non_negative(instance: Any, *names: str) -> None:
    """``ValueError`` naming the first field of ``names`` that is not a number >= 0."""
    for name in names:
        value = getattr(instance, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
            raise ValueError(f"{name}={value!r} is invalid: expected a number >= 0")


def check_non_negative_int(instance: Any, *names: str) -> None:
    """``ValueError`` naming the first field of ``names`` that is not an integer >= 0 (a bool is not one here)."""
    for name in names:
        value = getattr(instance, name)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name}={value!r} is invalid: expected an integer >= 0")


def check_total_steps(total_steps: int, minimum: int = 1) -> None:
    """``ValueError`` unless ``total_steps`` is an integer >= ``minimum`` (a bool is not an integer here)."""
    if isinstance(total_steps, bool) or not isinstance(total_steps, (int, np.integer)) or total_steps < minimum:
        raise ValueError(f"total_steps={total_steps!r} is invalid: expected an integer >= {minimum}")


def check_seed(seed: int) -> None:
    """``ValueError`` unless ``seed`` is an integer (a bool is not one here)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed={seed!r} is invalid: expected an integer")


def checked_budget(total_steps: int, seed: int, minimum: int = 1) -> None:
    """:func:`check_total_steps` then :func:`check_seed`. The references take ``minimum=0`` (a
    budget of no steps returns their policy without running an episode); learners need a step."""
    check_total_steps(total_steps, minimum)
    check_seed(seed)


def training_env(env_factory: EnvFactory, setting: Setting) -> tuple[AESFlockConfig, dict[str, Any]]:
    """The config and env options of the factory's env; ``TypeError`` unless it is the setting's env class.

    The bundled algorithms build their training envs (vectorised) from these options, so a wrapper
    around the factory's env would be ignored: a wrapped env is refused rather than dropped."""
    env = env_factory()
    try:
        base = getattr(env, "unwrapped", env)
        expected = AESFlockCentralisedEnv if setting == "centralised" else AESFlockEnv
        if not isinstance(base, expected):
            raise TypeError(
                f"a {setting} algorithm needs an env factory returning {expected.__name__}, got {type(base).__name__}"
            )
        if base is not env:
            raise TypeError(
                f"the env factory returned a wrapped {expected.__name__} ({type(env).__name__}); the bundled "
                "algorithms build their training envs from its options and would ignore the wrapper: return the "
                "env itself"
            )
        return base.config, env_options_of(env)
    finally:
        env.close()
