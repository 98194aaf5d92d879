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


# ----------------------------------------------------------------------------- code named by a suite file
def _evil_suite(tmp_path, spec: str):
    marker = tmp_path / "imported"
    (tmp_path / "evil.py").write_text(f"open({str(marker)!r}, 'w').close()\nclass Evil:\n    pass\n")
    suite = tmp_path / "s.toml"
    suite.write_text(f'name = "t"\nseeds = [0]\n[[algorithms]]\nlabel = "evil"\nspec = "{spec}"\nsteps = 0\n')
    return suite, marker


@pytest.mark.parametrize("dry_run", [True, False], ids=["dry-run", "bench"])
def test_a_suite_file_naming_a_file_is_not_imported_without_trust_code(tmp_path, capsys, dry_run):
    from swarm_marl.benchmark.cli import main

    suite, marker = _evil_suite(tmp_path, f"{tmp_path / 'evil.py'}:Evil")
    flags = ["--dry-run"] if dry_run else []
    assert main(["bench", str(suite), "--results", str(tmp_path / "r"), "--quiet", *flags]) == 2
    error = capsys.readouterr().err
    assert not marker.exists()
    assert str(suite) in error and "'evil'" in error and "evil.py:Evil" in error and "--trust-code" in error
    assert not (tmp_path / "r").exists()


def test_trust_code_lets_bench_import_what_the_suite_names(tmp_path):
    from swarm_marl.benchmark.cli import main

    suite, marker = _evil_suite(tmp_path, f"{tmp_path / 'evil.py'}:Evil")
    # Imported, then refused as no algorithm: the flag is what let the import happen.
    assert main(["bench", str(suite), "--results", str(tmp_path / "r"), "--dry-run", "--trust-code"]) == 2
    assert marker.exists()


def test_a_suite_file_naming_an_unregistered_module_needs_trust_code(tmp_path, monkeypatch):
    from swarm_marl.algorithms import UntrustedCodeError
    from swarm_marl.benchmark.suites import load_suite

    suite, marker = _evil_suite(tmp_path, "evil:Evil")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(UntrustedCodeError, match="evil:Evil.*--trust-code"):
        load_suite(str(suite))
    assert not marker.exists()
    assert load_suite(str(suite), trust_code=True).algorithms[0].spec == "evil:Evil"  # load_suite imports nothing


def test_registered_and_bundled_specs_need_no_trust(tmp_path):
    from swarm_marl.benchmark.suites import BUILTIN_SUITES, load_suite

    for name in BUILTIN_SUITES:
        load_suite(name)
    suite = tmp_path / "s.toml"
    suite.write_text('name = "t"\nseeds = [0]\n[[algorithms]]\nlabel = "a"\nspec = "fixed_gains"\nsteps = 0\n'
                     '[[algorithms]]\nlabel = "b"\nspec = "swarm_marl.algorithms.ddpg_batched:BatchedDDPG"\nsteps = 0\n')
    load_suite(str(suite))


def test_bench_has_the_trust_code_flag_its_message_names():
    from swarm_marl.algorithms.policy_io import load_policy  # noqa: F401 - where the message is written
    from swarm_marl.benchmark.cli import build_parser

    args = build_parser().parse_args(["bench", "quick", "--trust-code"])
    assert args.trust_code is True


# ----------------------------------------------------------------------------- what a learner cannot take
def _one_algorithm_suite(spec: str, seeds, n_robots: int = 16, **extra):
    from swarm_marl.benchmark.suites import suite_from_mapping

    return suite_from_mapping({"name": "t", "seeds": list(seeds), "env": {"n_robots": n_robots, "max_cycles": 5},
                               **extra,
                               "algorithms": [{"label": "a", "spec": spec, "steps": 10}]})


