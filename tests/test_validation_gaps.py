"""Inputs an adversarial user tried that once slipped past validation (issue 24, "Validation gaps"):
each is refused up front, with the option, key or file named, or accepted alike where it should be."""

from __future__ import annotations

import dataclasses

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
