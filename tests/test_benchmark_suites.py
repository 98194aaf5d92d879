"""Suite definitions: strict keys, files, overrides, frozen values, the seed rule, built-ins."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from swarm_marl import seeding
from swarm_marl.benchmark.suites import (
    BUILTIN_SUITES,
    apply_overrides,
    builtin_suite,
    freeze,
    load_suite,
    parse_assignment,
    suite_from_mapping,
    thaw,
)

TOML = """
name = "tiny"
seeds = [0, 1]
eval_episodes = 2
snapshot_steps = [0, 10]

[env]
n_robots = 9
max_cycles = 20

[[algorithms]]
label = "const"
spec = "constant"
episodes = 3
env = { preset = "trpo" }
hyperparameters = { setting = "decentralised", action = [0.1, 0.2, 0.3] }

[[scenarios]]
name = "nominal"

[[scenarios]]
name = "noisy"
env = { sensing_noise = 0.1 }
"""


def _mapping(**changes: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "tiny",
        "seeds": [0],
        "env": {"n_robots": 9, "max_cycles": 20},
        "algorithms": [{"label": "const", "spec": "constant", "steps": 40}],
    }
    data.update(changes)
    return data


def test_a_toml_suite_loads_with_its_options_in_order(tmp_path: Path) -> None:
    file = tmp_path / "tiny.toml"
    file.write_text(TOML)
    suite = load_suite(str(file))
    entry = suite.algorithm("const")
    train = suite.train_options(entry, suite.train[0])
    assert train == {"n_robots": 9, "max_cycles": 20, "preset": "trpo"}
    assert entry.budget(train) == 60
    assert suite.eval_options(entry, suite.train[0], suite.scenarios[1])["sensing_noise"] == 0.1
    assert thaw(entry.hyperparameters) == {"setting": "decentralised", "action": [0.1, 0.2, 0.3]}
    assert suite.eval_seeds == (1_000_000, 1_000_001)
    assert suite_from_mapping(suite.to_mapping()) == suite


def test_a_yaml_suite_loads_the_same(tmp_path: Path) -> None:
    yaml = pytest.importorskip("yaml", reason="pyyaml is not installed (YAML suites are optional)")
    import tomllib

    file = tmp_path / "tiny.yaml"
    file.write_text(yaml.safe_dump(tomllib.loads(TOML)))
    toml_file = tmp_path / "tiny.toml"
    toml_file.write_text(TOML)
    assert load_suite(str(file)) == load_suite(str(toml_file))


@pytest.mark.parametrize(
    "data, message",
    [
        (_mapping(evaluation_episodes=3), r"unknown key\(s\) \['evaluation_episodes'\]"),
        (
            _mapping(algorithms=[{"label": "c", "spec": "constant", "steps": 1, "budget": 3}]),
            r"unknown key\(s\) \['budget'\]",
        ),
        (_mapping(scenarios=[{"name": "s", "environment": {}}]), r"unknown key\(s\) \['environment'\]"),
        (_mapping(env={"n_robot": 9}), r"unknown env option\(s\) \['n_robot'\]"),
        (
            _mapping(algorithms=[{"label": "c", "spec": "constant", "steps": 1, "episodes": 2}]),
            "exactly one of episodes and steps",
        ),
        (_mapping(algorithms=[{"label": "c", "spec": "constant"}]), "exactly one of episodes and steps"),
        (_mapping(env={"n_robots": 1}), "n_robots=1 is invalid"),
        (_mapping(seeds=[0, 0]), "duplicates"),
        (_mapping(seeds=[]), "non-empty list"),
        (_mapping(eval_seed_base=5), "overlap the training seeds"),
        (_mapping(name="a/b"), "is invalid"),
        (_mapping(algorithms=[{"label": "c", "spec": "constant", "steps": 1}] * 2), "duplicate algorithm label"),
    ],
)
def test_invalid_suites_fail_loudly(data: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        suite_from_mapping(data)


def test_suites_are_frozen_and_hashable() -> None:
    suite = suite_from_mapping(_mapping())
    with pytest.raises(dataclasses.FrozenInstanceError):
        suite.seeds = (1,)  # type: ignore[misc]
    assert hash(suite) == hash(suite_from_mapping(_mapping()))
    nested = freeze({"a": [1, {"b": 2}], "c": {"d": [3]}})
    assert thaw(nested) == {"a": [1, {"b": 2}], "c": {"d": [3]}}


def test_overrides_edit_nested_keys_and_list_entries_by_label() -> None:
    data = _mapping(scenarios=[{"name": "nominal"}, {"name": "noisy", "env": {"heading_noise": 0.1}}])
    edited = apply_overrides(
        data,
        [
            parse_assignment("eval_episodes=3"),
            parse_assignment("env.max_cycles=50"),
            parse_assignment("algorithms.const.steps=7"),
            parse_assignment("scenarios.noisy.env.heading_noise=0.2"),
            parse_assignment("description=two words"),
        ],
    )
    suite = suite_from_mapping(edited)
    assert suite.eval_episodes == 3 and thaw(suite.env)["max_cycles"] == 50
    assert suite.algorithm("const").steps == 7
    assert thaw(suite.scenarios[1].env) == {"heading_noise": 0.2}
    assert suite.description == "two words"
    assert data["env"]["max_cycles"] == 20  # the original is untouched
    with pytest.raises(ValueError, match="no entry 'nope'"):
        apply_overrides(data, [("algorithms.nope.steps", 1)])
    with pytest.raises(ValueError, match="expected KEY=VALUE"):
        parse_assignment("eval_episodes")


def test_evaluation_seeds_must_avoid_every_seed_a_training_run_may_derive() -> None:
    seeding.check_seeds_disjoint([0, 1], seeding.evaluation_seeds(seeding.DERIVED_SEED_SPAN + 1, 5))
    with pytest.raises(ValueError, match="overlap"):
        seeding.check_seeds_disjoint([0, 1], seeding.evaluation_seeds(seeding.DERIVED_SEED_SPAN, 5))
    with pytest.raises(ValueError, match="2\\*\\*31"):
        seeding.check_seeds_disjoint([0], seeding.evaluation_seeds(2**31 - 1, 2))


@pytest.mark.parametrize("name", sorted(BUILTIN_SUITES))
def test_builtin_suites_are_valid(name: str) -> None:
    suite = builtin_suite(name)
    assert suite.name == name and suite.algorithms and len(suite.seeds) >= 2
    if name in ("paper", "generalisation"):
        assert len(suite.seeds) >= 5


def test_the_paper_suite_has_the_papers_budgets() -> None:
    suite = builtin_suite("paper")
    steps = {e.label: e.budget(suite.train_options(e, suite.train[0])) for e in suite.algorithms}
    assert thaw(suite.env)["n_robots"] == 100
    assert steps["ddpg"] == 100 * 1000 and steps["trpo"] == 270 * 1000
    assert steps["td3_shared"] == steps["ddpg"] and steps["ppo_shared"] == steps["trpo"]


def test_the_generalisation_suite_evaluates_centralised_policies_only_at_their_image_size() -> None:
    from swarm_marl.benchmark.runs import plan_runs

    plan = plan_runs(builtin_suite("generalisation"))
    assert len(plan) == 5 * 2 * 7
    for spec in plan:
        evaluated = {s.name for s in spec.scenarios if s.skip_reason is None}
        if spec.setting == "decentralised":
            assert evaluated == {"n25", "n100", "n400", "sensing_noise", "heading_noise"}
        else:
            assert evaluated == {spec.train, "sensing_noise", "heading_noise"}, spec.run_id
    assert {spec.setting for spec in plan if spec.label in ("ddpg", "trpo")} == {"centralised"}


def test_the_v1_suites_are_the_paper_and_generalisation_suites_on_task_v1() -> None:
    from swarm_marl.benchmark.runs import plan_runs

    paper, paper_v1 = builtin_suite("paper"), builtin_suite("paper_v1")
    assert thaw(paper_v1.env)["task"] == "v1" and thaw(paper_v1.env)["n_robots"] == 100
    assert len(paper_v1.seeds) == 5 and paper_v1.eval_episodes == paper.eval_episodes == 10
    plan = plan_runs(paper_v1)
    assert all(thaw(spec.train_options)["task"] == "v1" and thaw(spec.train_options)["preset"] == "v1" for spec in plan)
    steps = {e.label: e.budget(paper_v1.train_options(e, paper_v1.train[0])) for e in paper_v1.algorithms}
    assert steps == {"ddpg": 100_000, "trpo": 270_000, "td3_shared": 100_000, "ppo_shared": 270_000, "fixed_gains": 0,
                     "static_search": 600_000, "random": 0, "ddpg_gamma0995": 100_000}
    entries = {e.label: e for e in paper_v1.algorithms}
    assert thaw(entries["ddpg_gamma0995"].hyperparameters) == {"gamma": 0.995}
    assert thaw(entries["fixed_gains"].hyperparameters)["model_level"] is False
    for label in ("ddpg", "trpo", "td3_shared", "ppo_shared"):  # the paper's hyperparameters, unchanged
        assert thaw(entries[label].hyperparameters) == thaw({e.label: e for e in paper.algorithms}[label].hyperparameters)
    # DDPG and TD3 as their seed-batched implementations (one group per row); the v0 suites keep SB3's
    assert {label: entries[label].spec for label in ("ddpg", "td3_shared", "ddpg_gamma0995")} == {
        "ddpg": "swarm_marl.algorithms.ddpg_batched:BatchedDDPG",
        "td3_shared": "swarm_marl.algorithms.td3_shared_batched:BatchedSharedTD3",
        "ddpg_gamma0995": "swarm_marl.algorithms.ddpg_batched:BatchedDDPG",
    }
    assert {e.label: e.spec for e in paper.algorithms}["ddpg"] == "ddpg"
    assert {e.label: e.spec for e in builtin_suite("generalisation").algorithms}["td3_shared"] == "td3_shared"
    # generalisation_v1 reuses paper_v1's N = 100 training: the same training keys, without the gamma row
    general = plan_runs(builtin_suite("generalisation_v1"))
    assert len(general) == 5 * 2 * 6 and builtin_suite("generalisation_v1").reuse_training_from == ("paper_v1",)
    reusable = {spec.training_key for spec in plan if spec.label not in ("random", "ddpg_gamma0995")}
    assert {spec.training_key for spec in general if spec.train == "n100"} == reusable


@pytest.mark.parametrize("name", sorted(BUILTIN_SUITES))
def test_a_builtin_suite_is_its_package_file_and_a_copy_gives_the_same_suite(tmp_path: Path, name: str) -> None:
    import shutil
    import tomllib

    from swarm_marl.benchmark.runs import plan_runs
    from swarm_marl.benchmark.suites import builtin_suite_file

    file = builtin_suite_file(name)
    with open(file, "rb") as handle:
        assert BUILTIN_SUITES[name] == tomllib.load(handle)
    copy = shutil.copy(file, tmp_path / f"{name}.toml")
    suite, copied = builtin_suite(name), load_suite(str(copy))
    assert copied == suite and load_suite(name) == suite
    assert [(s.run_id, s.fingerprint) for s in plan_runs(copied)] == [(s.run_id, s.fingerprint) for s in plan_runs(suite)]


def test_the_builtin_suite_files_are_package_data() -> None:
    import tomllib

    from swarm_marl.benchmark.suites import BUILTIN_SUITE_DIR

    package = Path(__file__).resolve().parents[1] / "swarm_marl"
    with open(package.parent / "pyproject.toml", "rb") as handle:
        patterns = tomllib.load(handle)["tool"]["setuptools"]["package-data"]["swarm_marl"]
    files = sorted(BUILTIN_SUITE_DIR.glob("*.toml"))
    assert [f.stem for f in files] == sorted(BUILTIN_SUITES)
    shipped = {path.resolve() for pattern in patterns for path in package.glob(pattern)}  # setuptools globs them
    assert set(files) <= shipped, sorted(set(files) - shipped)
    with pytest.raises(ValueError, match="unknown built-in suite '../paper'"):
        builtin_suite("../paper")


def test_the_generalisation_suite_trains_at_n100_exactly_as_the_paper_suite() -> None:
    from swarm_marl.benchmark.runs import plan_runs

    paper = {spec.training_key for spec in plan_runs(builtin_suite("paper"))}
    n100 = [spec for spec in plan_runs(builtin_suite("generalisation")) if spec.train == "n100"]
    assert len(n100) == 5 * 7 and {spec.training_key for spec in n100} <= paper