@pytest.mark.parametrize("spec", ["ddpg", "trpo", "ppo_shared", "td3_shared"])
def test_sb3_learners_refuse_seeds_beyond_2_32_when_planned(spec):
    from swarm_marl.benchmark.plan import plan_runs

    assert len(plan_runs(_one_algorithm_suite(spec, [2**32 - 1]))) == 1
    with pytest.raises(ValueError, match=rf"algorithm 'a' \({spec}\) takes training seeds up to 2\*\*32 - 1, got seed {2**32}"):
        plan_runs(_one_algorithm_suite(spec, [0, 2**32]))


def test_the_reference_algorithms_keep_taking_any_seed():
    from swarm_marl.benchmark.plan import plan_runs

    assert len(plan_runs(_one_algorithm_suite("fixed_gains", [2**33]))) == 1


@pytest.mark.parametrize("spec", ["ddpg_batched", "ddpg", "trpo"])
def test_learners_with_the_papers_cnn_refuse_fewer_than_10_robots_when_planned(spec):
    from swarm_marl.benchmark.plan import plan_runs

    assert len(plan_runs(_one_algorithm_suite(spec, [0], n_robots=10))) == 1
    with pytest.raises(ValueError, match=rf"algorithm 'a' \({spec}\).*train 'default'.*n_robots=9.*at least 10"):
        plan_runs(_one_algorithm_suite(spec, [0], n_robots=9))


def test_bench_dry_run_refuses_a_seed_the_learner_cannot_take(tmp_path, capsys):
    from swarm_marl.benchmark.cli import main

    assert main(["bench", "quick", "--results", str(tmp_path), "--dry-run", "--seeds", str(2**32)]) == 2
    assert "2**32 - 1" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


# ----------------------------------------------------------------------------- action shapes
@pytest.mark.parametrize("flavour", ["sb3", "robots"])
@pytest.mark.parametrize("wrong", ["flat", "transposed", "per_swarm_rows"])
def test_the_sb3_vector_envs_refuse_a_wrong_shaped_action_with_the_expected_shape(flavour, wrong):
    from swarm_marl.engine import BatchedSwarms
    from swarm_marl.vector import AESFlockRobotVecEnv, AESFlockSB3VecEnv

    env = AESFlockSB3VecEnv(2, n_robots=4) if flavour == "sb3" else AESFlockRobotVecEnv(2, n_robots=4)
    rows = env.num_envs
    env.reset()
    shape = {"flat": (rows * 3,), "transposed": (3, rows), "per_swarm_rows": (rows, 1, 3)}[wrong]
    if flavour == "robots" and wrong == "per_swarm_rows":
        shape = (2, 4, 3)  # the engine's own (B, N, 3) form: the VecEnv takes SB3's (B * N, 3)
    before = env.swarms.positions.copy() if hasattr(env.swarms, "positions") else None
    with pytest.raises(ValueError, match=rf"^actions must have shape \({rows}, 3\), got \({', '.join(map(str, shape))},?\)$"):
        env.step(np.full(shape, 0.5))
    if before is not None:
        np.testing.assert_array_equal(env.swarms.positions, before)
    env.step(np.full((rows, 3), 0.5))  # the right shape still steps
    assert isinstance(env.swarms, BatchedSwarms)


def test_the_engine_and_the_vector_envs_word_it_alike():
    from swarm_marl.engine import BatchedSwarms
    from swarm_marl.engine.validation import action_batch

    swarms = BatchedSwarms(AESFlockConfig(n_robots=4), 2)
    swarms.reset(seeds=[0, 1])
    with pytest.raises(ValueError) as engine:
        swarms.step(np.zeros(6))
    with pytest.raises(ValueError) as shared:
        action_batch(np.zeros(6), (2, 3))
    assert str(engine.value) == str(shared.value) == "actions must have shape (2, 3), got (6,)"


# ----------------------------------------------------------------------------- numpy values in the config
@pytest.mark.parametrize("name", ["failure_mode", "lattice", "integrator", "reward_mode", "image_channels",
                                  "state_format", "task", "preset"])
