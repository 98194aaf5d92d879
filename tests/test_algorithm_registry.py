"""The algorithm registry and the saved-policy convention (swarm_marl.algorithms).

Discovery by entry point and by "module:Name" / "file.py:Name", the errors for bad specs, and a
save -> load round trip through policy.json in a fresh Python process. This module doubles as the
"test-local algorithm module": ``TinyAlgorithm`` below is found as ``test_algorithm_registry:TinyAlgorithm``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm_marl.algorithms import (
    FORMAT_VERSION,
    METADATA_FILE,
    Algorithm,
    Policy,
    UnknownAlgorithmError,
    UntrustedCodeError,
    algorithm_spec,
    env_options_of,
    get_algorithm,
    is_trusted_spec,
    list_algorithms,
    load_policy,
    load_torch_state,
    policy_env_options,
    read_policy_metadata,
    references,
    save_policy_metadata,
    save_torch_state,
)
from swarm_marl.config import AESFlockConfig
from swarm_marl.rollout import make_env, run_episode

REPO = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
SMALL = {"n_robots": 9, "max_cycles": 12}
BUNDLED = ("constant", "fixed_gains", "random", "static_search")


def factory(setting: str, **options):
    return lambda: make_env(setting, {**SMALL, **options})


class TinyPolicy:
    """Acts with one level on every component; saves it as JSON beside policy.json."""

    def __init__(self, level: float, setting: str, env_options: dict) -> None:
        self.level, self.setting, self.env_options = level, setting, env_options

    def act(self, observations: np.ndarray) -> np.ndarray:
        return np.full((len(observations), 3), self.level, dtype=np.float32)

    def save(self, path) -> None:
        save_policy_metadata(path, algorithm=TinyAlgorithm, setting=self.setting, env_options=self.env_options,
                             hyperparameters={"setting": self.setting, "level": self.level})
        (Path(path) / "level.json").write_text(json.dumps(self.level))


class TinyAlgorithm:
    """A plug-in written against the protocol only: no swarm_marl base class."""

    name = "tiny"

    def __init__(self, setting: str = "centralised", level: float = 0.25) -> None:
        self.setting, self.level = setting, level

    def train(self, env_factory, total_steps, seed, callback=None):
        env = env_factory()
        options = env_options_of(env)
        env.close()
        return TinyPolicy(self.level, self.setting, options)

    def load_policy(self, path):
        metadata = read_policy_metadata(path)
        return TinyPolicy(json.loads((Path(path) / "level.json").read_text()), metadata.setting, metadata.env_options)


class WrongSetting(TinyAlgorithm):
    def __init__(self) -> None:
        super().__init__(setting="both")


# --------------------------------------------------------------------------------- discovery
def test_list_algorithms_names_the_bundled_references_sorted() -> None:
    names = list_algorithms()
    assert set(BUNDLED) <= set(names)
    assert names == sorted(names)


@pytest.mark.parametrize("setting", ["centralised", "decentralised"])
def test_entry_point_name_builds_the_bundled_reference_and_it_runs(setting: str) -> None:
    algorithm = get_algorithm("constant", setting=setting, action=(0.2, 0.4, 0.6), record_episodes=False)
    assert type(algorithm) is references.ConstantAction
    assert isinstance(algorithm, Algorithm) and algorithm.name == "constant" and algorithm.setting == setting
    policy = algorithm.train(factory(setting), total_steps=0, seed=0)
    observations = np.zeros((4, 3, 3, 3)) if setting == "centralised" else np.zeros((4, 50))
    assert np.array_equal(policy.act(observations), np.tile(np.float32([0.2, 0.4, 0.6]), (4, 1)))
    assert run_episode(policy, SMALL, seed=1).metrics["length"] == SMALL["max_cycles"]


def test_entry_point_spec_of_a_bundled_class_is_its_name() -> None:
    for name in BUNDLED:
        assert algorithm_spec(get_algorithm(name)) == name


def test_module_spec_finds_a_test_local_algorithm_and_it_trains() -> None:
    spec = f"{__name__}:TinyAlgorithm"
    algorithm = get_algorithm(spec, setting="decentralised", level=0.75)
    assert type(algorithm) is TinyAlgorithm and algorithm.setting == "decentralised"
    policy = algorithm.train(factory("decentralised"), total_steps=10, seed=0)
    result = run_episode(policy, SMALL, seed=0)
    assert result.metrics["length"] == SMALL["max_cycles"]
    assert algorithm_spec(algorithm) == spec  # what its saved policies will name


def test_file_spec_imports_the_third_party_example_once() -> None:
    file = REPO / "examples" / "third_party_algorithm.py"
    first = get_algorithm(f"{file}:HillClimb", setting="decentralised", noise=0.1)
    second = get_algorithm(f"{file}:HillClimb")
    assert type(first) is type(second) and first.name == "hill_climb"
    assert (first.setting, first.noise) == ("decentralised", 0.1)
    # A policy it saves must name the file again, not the private module it was imported under.
    assert algorithm_spec(first) == f"{file}:HillClimb"


def test_unknown_name_raises_and_lists_the_registered_ones() -> None:
    with pytest.raises(UnknownAlgorithmError) as error:
        get_algorithm("no_such_algorithm")
    message = str(error.value)
    assert "no_such_algorithm" in message and "module:Name" in message
    for name in BUNDLED:
        assert repr(name) in message


@pytest.mark.parametrize(
    "spec, match",
    [
        ("no_such_package_xyz.mod:Thing", "cannot be imported"),
        ("swarm_marl.algorithms.references:NoSuchClass", "has no attribute"),
        (":Thing", "malformed"),
        ("/no/such/file.py:Thing", "does not exist"),
    ],
)
def test_bad_module_specs_raise_clear_errors(spec: str, match: str) -> None:
    with pytest.raises(UnknownAlgorithmError, match=match):
        get_algorithm(spec)


@pytest.mark.parametrize("spec", ["os:system", "collections:OrderedDict", "swarm_marl.algorithms.references:training_seeds"])
def test_objects_that_are_not_algorithm_classes_are_refused_before_being_called(spec: str) -> None:
    with pytest.raises(TypeError, match="algorithm"):
        get_algorithm(spec, command="echo should-not-run")


def test_instances_that_break_the_protocol_are_refused() -> None:
    with pytest.raises(TypeError, match="setting='both'"):
        get_algorithm(f"{__name__}:WrongSetting")


def test_unknown_hyperparameters_raise_listing_the_accepted_ones() -> None:
    with pytest.raises(TypeError, match=r"\['acton'\].*'action'"):
        get_algorithm("constant", acton=(0.1, 0.1, 0.1))


# ------------------------------------------------------------------------- policy.json format
def test_policy_json_holds_exactly_the_documented_keys(tmp_path: Path) -> None:
    policy = get_algorithm("static_search", n_seeds=1, grid_points=1).train(factory("centralised"), 12, seed=3)
    policy.save(tmp_path)
    data = json.loads((tmp_path / METADATA_FILE).read_text())
    assert set(data) == {"format_version", "algorithm", "setting", "env_options", "hyperparameters", "swarm_marl_version"}
    assert data["format_version"] == FORMAT_VERSION and data["algorithm"] == "static_search"
    assert data["setting"] == "centralised"
    assert AESFlockConfig.from_kwargs(**data["env_options"]) == AESFlockConfig(**SMALL)
    assert get_algorithm(data["algorithm"], **data["hyperparameters"]) == references.StaticGainSearch(n_seeds=1, grid_points=1)


def test_read_policy_metadata_rejects_what_it_cannot_read(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="not a saved policy"):
        read_policy_metadata(tmp_path)
    file = save_policy_metadata(tmp_path, algorithm="constant", setting="centralised", env_options={}, hyperparameters={})
    good = json.loads(file.read_text())
    for change, match in [({"format_version": FORMAT_VERSION + 1}, "newer swarm_marl"), ({"setting": "both"}, "setting")]:
        file.write_text(json.dumps({**good, **change}))
        with pytest.raises(ValueError, match=match):
            read_policy_metadata(tmp_path)
    file.write_text(json.dumps({k: v for k, v in good.items() if k != "env_options"}))
    with pytest.raises(ValueError, match="env_options"):
        read_policy_metadata(tmp_path)


def test_policy_env_options_merges_the_overrides_of_model_level_policies() -> None:
    fixed = get_algorithm("fixed_gains", record_episodes=False).train(factory("centralised"), 0, 0)
    merged = policy_env_options(fixed, {"preset": "trpo", "action_bounds_override": None})
    assert merged == {"preset": "trpo", "action_bounds_override": (1.0, 0.816, 0.181)}
    assert policy_env_options(TinyPolicy(0.5, "centralised", {}), {"preset": "trpo"}) == {"preset": "trpo"}


def test_torch_state_round_trips_and_refuses_pickled_code(tmp_path: Path) -> None:
    import pickle

    import torch

    state = {"actor": {"weight": torch.arange(6.0).reshape(2, 3)}, "steps": 7}
    loaded = load_torch_state(save_torch_state(tmp_path / "weights.pt", state))
    assert torch.equal(loaded["actor"]["weight"], state["actor"]["weight"]) and loaded["steps"] == 7
    torch.save({"payload": TinyPolicy(0.5, "centralised", {})}, tmp_path / "evil.pt")  # any non-tensor class
    with pytest.raises(pickle.UnpicklingError):
        load_torch_state(tmp_path / "evil.pt")


# --------------------------------------------------------------------- fresh-process round trip
FRESH_PROCESS = """
import json, sys
import numpy as np
from swarm_marl.algorithms import UntrustedCodeError, load_policy
out = {"refused": []}
for name, path in json.loads(sys.argv[1]).items():
    try:
        policy = load_policy(path)
    except UntrustedCodeError:  # code named only in policy.json: needs the caller's say-so
        out["refused"].append(name)
        policy = load_policy(path, trust_code=True)
    rows = 3
    obs = np.zeros((rows, 3, 3, 3)) if policy.setting == "centralised" else np.zeros((rows, 50))
    out[name] = {"type": type(policy).__name__, "setting": policy.setting, "actions": policy.act(obs).tolist(),
                 "env_overrides": {k: list(v) for k, v in getattr(policy, "env_overrides", {}).items()}}
