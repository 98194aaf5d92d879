"""Every learner through the public API: tiny training, valid actions, records, save and reload.

A policy saved here is reloaded in a fresh Python process (``swarm_marl.algorithms.load_policy``)
and must give exactly the same actions there, and then runs an evaluation episode.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import swarm_marl
from swarm_marl import aes_flock_v0
from swarm_marl.algorithms import (
    EpisodeRecord,
    TrainingCallback,
    get_algorithm,
    load_policy,
    read_policy_metadata,
)
from swarm_marl.algorithms.common.sb3_policy import SB3Policy
from swarm_marl.rollout import run_episode

#: Tiny but complete: episodes of 20 steps, so every run finishes several.
OPTIONS = {"n_robots": 16, "max_cycles": 20, "preset": "trpo"}

#: (entry-point name, hyperparameters, budget): small enough for seconds of CPU each.
LEARNERS = {
    "ddpg": ({"learning_starts": 20, "hidden": (32, 32), "buffer_size": 500}, 120),
    "trpo": ({"batch_size": 64, "n_envs": 2, "hidden": (32, 32), "value_batch_size": 32}, 140),
    "ppo_shared": ({"n_steps": 16, "hidden": (16, 16)}, 64),
    "td3_shared": ({"learning_starts": 10, "hidden": (32, 32), "batch_size": 64}, 60),
}


class Recorder(TrainingCallback):
    def __init__(self) -> None:
        self.calls: list[str] = []
        self.records: list[EpisodeRecord] = []
        self.progress: list[tuple[int, int]] = []
        self.end: int | None = None

    def on_start(self, total_steps: int) -> None:
        self.calls.append("start")

    def on_progress(self, env_steps: int, total_steps: int) -> None:
        self.progress.append((env_steps, total_steps))

    def on_episode(self, record: EpisodeRecord) -> None:
        self.records.append(record)

    def on_end(self, env_steps: int) -> None:
        self.calls.append("end")
        self.end = env_steps


def _factory(setting: str):
    if setting == "centralised":
        return lambda: swarm_marl.AESFlockCentralisedEnv(**OPTIONS)
    return lambda: aes_flock_v0.parallel_env(**OPTIONS)


def _observations(setting: str, rows: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    shape = (rows, 3, 4, 4) if setting == "centralised" else (rows, 50)
    return rng.normal(size=shape).astype(np.float32)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[SB3Policy, Recorder, Path, int]]:
    runs = {}
    for name, (hyperparameters, budget) in LEARNERS.items():
        algorithm = get_algorithm(name, **hyperparameters)
        callback = Recorder()
        policy = algorithm.train(_factory(algorithm.setting), budget, seed=1, callback=callback)
        directory = tmp_path_factory.mktemp(name)
        policy.save(directory)
        runs[name] = (policy, callback, directory, budget)
    return runs


@pytest.mark.parametrize("name", list(LEARNERS))
def test_training_reports_exact_budget_and_episode_records(trained, name: str) -> None:
    _, callback, _, budget = trained[name]
    assert callback.calls == ["start", "end"]
    assert callback.end == budget  # exactly the budget in environment (swarm) steps
    assert callback.progress and callback.progress[-1][1] == budget and all(s <= budget for s, _ in callback.progress)
    records = callback.records
    assert len(records) >= 2
    assert [r.episode for r in records] == list(range(len(records)))
    for record in records:
        assert record.length == OPTIONS["max_cycles"] and not record.diverged
        assert 0.0 <= record.final_polarisation <= 1.0
        assert record.mean_force >= 0 and np.isfinite(record.episode_return)
        assert 0 < record.env_steps <= budget
    assert [r.env_steps for r in records] == sorted(r.env_steps for r in records)


@pytest.mark.parametrize("name", list(LEARNERS))
def test_actions_are_batched_deterministic_and_in_the_box(trained, name: str) -> None:
    policy, *_ = trained[name]
    observations = _observations(policy.setting, 7)
    actions = policy.act(observations)
    assert actions.shape == (7, 3) and actions.dtype == np.float32
    assert ((actions >= 0) & (actions <= 1)).all()
    np.testing.assert_array_equal(policy.act(observations), actions)
    # A row alone and the same row in a batch of 7 go through different CPU matrix kernels (on an
    # AVX2-only AMD EPYC they differ by one float32 ulp, 3e-8), so they agree to rounding, not bitwise.
    np.testing.assert_allclose(policy.act(observations[2:3])[0], actions[2], rtol=1e-6, atol=1e-7)
    with pytest.raises(ValueError, match="shape"):
        policy.act(observations[0])


@pytest.mark.parametrize("name", list(LEARNERS))
def test_saved_policy_metadata_rebuilds_the_algorithm(trained, name: str) -> None:
    policy, _, directory, _ = trained[name]
    metadata = read_policy_metadata(directory)
    assert metadata.algorithm == name and metadata.setting == policy.setting
    assert metadata.env_options["n_robots"] == 16 and metadata.env_options["max_cycles"] == 20
    assert get_algorithm(name, **metadata.hyperparameters) == get_algorithm(name, **LEARNERS[name][0])
    assert sorted(p.name for p in directory.iterdir()) == ["policy.json", "weights.pt"]
    reloaded = load_policy(directory)
    observations = _observations(policy.setting, 5, seed=3)
    np.testing.assert_array_equal(reloaded.act(observations), policy.act(observations))


def test_policies_reload_in_a_fresh_process_with_equal_actions(trained, tmp_path: Path) -> None:
    inputs = {}
    for name, (policy, _, directory, _) in trained.items():
        observations = _observations(policy.setting, 6, seed=9)
        np.save(tmp_path / f"{name}.npy", observations)
        inputs[name] = str(directory)
    script = textwrap.dedent(
        """
        import json, sys
        import numpy as np
        from swarm_marl.algorithms import load_policy
        from swarm_marl.rollout import run_episode
        inputs, folder, options = json.loads(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
        out = {}
        for name, directory in inputs.items():
            policy = load_policy(directory)
            actions = policy.act(np.load(f"{folder}/{name}.npy"))
            result = run_episode(policy, options, seed=77)
            out[name] = {"actions": actions.tolist(), "dtype": str(actions.dtype), "return": result.metrics["return"]}
        print(json.dumps(out))
        """
    )
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    completed = subprocess.run(
        [sys.executable, "-c", script, json.dumps(inputs), str(tmp_path), json.dumps(OPTIONS)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )
    assert completed.returncode == 0, completed.stderr[-3000:]
    fresh = json.loads(completed.stdout.strip().splitlines()[-1])
    assert fresh.keys() == trained.keys()
    for name, (policy, *_rest) in trained.items():
        observations = np.load(tmp_path / f"{name}.npy")
        assert fresh[name]["dtype"] == "float32"
        np.testing.assert_array_equal(np.asarray(fresh[name]["actions"], dtype=np.float32), policy.act(observations))
        here = run_episode(policy, OPTIONS, seed=77).metrics["return"]
        assert fresh[name]["return"] == pytest.approx(here, rel=1e-6, abs=1e-9)


def test_loading_refuses_another_algorithms_policy(trained) -> None:
    _, _, directory, _ = trained["trpo"]
    with pytest.raises(ValueError, match="saved by 'trpo'"):
        get_algorithm("ddpg").load_policy(directory)


def test_bad_arguments_fail_loudly() -> None:
    with pytest.raises(ValueError, match="total_steps"):
        get_algorithm("ddpg").train(_factory("centralised"), 0, seed=0)
    with pytest.raises(TypeError, match="AESFlockEnv"):
        get_algorithm("ppo_shared").train(_factory("centralised"), 10, seed=0)
    with pytest.raises(ValueError, match="n_envs"):
        get_algorithm("trpo", n_envs=3)
    with pytest.raises(ValueError, match="momentum"):
        get_algorithm("ddpg", momentum=1.5)
    with pytest.raises(TypeError, match="unknown hyperparameter"):
        get_algorithm("td3_shared", no_such_option=1)