def test_an_array_for_a_choice_option_is_a_clear_value_error(name):
    with pytest.raises(ValueError, match=rf"^{name}=array\(.*is invalid: expected"):
        AESFlockConfig(**{name: np.array(["vanish", "freeze"])})


@pytest.mark.parametrize("scalar", [np.float16, np.float32, np.float64, float])
def test_numpy_scalars_of_any_float_width_are_accepted_alike(scalar):
    config = AESFlockConfig(n_robots=16, failure_fraction=scalar(0.25), spacing=scalar(5.0), cutoff=scalar(7.5),
                            sensing_noise=scalar(0.5), max_speed=scalar(2.0), action_bounds_override=(scalar(1.0),) * 3)
    assert config.failure_fraction == float(scalar(0.25)) and config.n_failing == 4
    # Stored as Python floats, so a config built from numpy values equals, hashes and writes to JSON
    # as the one built from the same floats.
    for name in ("failure_fraction", "spacing", "cutoff", "sensing_noise", "max_speed"):
        assert type(getattr(config, name)) is float, name
    assert config == AESFlockConfig(n_robots=16, failure_fraction=0.25, spacing=5.0, cutoff=7.5, sensing_noise=0.5,
                                    max_speed=2.0, action_bounds_override=(1.0, 1.0, 1.0))


@pytest.mark.parametrize("value", [np.bool_(True), np.array(0.3), np.complex128(0.3)])
def test_numpy_values_that_are_not_real_scalars_are_refused(value):
    with pytest.raises(ValueError, match=r"^failure_fraction="):
        AESFlockConfig(failure_fraction=value)


def test_numpy_integers_are_accepted_and_stored_as_python_ints():
    config = AESFlockConfig(n_robots=np.int32(16), max_cycles=np.uint16(50), failure_step=np.int64(3))
    assert (config.n_robots, config.max_cycles, config.failure_step) == (16, 50, 3)
    assert all(type(getattr(config, name)) is int for name in ("n_robots", "max_cycles", "failure_step"))


# ----------------------------------------------------------------------------- failure metrics
def _fixed_gains_policy():
    from swarm_marl.algorithms.references import FixedGains

    return FixedGains(setting="centralised", model_level=False, record_episodes=False).train(
        lambda: __import__("swarm_marl").AESFlockCentralisedEnv(n_robots=16, task="v1"), 0, seed=0)


@pytest.mark.parametrize("options, reset", [
    ({"failure_fraction": 0.01}, None),  # round(0.01 x 16) = 0 robots drawn
    ({"failure_fraction": 0.25, "failure_step": 50}, None),  # after the episode's last step
    ({}, {"failures": {}}),  # an empty schedule handed in
])
def test_failure_metrics_are_zero_not_missing_when_no_robot_fails(options, reset):
    from swarm_marl.rollout import EPISODE_METRICS, FAILURE_METRICS, run_episode

    result = run_episode(_fixed_gains_policy(), {"n_robots": 16, "task": "v1", "max_cycles": 20, **options}, seed=3,
                         reset_options=reset)
    assert set(result.metrics) == set(EPISODE_METRICS) | set(FAILURE_METRICS)
    assert result.metrics["n_failed"] == 0.0 and result.metrics["recovery_time"] == 0.0


def test_a_failure_on_the_last_step_never_recovers():
    from swarm_marl.rollout import run_episode

    result = run_episode(_fixed_gains_policy(), {"n_robots": 16, "task": "v1", "max_cycles": 20}, seed=3,
                         reset_options={"failures": {0: 20}})
    assert result.metrics["n_failed"] == 1.0 and result.metrics["recovery_time"] == -1.0


def test_without_failures_configured_the_metrics_stay_those_of_the_committed_results():
    from swarm_marl.rollout import EPISODE_METRICS, run_episode

    result = run_episode(_fixed_gains_policy(), {"n_robots": 16, "task": "v1", "max_cycles": 20}, seed=3)
    assert tuple(result.metrics) == EPISODE_METRICS
