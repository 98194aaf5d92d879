"""Seed groups in the benchmark: pending runs that differ only by seed train in one ``train_seeds`` call.

A small third-party plug-in with ``train_seeds`` logs every training call, so the tests see which
seeds were trained together; a tiny ``ddpg_batched`` suite checks that grouped and one-at-a-time
sweeps store the same results.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from swarm_marl.benchmark import run_sweep, suite_from_mapping
from swarm_marl.benchmark.groups import group_key, seed_groups
from swarm_marl.benchmark.plan import plan_runs

PLUGIN = '''
"""Grouped and plain plug-ins (public protocol only) that log their training calls."""

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from swarm_marl.algorithms import EpisodeRecord, TrainingCallback, env_options_of, read_policy_metadata, save_policy_metadata


def _log(kind, seeds):
    with open(os.environ["GROUP_PLUGIN_LOG"], "a") as log:
        log.write(json.dumps([kind, list(seeds)]) + "\\n")


class LevelPolicy:
    setting = "decentralised"

    def __init__(self, level, env_options, hyperparameters, spec):
        self.level, self.env_options, self.hyperparameters, self.algorithm = level, env_options, hyperparameters, spec

    def act(self, observations):
        return np.full((len(observations), 3), self.level, dtype=np.float32)

    def save(self, path):
        save_policy_metadata(path, algorithm=self.algorithm, setting=self.setting, env_options=self.env_options,
                             hyperparameters=self.hyperparameters)
        (Path(path) / "level.json").write_text(json.dumps(self.level))


@dataclass(frozen=True)
class Plain:
    name: ClassVar[str] = "plain"
    setting: ClassVar[str] = "decentralised"
    fail: bool = False

    def _one(self, env_factory, total_steps, seed, callback):
        callback = callback or TrainingCallback()
        env = env_factory()
        options = env_options_of(env)
        env.close()
        callback.on_start(total_steps)
        callback.on_episode(EpisodeRecord(0, total_steps, float(seed), 0.5, 0.5, total_steps))
        callback.on_end(total_steps)
        level = float(np.random.default_rng(seed).uniform(0.2, 0.8))
        return LevelPolicy(level, options, asdict(self), f"group_plugin:{type(self).__name__}")

    def train(self, env_factory, total_steps, seed, callback=None):
        _log("train", [seed])
        return self._one(env_factory, total_steps, seed, callback)

    def load_policy(self, path):
        metadata = read_policy_metadata(path)
        level = json.loads((Path(path) / "level.json").read_text())
        return LevelPolicy(level, metadata.env_options, metadata.hyperparameters, metadata.algorithm)


@dataclass(frozen=True)
class Grouped(Plain):
    name: ClassVar[str] = "grouped"

    def train_seeds(self, env_factory, total_steps, seeds, callbacks=None):
        _log("train_seeds", seeds)
        if self.fail:
            raise RuntimeError("this group fails")
        callbacks = callbacks or [None] * len(seeds)
        return [self._one(env_factory, total_steps, s, c) for s, c in zip(seeds, callbacks)]
'''


@pytest.fixture
def plugin_log(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "group_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")]))
    log = tmp_path / "calls.jsonl"
    monkeypatch.setenv("GROUP_PLUGIN_LOG", str(log))
    return log


def _calls(log: Path) -> list[list[Any]]:
    return [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []


def _suite(seeds=(0, 1, 2), grouped_hyper: dict | None = None) -> dict[str, Any]:
    return {
        "name": "groups",
        "seeds": list(seeds),
        "env": {"n_robots": 9, "max_cycles": 10},
        "algorithms": [
            {"label": "grouped", "spec": "group_plugin:Grouped", "steps": 20, "hyperparameters": grouped_hyper or {}},
            {"label": "grouped_long", "spec": "group_plugin:Grouped", "steps": 30},
            {"label": "plain", "spec": "group_plugin:Plain", "steps": 20},
        ],
        "scenarios": [{"name": "nominal"}],
        "eval_episodes": 1,
        "snapshot_steps": [0],
        "bootstrap_reps": 50,
    }


def test_runs_differing_only_by_seed_train_in_one_call_and_keep_their_own_folders(tmp_path, plugin_log) -> None:
    result = run_sweep(suite_from_mapping(_suite()), tmp_path, quiet=True)
    assert not result.failed and len(result.executed) == 9
    calls = _calls(plugin_log)
    # one call per (algorithm, condition): the two grouped entries differ in budget, so two groups
    assert sorted(map(tuple, (tuple(c[1]) for c in calls if c[0] == "train_seeds"))) == [(0, 1, 2), (0, 1, 2)]
    assert sorted(c[1][0] for c in calls if c[0] == "train") == [0, 1, 2]  # no train_seeds: one run at a time
    root = tmp_path / "groups"
    runtime = pd.read_csv(root / "runtime.csv")
    sizes = runtime.groupby("algorithm")["group_size"].unique().to_dict()
    assert [list(sizes[k]) for k in ("grouped", "grouped_long", "plain")] == [[3], [3], [1]]
    grouped = runtime[runtime.algorithm == "grouped"]
    assert grouped["train_seconds"].nunique() == 1  # a run's training time is its group's wall-clock
    for seed in (0, 1, 2):
        run = json.loads((root / "runs" / "grouped" / "default" / f"seed_{seed}" / "run.json").read_text())
        assert run["group_size"] == 3 and run["run"]["seed"] == seed
        curve = pd.read_csv(root / "runs" / "grouped" / "default" / f"seed_{seed}" / "curve.csv")
        assert curve["return"].tolist() == [float(seed)]  # each seed got its own callback
    # each seed's own policy was saved and evaluated
    levels = {json.loads((root / "runs" / "grouped" / "default" / f"seed_{s}" / "policy" / "level.json").read_text())
              for s in (0, 1, 2)}
    assert len(levels) == 3


def test_only_max_runs_and_resume_form_groups_of_the_pending_seeds(tmp_path, plugin_log) -> None:
    data = _suite(seeds=(0, 1, 2, 3))
    data["algorithms"] = data["algorithms"][:1]
    suite = suite_from_mapping(data)
    run_sweep(suite, tmp_path, quiet=True, only={"seed": ["2"]})
    assert _calls(plugin_log) == [["train_seeds", [2]]]  # --only seed=k trains a group of one
    piece = run_sweep(suite, tmp_path, quiet=True, max_runs=2)
    assert _calls(plugin_log)[-1] == ["train_seeds", [0, 1]]  # --max-runs counts a group of S as S runs
    assert piece.executed == ["grouped/default/seed_0", "grouped/default/seed_1"]
    rest = run_sweep(suite, tmp_path, quiet=True)
    assert _calls(plugin_log)[-1] == ["train_seeds", [3]] and rest.skipped == 3  # finished seeds are skipped
    assert len(_calls(plugin_log)) == 3


def test_a_failing_group_fails_every_run_of_it_and_retries_whole(tmp_path, plugin_log) -> None:
    data = _suite(seeds=(0, 1), grouped_hyper={"fail": True})
    data["algorithms"] = data["algorithms"][:1]
    result = run_sweep(suite_from_mapping(data), tmp_path, quiet=True)
    assert sorted(result.failed) == ["grouped/default/seed_0", "grouped/default/seed_1"]
    for seed in (0, 1):
        assert "this group fails" in (tmp_path / "groups" / "failures" / f"grouped__default__seed_{seed}.txt").read_text()
    run_sweep(suite_from_mapping(data), tmp_path, quiet=True)
    assert _calls(plugin_log) == [["train_seeds", [0, 1]], ["train_seeds", [0, 1]]]


def test_group_seeds_false_and_the_grouping_rule(tmp_path, plugin_log) -> None:
    suite = suite_from_mapping(_suite(seeds=(0, 1)))
    run_sweep(suite, tmp_path, quiet=True, group_seeds=False)
    assert all(kind == "train" for kind, _ in _calls(plugin_log))  # the harness calls train where told to
    plan = plan_runs(suite)
    units = seed_groups(plan)
    assert [[spec.run_id for spec in unit] for unit in units] == [
        ["grouped/default/seed_0", "grouped/default/seed_1"],
        ["grouped_long/default/seed_0", "grouped_long/default/seed_1"],
        ["plain/default/seed_0"],
        ["plain/default/seed_1"],
    ]
    assert [len(unit) for unit in seed_groups(plan, enabled=False)] == [1] * 6
    by_id = {spec.run_id: spec for spec in plan}
    same = [group_key(by_id[f"grouped/default/seed_{seed}"]) for seed in (0, 1)]
    assert same[0] == same[1] and hash(same[0]) == hash(same[1])
    assert group_key(by_id["grouped_long/default/seed_0"]) != same[0]  # another budget: another group


def test_a_grouped_ddpg_batched_sweep_stores_what_one_seed_at_a_time_stores(tmp_path) -> None:
    data = {
        "name": "batched",
        "seeds": [0, 1, 2],
        "env": {"n_robots": 16, "max_cycles": 20},
        "algorithms": [{"label": "ddpg_batched", "spec": "swarm_marl.algorithms.ddpg_batched:BatchedDDPG",
                        "steps": 60, "hyperparameters": {"learning_starts": 20, "hidden": [16, 16],
                                                         "buffer_size": 100}}],
        "scenarios": [{"name": "nominal"}],
        "eval_episodes": 1,
        "snapshot_steps": [0],
        "bootstrap_reps": 50,
    }
    suite = suite_from_mapping(data)
    run_sweep(suite, tmp_path / "grouped", quiet=True)
    run_sweep(suite, tmp_path / "alone", quiet=True, group_seeds=False)
    for seed in (0, 1, 2):
        folder = Path("batched", "runs", "ddpg_batched", "default", f"seed_{seed}")
        for name in ("curve.csv", "eval.csv"):
            grouped = pd.read_csv(tmp_path / "grouped" / folder / name).drop(columns=["git_commit"])
            alone = pd.read_csv(tmp_path / "alone" / folder / name).drop(columns=["git_commit"])
            pd.testing.assert_frame_equal(grouped, alone)
        assert json.loads((tmp_path / "grouped" / folder / "run.json").read_text())["group_size"] == 3
        assert json.loads((tmp_path / "alone" / folder / "run.json").read_text())["group_size"] == 1