out["torch_imported"] = "torch" in sys.modules or "stable_baselines3" in sys.modules
print(json.dumps(out))
"""


def test_saved_policies_reload_through_policy_json_in_a_fresh_process(tmp_path: Path) -> None:
    example = REPO / "examples" / "third_party_algorithm.py"
    trained = {
        "static_search": get_algorithm("static_search", n_seeds=1, grid_points=2).train(factory("centralised"), 200, 1),
        "fixed_gains": get_algorithm("fixed_gains", setting="decentralised", record_episodes=False).train(
            factory("decentralised"), 0, 0),
        "random": get_algorithm("random", setting="decentralised", record_episodes=False).train(factory("decentralised"), 0, 5),
        "tiny": get_algorithm(f"{__name__}:TinyAlgorithm", level=0.125).train(factory("centralised"), 0, 0),
        "hill_climb": get_algorithm(f"{example}:HillClimb", setting="decentralised").train(
            factory("decentralised"), 3 * SMALL["max_cycles"], 2),
    }
    paths, expected = {}, {}
    for name, policy in trained.items():
        paths[name] = str(tmp_path / name)
        policy.save(paths[name])
        observations = np.zeros((3, 3, 3, 3)) if policy.setting == "centralised" else np.zeros((3, 50))
        expected[name] = policy.act(observations).tolist()  # the random policy's first draw, as after loading
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    completed = subprocess.run([sys.executable, "-c", FRESH_PROCESS, json.dumps(paths)], capture_output=True, text=True, check=False,
                               cwd=tmp_path, env=environment, timeout=120)
    assert completed.returncode == 0, completed.stderr
    loaded = json.loads(completed.stdout)
    for name, policy in trained.items():
        assert loaded[name]["setting"] == policy.setting
        assert loaded[name]["type"] == type(policy).__name__
        assert loaded[name]["actions"] == expected[name], name
    assert sorted(loaded["refused"]) == ["hill_climb", "tiny"]  # the bundled ones load without trust_code
    assert loaded["fixed_gains"]["env_overrides"] == {"action_bounds_override": [1.0, 0.816, 0.181]}
    assert loaded["static_search"]["env_overrides"] == {}
    assert not loaded["torch_imported"], "loading reference policies must not import torch or SB3"
    assert read_policy_metadata(paths["hill_climb"]).algorithm == f"{example}:HillClimb"


def test_the_package_imports_without_torch_or_sb3() -> None:
    code = "import sys, swarm_marl.algorithms; print(sorted(m for m in ('torch', 'stable_baselines3', 'sb3_contrib') if m in sys.modules))"
    completed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=60)
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.strip() == "[]"


def test_the_third_party_example_runs_as_a_script_and_beats_the_constant_action() -> None:
    completed = subprocess.run([sys.executable, str(REPO / "examples" / "third_party_algorithm.py")], capture_output=True,
                               text=True, check=False, cwd=REPO, timeout=120)
    assert completed.returncode == 0, completed.stderr
    lines = {line.split(":")[0].strip(): line for line in completed.stdout.splitlines()}
    assert f"{REPO / 'examples' / 'third_party_algorithm.py'}:HillClimb" in completed.stdout
    returns = {name: float(lines[name].split("return")[1].split()[0]) for name in ("hill_climb", "constant 0.5")}
    assert returns["hill_climb"] > returns["constant 0.5"]


def test_the_example_is_importable_as_a_module_spec(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(REPO))
    algorithm = get_algorithm("examples.third_party_algorithm:HillClimb", setting="decentralised")
    assert algorithm.name == "hill_climb" and isinstance(algorithm, Algorithm)
    policy = algorithm.train(factory("decentralised"), 2 * SMALL["max_cycles"], 0)
    assert isinstance(policy, Policy)
    actions = policy.act(np.zeros((5, 50)))
    assert actions.shape == (5, 3) and actions.dtype == np.float32 and ((actions >= 0) & (actions <= 1)).all()


# --------------------------------------------------------------------- trust and env overrides
def test_load_policy_refuses_code_named_only_in_policy_json_before_importing_it(tmp_path: Path) -> None:
    marker = tmp_path / "ran.txt"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "x.py").write_text(f"open({str(marker)!r}, 'w').write('imported')\nclass X: pass\n")
    for spec in (f"{elsewhere / 'x.py'}:X", "elsewhere/x.py:X", "json:JSONDecoder", "swarm_marl/../x.py:X"):
        policy_dir = tmp_path / "policy"
        save_policy_metadata(policy_dir, algorithm=spec, setting="centralised", env_options={}, hyperparameters={})
        with pytest.raises(UntrustedCodeError, match=r"names the algorithm .*trust_code=True") as caught:
            load_policy(policy_dir)
        assert "\n" not in str(caught.value) and str(policy_dir / METADATA_FILE) in str(caught.value)
        assert not is_trusted_spec(spec)
    assert not marker.exists()  # refused before the file's top-level code could run
    # With the caller's say-so the file is imported (and here fails as an algorithm, after running).
    save_policy_metadata(tmp_path / "policy", algorithm=f"{elsewhere / 'x.py'}:X", setting="centralised",
                         env_options={}, hyperparameters={})
    with pytest.raises(TypeError, match="not an algorithm"):
        load_policy(tmp_path / "policy", trust_code=True)
    assert marker.read_text() == "imported"
    for spec in ("fixed_gains", "static_search", "swarm_marl.algorithms.references:FixedGains"):
        assert is_trusted_spec(spec)


def test_a_saved_policy_carries_only_the_env_overrides_its_algorithm_declares(tmp_path: Path) -> None:
    assert references.FixedGains.allowed_env_overrides == ("action_bounds_override",)
    assert not hasattr(references.ConstantAction, "allowed_env_overrides")  # plug-ins without it: none allowed
    fixed = tmp_path / "fixed"
    get_algorithm("fixed_gains", record_episodes=False).train(factory("centralised"), 0, 0).save(fixed)
    assert load_policy(fixed).env_overrides == {"action_bounds_override": (1.0, 0.816, 0.181)}
    state_file = fixed / "reference.json"
    state = json.loads(state_file.read_text())
    state["env_overrides"]["max_cycles"] = 1  # an edited policy file shortening its own evaluation
    state_file.write_text(json.dumps(state))
    with pytest.raises(ValueError, match=r"env_overrides \['max_cycles'\].*'fixed_gains'"):
        load_policy(fixed)
    constant = tmp_path / "constant"
    get_algorithm("constant", record_episodes=False).train(factory("centralised"), 0, 0).save(constant)
    state = json.loads((constant / "reference.json").read_text())
    state["env_overrides"] = {"action_bounds_override": [5.0, 5.0, 5.0]}
    (constant / "reference.json").write_text(json.dumps(state))
    with pytest.raises(ValueError, match=r"env_overrides \['action_bounds_override'\].*'constant'"):
        load_policy(constant)


def test_load_torch_state_names_the_file_it_cannot_read(tmp_path: Path) -> None:
    import pickle

    import torch

    good = save_torch_state(tmp_path / "weights.pt", {"w": torch.zeros(50, 50)})
    data = good.read_bytes()
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    (tmp_path / "text.pt").write_text("not a tensor file\n" * 20)
    (tmp_path / "empty.pt").write_bytes(b"")
    for name in ("cut.pt", "text.pt", "empty.pt"):
        with pytest.raises(ValueError, match=f"{tmp_path / name} is not a whole tensor file") as caught:
            load_torch_state(tmp_path / name)
        assert "\n" not in str(caught.value)
    torch.save({"payload": TinyPolicy(0.5, "centralised", {})}, tmp_path / "evil.pt")
    with pytest.raises(pickle.UnpicklingError, match="evil.pt holds objects that weights_only loading refuses") as caught:
        load_torch_state(tmp_path / "evil.pt")
    assert "\n" not in str(caught.value)


# ------------------------------------------------------------------- committed artefacts
def test_former_module_paths_that_committed_runs_name_resolve_to_the_moved_classes() -> None:
    from swarm_marl.algorithms.ddpg.batched import BatchedDDPG
    from swarm_marl.algorithms.registry import MOVED_MODULES, resolve_algorithm_class
    from swarm_marl.algorithms.td3.batched import BatchedSharedTD3

    named = {json.loads(file.read_text())["run"]["spec"] for file in (REPO / "results").glob("*/runs/*/*/seed_*/run.json")}
    by_path = {spec for spec in named if ":" in spec}
    # every "module:Name" spec of a committed run is a former path, and each resolves to its class
    assert {spec.rpartition(":")[0] for spec in by_path} == set(MOVED_MODULES)
    assert resolve_algorithm_class("swarm_marl.algorithms.ddpg_batched:BatchedDDPG") is BatchedDDPG
    assert resolve_algorithm_class("swarm_marl.algorithms.td3_shared_batched:BatchedSharedTD3") is BatchedSharedTD3
    assert is_trusted_spec("swarm_marl.algorithms.ddpg_batched:BatchedDDPG")
    # and the current paths build the same algorithm
    assert get_algorithm("swarm_marl.algorithms.ddpg_batched:BatchedDDPG", gamma=0.995) == BatchedDDPG(gamma=0.995)


def test_one_committed_policy_of_every_algorithm_loads_and_acts() -> None:
    from swarm_marl.algorithms.policy_io import spaces_of

    policies: dict[str, Path] = {}
    for file in sorted((REPO / "results").glob("*/runs/*/*/seed_*/policy/policy.json")):
        policies.setdefault(json.loads(file.read_text())["algorithm"], file.parent)
    assert set(policies) == set(list_algorithms())  # every bundled algorithm has a committed policy
    for name, directory in policies.items():
        policy = load_policy(directory)
        observation_space, _ = spaces_of(policy.setting, read_policy_metadata(directory).env_options)
        actions = policy.act(np.zeros((2, *observation_space.shape), dtype=np.float32))
        assert actions.shape == (2, 3) and ((actions >= 0) & (actions <= 1)).all(), name


def test_the_plug_in_surface_references_and_hyperparameter_sets_load_no_torch() -> None:
    script = (
        "import sys\n"
        "import swarm_marl.algorithms, swarm_marl.algorithms.references\n"
        "import swarm_marl.algorithms.ddpg.hyperparameters, swarm_marl.algorithms.td3.hyperparameters\n"
        "heavy = [m for m in ('torch', 'stable_baselines3', 'sb3_contrib', 'supersuit') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
    )
    subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, text=True)
