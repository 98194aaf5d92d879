"""Suite definitions: strict keys, files, overrides, frozen values, the seed rule, built-ins."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from swarm_marl import seeding
from swarm_marl.benchmark.suites import (
    BUILTIN_SUITES,
    AlgorithmEntry,
    FrozenMap,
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
    assert entry.hyperparameters == {"setting": "decentralised", "action": [0.1, 0.2, 0.3]}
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
    assert isinstance(nested, FrozenMap) and thaw(nested) == {"a": [1, {"b": 2}], "c": {"d": [3]}}


def test_option_maps_are_read_only_copies_on_read_and_equal_by_content() -> None:
    import json
    import pickle

    options = FrozenMap({"b": (1, {"z": 2, "y": [3]}), "a": 0.5})
    assert list(options) == ["a", "b"]  # sorted, as the JSON files list them
    assert options["b"] == [1, {"y": [3], "z": 2}]  # what a TOML file writes: lists and tables
    with pytest.raises(TypeError):
        options["a"] = 1.0  # type: ignore[index]
    read = options["b"]
    read.append(4)
    read[1]["y"].append(5)
    assert options["b"] == [1, {"y": [3], "z": 2}]  # a consumer's edit never reaches the map
    as_dict = dict(options)
    as_dict["b"].append(6)
    assert options["b"] == [1, {"y": [3], "z": 2}]
    assert json.dumps(dict(options)) == '{"a": 0.5, "b": [1, {"y": [3], "z": 2}]}'
    same = FrozenMap({"a": 0.5, "b": [1, {"y": (3,), "z": 2}]})
    assert same == options and hash(same) == hash(options) and options == {"a": 0.5, "b": [1, {"z": 2, "y": [3]}]}
    assert options != FrozenMap({"a": 0.5, "b": [1, {"y": [3], "z": 3}]})
    restored = pickle.loads(pickle.dumps(options))
    assert type(restored) is FrozenMap and restored == options and hash(restored) == hash(options)
    assert options | {"a": 1, "c": 2} == {"a": 1, "b": [1, {"y": [3], "z": 2}], "c": 2} and options["a"] == 0.5


def test_entries_built_by_hand_hold_the_same_types_as_entries_read_from_a_file() -> None:
    entry = AlgorithmEntry("const", "constant", hyperparameters={"action": [0.1]}, steps=0, env={"preset": "trpo"})
    assert isinstance(entry.hyperparameters, FrozenMap) and isinstance(entry.env, FrozenMap)
    read = suite_from_mapping(
        _mapping(algorithms=[{"label": "const", "spec": "constant", "steps": 0, "env": {"preset": "trpo"},
                              "hyperparameters": {"action": [0.1]}}])
    ).algorithms[0]
    assert entry == read and hash(entry) == hash(read)



def test_a_run_spec_is_frozen_typed_and_travels_by_pickle(tmp_path: Path) -> None:
    import pickle
    import typing

    from swarm_marl.benchmark.plan import RunSpec, ScenarioPlan, plan_runs

    file = tmp_path / "tiny.toml"
    file.write_text(TOML)
    plan = plan_runs(load_suite(str(file)))
    hints = typing.get_type_hints(RunSpec)
    assert hints["hyperparameters"] is FrozenMap and hints["train_options"] is FrozenMap
    assert typing.get_type_hints(ScenarioPlan)["options"] is FrozenMap
    for spec in plan:  # what the plan holds is what the annotations say, read directly
        assert isinstance(spec.hyperparameters, FrozenMap) and isinstance(spec.train_options, FrozenMap)
        assert all(isinstance(scenario.options, FrozenMap) for scenario in spec.scenarios)
    spec = plan[0]
    assert spec.train_options == {"max_cycles": 20, "n_robots": 9, "preset": "trpo"}
    assert spec.scenarios[1].options == {"max_cycles": 20, "n_robots": 9, "preset": "trpo", "sensing_noise": 0.1}
    assert spec.hyperparameters["action"] == [0.1, 0.2, 0.3]
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.seed = 5  # type: ignore[misc]
    with pytest.raises(TypeError):
        spec.train_options["n_robots"] = 16  # type: ignore[index]
    spec.hyperparameters["action"].append(0.4)  # a copy: the spec, and so its fingerprint, stay as planned
    assert dataclasses.replace(spec).describe()["hyperparameters"] == {"action": [0.1, 0.2, 0.3], "setting": "decentralised"}
    # The fingerprints the thaw-based plan of the same suite gave: committed run folders stay finished.
    assert [(s.run_id, s.fingerprint, s.training_key) for s in plan] == [
        ("const/default/seed_0", "ed3470fe9565dc3e", "95c0a45e7003d13f"),
        ("const/default/seed_1", "1c569a5da2dcf713", "953cf4c7bc31a56d"),
    ]
    restored = pickle.loads(pickle.dumps(plan))  # as it travels to a pool worker
    assert restored == plan and [hash(s) for s in restored] == [hash(s) for s in plan]
    assert [s.fingerprint for s in restored] == [s.fingerprint for s in plan]
    assert plan_runs(load_suite(str(file))) == plan and len(set(plan)) == len(plan)
    by_hand = dataclasses.replace(spec, hyperparameters=dict(spec.hyperparameters), train_options=spec.train_options)
    assert isinstance(by_hand.hyperparameters, FrozenMap) and by_hand == spec and hash(by_hand) == hash(spec)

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
    assert suite.eval_episodes == 3 and suite.env["max_cycles"] == 50
    assert suite.algorithm("const").steps == 7
    assert suite.scenarios[1].env == {"heading_noise": 0.2}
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
    assert suite.env["n_robots"] == 100
    assert steps["ddpg"] == 100 * 1000 and steps["trpo"] == 270 * 1000
    assert steps["td3_shared"] == steps["ddpg"] and steps["ppo_shared"] == steps["trpo"]


def test_the_generalisation_suite_evaluates_centralised_policies_only_at_their_image_size() -> None:
    from swarm_marl.benchmark.plan import plan_runs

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
    from swarm_marl.benchmark.plan import plan_runs

    paper, paper_v1 = builtin_suite("paper"), builtin_suite("paper_v1")
    assert paper_v1.env["task"] == "v1" and paper_v1.env["n_robots"] == 100
    assert len(paper_v1.seeds) == 5 and paper_v1.eval_episodes == paper.eval_episodes == 10
    plan = plan_runs(paper_v1)
    assert all(spec.train_options["task"] == "v1" and spec.train_options["preset"] == "v1" for spec in plan)
    steps = {e.label: e.budget(paper_v1.train_options(e, paper_v1.train[0])) for e in paper_v1.algorithms}
    assert steps == {"ddpg": 100_000, "trpo": 270_000, "td3_shared": 100_000, "ppo_shared": 270_000, "fixed_gains": 0,
                     "static_search": 600_000, "random": 0, "ddpg_gamma0995": 100_000}
    entries = {e.label: e for e in paper_v1.algorithms}
    assert entries["ddpg_gamma0995"].hyperparameters == {"gamma": 0.995}
    assert entries["fixed_gains"].hyperparameters["model_level"] is False
    for label in ("ddpg", "trpo", "td3_shared", "ppo_shared"):  # the paper's hyperparameters, unchanged
        assert entries[label].hyperparameters == {e.label: e for e in paper.algorithms}[label].hyperparameters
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

    from swarm_marl.benchmark.plan import plan_runs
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
    from swarm_marl.benchmark.plan import plan_runs

    paper = {spec.training_key for spec in plan_runs(builtin_suite("paper"))}
    n100 = [spec for spec in plan_runs(builtin_suite("generalisation")) if spec.train == "n100"]
    assert len(n100) == 5 * 7 and {spec.training_key for spec in n100} <= paper
