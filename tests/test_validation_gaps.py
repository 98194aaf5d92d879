"""Inputs an adversarial user tried that once slipped past validation (issue 24, "Validation gaps"):
each is refused up front, with the option, key or file named, or accepted alike where it should be."""

from __future__ import annotations

import copy
import dataclasses
import datetime

import numpy as np
import pytest

from swarm_marl.config import MAX_INTEGER_OPTION, AESFlockConfig


def _int_options() -> list[str]:
    return [f.name for f in dataclasses.fields(AESFlockConfig) if f.type in ("int", int)]


def test_every_int_option_is_covered():
    assert set(_int_options()) == {"n_robots", "substeps", "max_cycles", "failure_step", "image_channels"}


@pytest.mark.parametrize("name", ["n_robots", "substeps", "max_cycles", "failure_step", "image_channels"])
@pytest.mark.parametrize("value", [10**30, MAX_INTEGER_OPTION + 1, np.iinfo(np.int64).max])
def test_integers_beyond_the_engine_are_refused_naming_the_option(name, value):
    with pytest.raises(ValueError, match=rf"^{name}="):
        AESFlockConfig(**{name: value})


def test_the_largest_integer_option_runs():
    from swarm_marl import AESFlockEnv

    env = AESFlockEnv(n_robots=4, max_cycles=MAX_INTEGER_OPTION, failure_step=MAX_INTEGER_OPTION,
                      failure_fraction=0.3)
    env.reset(seed=0)
    env.step({agent: np.zeros(3, dtype=np.float32) for agent in env.agents})


def test_bench_set_of_a_huge_integer_fails_at_suite_validation():
    from swarm_marl.benchmark.suites import load_suite, parse_assignment

    with pytest.raises(ValueError, match=r"suite 'quick'.*max_cycles=10{30}"):
        load_suite("quick", [parse_assignment(f"env.max_cycles={10**30}")])


# ----------------------------------------------------------------------------- suite keys
_SUITE = {"name": "t", "seeds": [0], "env": {}, "algorithms": [{"label": "fixed", "spec": "fixed_gains", "steps": 0}]}
_WRONG = [5, 0.5, "high", True, [1], {"a": 1}, datetime.date(2020, 1, 1)]


def _suite_with(path: tuple[str, ...], value):
    data = copy.deepcopy(_SUITE)
    node = data
    for part in path[:-1]:
        node = node[part][0] if isinstance(node[part], list) else node[part]
    node[path[-1]] = value
    return data


_KEYS = [
    ("description",), ("confidence",), ("snapshot_steps",), ("eval_episodes",), ("eval_seed_base",),
    ("bootstrap_reps",), ("bootstrap_seed",), ("seeds",), ("reuse_training_from",), ("name",),
    ("algorithms", "label"), ("algorithms", "spec"), ("algorithms", "steps"), ("algorithms", "hyperparameters"),
    ("algorithms", "env"), ("env",), ("env", "action_bounds_override"), ("env", "max_cycles"),
]


def _accepted(path, value) -> bool:
    """The values of _WRONG that are right for the key at ``path``."""
    key = path[-1]
    return ((key in ("description", "name", "label", "spec") and value == "high")
            or (key in ("eval_episodes", "bootstrap_reps", "bootstrap_seed", "steps", "max_cycles") and value == 5)
            or (key == "confidence" and value == 0.5) or (key == "seeds" and value == [1])
            or (key == "snapshot_steps" and value == [1]) or (key == "hyperparameters" and value == {"a": 1}))


@pytest.mark.parametrize("path", _KEYS, ids=".".join)
def test_every_suite_key_is_type_checked_naming_file_and_key(path):
    from swarm_marl.benchmark.suites import suite_from_mapping

    for value in _WRONG:
        if _accepted(path, value):
            suite_from_mapping(_suite_with(path, value), "/x/s.toml")
            continue
        with pytest.raises(ValueError) as caught:
            suite_from_mapping(_suite_with(path, value), "/x/s.toml")
        message = str(caught.value)
        assert "/x/s.toml" in message, message
        assert path[-1] in message or (path[-1] == "name" and "suite name" in message), message


def test_a_confidence_string_names_the_key_not_a_comparison(tmp_path):
    from swarm_marl.benchmark.suites import load_suite

    path = tmp_path / "s.toml"
    path.write_text('name = "t"\nseeds = [0]\nconfidence = "high"\n'
                    '[[algorithms]]\nlabel = "fixed"\nspec = "fixed_gains"\nsteps = 0\n')
    with pytest.raises(ValueError, match=rf"{path}.*confidence='high' is invalid: expected a number in \(0, 1\)"):
        load_suite(str(path))
