"""The benchmark end to end: the CLI on a tiny suite, resume after SIGKILL, --force, a third-party
``module:Name`` algorithm, the process pool and the Ray executor.

Runs use a small third-party plug-in (written to a temporary folder, found through ``module:Name``
or ``file.py:Name``) whose training reports synthetic episodes, optionally slowly, so the sweep
machinery is tested in seconds; the reference algorithms run through their entry points.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from swarm_marl.benchmark import RAW_COLUMNS, run_sweep, suite_from_mapping
from swarm_marl.benchmark.cli import main
from swarm_marl.benchmark.rows import CURVE_COLUMNS
from swarm_marl.benchmark.scores import AGGREGATE_COLUMNS, SUMMARY_COLUMNS
from swarm_marl.benchmark.store import RUN_DIR_NAME, RUN_FILE
from swarm_marl.rollout import EPISODE_METRICS

PLUGIN = '''
"""A third-party algorithm written against swarm_marl's public protocol only (for the tests)."""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from swarm_marl.algorithms import (
    EpisodeRecord, TrainingCallback, env_options_of, read_policy_metadata, save_policy_metadata,
)


class PluginPolicy:
    def __init__(self, level, setting, env_options, hyperparameters, spec):
        self.action = np.full(3, level, dtype=np.float32)
        self.setting = setting
        self.env_options, self.hyperparameters, self.spec = env_options, hyperparameters, spec

    def act(self, observations):
        return np.repeat(self.action[None], len(observations), axis=0)

    def save(self, path):
        save_policy_metadata(path, algorithm=self.spec, setting=self.setting, env_options=self.env_options,
                             hyperparameters=self.hyperparameters)
        (Path(path) / "level.json").write_text(json.dumps(float(self.action[0])))


@dataclass(frozen=True)
class Plugin:
    name: ClassVar[str] = "plugin"
    setting: str = "decentralised"
    level: float = 0.5
    delay: float = 0.0
    reference: str = "benchmark_plugin:Plugin"

    def train(self, env_factory, total_steps, seed, callback=None):
        callback = callback or TrainingCallback()
        if os.environ.get("BENCHMARK_PLUGIN_TRAIN_LOG"):  # lets a test count the training calls
            with open(os.environ["BENCHMARK_PLUGIN_TRAIN_LOG"], "a") as log:
                log.write(f"{self.level} {self.setting} {seed}\\n")
        env = env_factory()
        options = env_options_of(env)
        env.close()
        rng = np.random.default_rng(seed)
        callback.on_start(total_steps)
        steps = episode = 0
        while steps + options["max_cycles"] <= total_steps:
            time.sleep(self.delay)
            steps += options["max_cycles"]
            callback.on_episode(EpisodeRecord(episode, steps, float(rng.normal()), float(rng.uniform()),
                                              float(rng.uniform()), options["max_cycles"]))
            callback.on_progress(steps, total_steps)
            episode += 1
        callback.on_end(steps)
        return PluginPolicy(self.level, self.setting, options, asdict(self), self.reference)

    def load_policy(self, path):
        metadata = read_policy_metadata(path)
        level = json.loads((Path(path) / "level.json").read_text())
        return PluginPolicy(level, self.setting, metadata.env_options, metadata.hyperparameters, self.reference)
'''


@pytest.fixture
def plugin_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "benchmark_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(folder))  # spawned workers inherit sys.path
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")]))
    return folder


#: The tables and plots a sweep of :func:`tiny_suite` writes (besides manifest.json).
TINY_OUTPUTS = (
    "raw.csv",
    "learning_curves.csv",
    "runtime.csv",
    "summary.csv",
    "summary.md",
    "aggregate.csv",
    "marl_eval.json",
    "plots/learning_curves_default.png",
    "plots/eval_polarisation_default.png",
    "plots/snapshots_default_nominal.png",
    "plots/snapshots_default_n16.png",
)


def tiny_suite(
    name: str = "tiny", delay: float = 0.0, seeds: tuple[int, ...] = (0, 1), levels: int = 1
) -> dict[str, Any]:
    algorithms: list[dict[str, Any]] = [
        {
            "label": f"plugin{i}",
            "spec": "benchmark_plugin:Plugin",
            "episodes": 3,
            "hyperparameters": {"level": 0.2 + 0.3 * i, "delay": delay},
        }
        for i in range(levels)
    ]
    algorithms += [
        {
            "label": "plugin_c",
            "spec": "benchmark_plugin:Plugin",
            "episodes": 2,
            "hyperparameters": {"setting": "centralised", "level": 0.6, "delay": delay},
        },
        {"label": "fixed_gains", "spec": "fixed_gains", "steps": 0, "hyperparameters": {"setting": "decentralised"}},
    ]
    return {
        "name": name,
        "seeds": list(seeds),
        "env": {"n_robots": 9, "max_cycles": 20},
        "algorithms": algorithms,
        "scenarios": [{"name": "nominal"}, {"name": "n16", "env": {"n_robots": 16}}],
        "eval_episodes": 2,
        "snapshot_steps": [0, 10, 20],
        "bootstrap_reps": 300,
    }


def write_toml(path: Path, data: dict[str, Any]) -> Path:
    """A minimal TOML writer for the suites above (the stdlib reads TOML but does not write it)."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    lines = [f"{k} = {value(v)}" for k, v in data.items() if k not in ("env", "algorithms", "scenarios")]
    lines += ["", "[env]", *[f"{k} = {value(v)}" for k, v in data["env"].items()]]
    for key in ("algorithms", "scenarios"):
        for item in data[key]:
            lines += ["", f"[[{key}]]", *[f"{k} = {value(v)}" for k, v in item.items()]]
    path.write_text("\n".join(lines) + "\n")
    return path


def expected_raw_rows(data: dict[str, Any]) -> int:
    """Decentralised runs are evaluated on both scenarios, centralised ones only at the training N."""
    runs_per_seed_scenarios = sum(
        2 if a.get("hyperparameters", {}).get("setting", "decentralised") == "decentralised" else 1
        for a in data["algorithms"]
    )
    return len(data["seeds"]) * runs_per_seed_scenarios * data["eval_episodes"] * len(EPISODE_METRICS)


def finished_records(root: Path) -> dict[str, bytes]:
    """run.json of every run folder (not of a staging folder a kill left behind, nor a damaged one set aside)."""
    files = sorted(root.glob(f"runs/*/*/*/{RUN_FILE}"))
    return {str(p.parent.relative_to(root)): p.read_bytes() for p in files if RUN_DIR_NAME.fullmatch(p.parent.name)}


def assert_complete_files(root: Path) -> None:
    """Every file under its final name is whole: CSVs and JSON parse, npz load."""
    for path in root.rglob("*"):
        if not path.is_file() or path.name.startswith("."):
            continue
        if path.suffix == ".csv" and path.stat().st_size:
            pd.read_csv(path)
        elif path.suffix == ".json":
            json.loads(path.read_text())
        elif path.suffix == ".npz":
            with np.load(path) as data:
                [data[k] for k in data.files]


# ----------------------------------------------------------------------------- the CLI
def test_bench_cli_end_to_end_on_a_tiny_suite(tmp_path: Path, plugin_dir: Path) -> None:
    data = tiny_suite()
    suite_file = write_toml(tmp_path / "tiny.toml", data)
    results = tmp_path / "results"
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(results), "--quiet"]) == 0
    root = results / "tiny"
    for name in (*TINY_OUTPUTS, "manifest.json"):
        assert (root / name).is_file(), name

    raw = pd.read_csv(root / "raw.csv")
    assert list(raw.columns) == list(RAW_COLUMNS)
    assert len(raw) == expected_raw_rows(data)
    assert not raw.duplicated(["algorithm", "train", "scenario", "seed", "episode", "metric"]).any()
    assert set(raw["metric"]) == set(EPISODE_METRICS)
    assert set(raw["eval_seed"]) == {1_000_000, 1_000_001}
    # The third-party algorithm runs through bench and appears in the tables.
    assert {"plugin0", "plugin_c", "fixed_gains"} == set(raw["algorithm"])
    assert set(raw.loc[raw["algorithm"] == "plugin_c", "scenario"]) == {"nominal"}

    curves = pd.read_csv(root / "learning_curves.csv")
    assert list(curves.columns) == list(CURVE_COLUMNS)
    assert len(curves) == 2 * (3 + 2)  # seeds x (plugin0: 3 episodes + plugin_c: 2); fixed_gains trained 0 steps
    runtime = pd.read_csv(root / "runtime.csv")
    assert (
        len(runtime) == 2 * 3
        and (runtime["env_steps"] == runtime["algorithm"].map({"plugin0": 60, "plugin_c": 40, "fixed_gains": 0})).all()
    )

    # The summary is what the raw rows imply: per seed the mean of its episodes, then across seeds.
    summary = pd.read_csv(root / "summary.csv")
    assert list(summary.columns) == SUMMARY_COLUMNS
    per_seed = raw.groupby(["algorithm", "scenario", "metric", "seed"])["value"].mean().reset_index()
    assert len(summary) == len(per_seed.groupby(["algorithm", "scenario", "metric"]))
    for row in summary.itertuples():
        seeds = per_seed[
            (per_seed.algorithm == row.algorithm)
            & (per_seed.scenario == row.scenario)
            & (per_seed.metric == row.metric)
        ]
        values = seeds["value"].dropna().to_numpy()
        assert row.n_seeds == len(values) and row.episodes_total == 2 * 2
        if len(values) == 0:
            assert np.isnan(row.mean)
            continue
        assert row.mean == pytest.approx(values.mean())
        assert row.iqm == pytest.approx(stats.trim_mean(values, 0.25))
        if np.ptp(values) > 0:
            low, high = stats.t.interval(0.95, len(values) - 1, loc=values.mean(), scale=stats.sem(values))
            assert (row.ci_low, row.ci_high) == pytest.approx((low, high))
    markdown = (root / "summary.md").read_text()
    assert "`plugin0`" in markdown and "Runs finished: **6 of 6**" in markdown and "not applicable" in markdown

    # Only "nominal" holds every algorithm (n16 lacks the centralised plugin_c): no aggregate over scenarios.
    aggregate = pd.read_csv(root / "aggregate.csv")
    assert aggregate.empty and list(aggregate.columns) == AGGREGATE_COLUMNS
    # marl-eval's tools need the same algorithms in every task: n16 lacks the centralised plugin_c.
    export = json.loads((root / "marl_eval.json").read_text())["aes_flock_v0"]
    assert set(export) == {"default-nominal"}
    assert set(export["default-nominal"]) == {"plugin0", "plugin_c", "fixed_gains"}
    run = export["default-nominal"]["plugin0"]["seed_0"]
    assert list(run) == ["step_0", "absolute_metrics"]
    assert run["step_0"]["step_count"] == 60 and len(run["step_0"]["final_polarisation"]) == 2
    assert "time_to_order_censored" in run["absolute_metrics"] and "time_to_order" not in run["absolute_metrics"]
    assert "default-n16: fixed_gains (2 seed(s)), plugin0 (2 seed(s))" in markdown

    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["eval_seeds"] == [1_000_000, 1_000_001] and manifest["train_seeds"] == [0, 1]
    assert manifest["invocations"][-1]["command"].startswith("swarm-marl bench")
    assert len(manifest["runs"]) == 6

    # A rerun skips everything; report rebuilds identical tables; eval reproduces a run's numbers.
    before = finished_records(root)
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(results), "--quiet"]) == 0
    assert finished_records(root) == before
    summary_text = (root / "summary.csv").read_text()
    (root / "summary.csv").unlink()
    assert main(["report", str(root), "--quiet", "--no-plots"]) == 0
    assert (root / "summary.csv").read_text() == summary_text
    out = tmp_path / "eval.csv"
    policy = root / "runs" / "plugin0" / "default" / "seed_1" / "policy"
    command = ["eval", str(policy), "--episodes", "2", "--out", str(out), "--env", "n_robots=16"]
    assert main(command) == 2 and not out.exists()  # its policy.json names an unregistered module
    assert main([*command, "--trust-code"]) == 0
    evaluated = pd.read_csv(out).set_index(["episode", "metric"])["value"]
    mine = raw[(raw.algorithm == "plugin0") & (raw.seed == 1) & (raw.scenario == "n16")].set_index(
        ["episode", "metric"]
    )["value"]
    pd.testing.assert_series_equal(evaluated.sort_index(), mine.sort_index(), check_names=False)


def test_force_reruns_finished_runs_and_a_changed_suite_is_refused(tmp_path: Path, plugin_dir: Path) -> None:
    suite = suite_from_mapping(tiny_suite(seeds=(0,)))
    first = run_sweep(suite, tmp_path, quiet=True, report=False)
    assert len(first.executed) == 3
    before = finished_records(tmp_path / "tiny")
    again = run_sweep(suite, tmp_path, quiet=True, report=False)
    assert again.executed == [] and again.skipped == 3
    forced = run_sweep(suite, tmp_path, quiet=True, report=False, force=True, only={"algorithm": ["plugin0"]})
    assert forced.executed == ["plugin0/default/seed_0"]
    after = finished_records(tmp_path / "tiny")
    assert after.keys() == before.keys()
    changed = [key for key in before if before[key] != after[key]]
    assert changed == ["runs/plugin0/default/seed_0"]  # its run.json has new timestamps
    edited = suite_from_mapping({**tiny_suite(seeds=(0,)), "eval_episodes": 3})
    with pytest.raises(RuntimeError, match="different definition"):
        run_sweep(edited, tmp_path, quiet=True, report=False)


def test_max_runs_and_only_finish_a_suite_in_pieces(tmp_path: Path, plugin_dir: Path) -> None:
    suite = suite_from_mapping(tiny_suite())
    piece = run_sweep(suite, tmp_path, quiet=True, only={"seed": ["1"]}, max_runs=2)
    assert piece.executed == ["plugin0/default/seed_1", "plugin_c/default/seed_1"]
    assert "Runs finished: **2 of 6**" in (tmp_path / "tiny" / "summary.md").read_text()
    rest = run_sweep(suite, tmp_path, quiet=True)
    assert len(rest.executed) == 4 and rest.skipped == 2
    raw = pd.read_csv(tmp_path / "tiny" / "raw.csv")
    assert len(raw) == expected_raw_rows(tiny_suite())


def test_a_failing_run_is_recorded_and_retried(tmp_path: Path, plugin_dir: Path) -> None:
    data = tiny_suite(seeds=(0,))
    # Its training calls time.sleep(-1), which raises ValueError.
    data["algorithms"].append(
        {"label": "broken", "spec": "benchmark_plugin:Plugin", "steps": 20, "hyperparameters": {"delay": -1.0}}
    )
    result = run_sweep(suite_from_mapping(data), tmp_path, quiet=True)
    assert result.failed == ["broken/default/seed_0"] and len(result.executed) == 3
    failure = tmp_path / "tiny" / "failures" / "broken__default__seed_0.txt"
    assert "ValueError" in failure.read_text()
    markdown = (tmp_path / "tiny" / "summary.md").read_text()
    assert (
        "Runs finished: **3 of 4**" in markdown
        and "last attempt (tracebacks in `failures/`): broken/default/seed_0" in markdown
    )


# ----------------------------------------------------------------------------- resume after a kill
def test_a_suite_reuses_the_identically_trained_policies_of_another_results_folder(
    tmp_path: Path, plugin_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    log = tmp_path / "train.log"
    monkeypatch.setenv("BENCHMARK_PLUGIN_TRAIN_LOG", str(log))
    results = tmp_path / "results"
    run_sweep(suite_from_mapping(tiny_suite(name="source", seeds=(0,))), results, quiet=True)
    assert sorted(log.read_text().splitlines()) == ["0.2 decentralised 0", "0.6 centralised 0"]
    log.unlink()

    target = tiny_suite(name="target", seeds=(0,))
    target["algorithms"][1]["hyperparameters"]["level"] = 0.7  # plugin_c: another training, not reusable
    target["train"] = [{"name": "default"}, {"name": "n16", "env": {"n_robots": 16}}]
    target["scenarios"] = [{"name": "nominal"}, {"name": "noisy", "env": {"sensing_noise": 0.05}}]
    target["reuse_training_from"] = ["source", "no_such_folder"]
    run_sweep(suite_from_mapping(target), results, quiet=True)

    # Trained here: plugin0 at n16, plugin_c (changed level) in both conditions; plugin0 at default not.
    assert sorted(log.read_text().splitlines()) == ["0.2 decentralised 0", "0.7 centralised 0", "0.7 centralised 0"]
    source_root, target_root = results / "source", results / "target"
    reused_from = {
        run_id: json.loads((target_root / run_id / RUN_FILE).read_text())["training_reused_from"]
        for run_id in finished_records(target_root)
    }
    lent = {run_id: value["run"] for run_id, value in reused_from.items() if value is not None}
    assert lent == {
        "runs/plugin0/default/seed_0": "source/runs/plugin0/default/seed_0",
        "runs/fixed_gains/default/seed_0": "source/runs/fixed_gains/default/seed_0",
    }
    source_record = json.loads((source_root / "runs/plugin0/default/seed_0" / RUN_FILE).read_text())
    assert reused_from["runs/plugin0/default/seed_0"]["fingerprint"] == source_record["fingerprint"]
    for run_id, source_id in lent.items():
        source_dir, target_dir = results / source_id, target_root / run_id
        source_files = sorted(p.relative_to(source_dir) for p in (source_dir / "policy").rglob("*") if p.is_file())
        assert source_files == sorted(
            p.relative_to(target_dir) for p in (target_dir / "policy").rglob("*") if p.is_file()
        )
        for name in source_files:
            assert (source_dir / name).read_bytes() == (target_dir / name).read_bytes()
        source_curve, target_curve = pd.read_csv(source_dir / "curve.csv"), pd.read_csv(target_dir / "curve.csv")
        columns = ["episode", "env_steps", "return", "mean_force", "final_polarisation", "length", "diverged"]
        pd.testing.assert_frame_equal(source_curve[columns], target_curve[columns])
        assert set(target_curve["suite"]) <= {"target"}
        # The same policy from the same held-out initial states scores the same on the shared scenario.
        source_eval, target_eval = pd.read_csv(source_dir / "eval.csv"), pd.read_csv(target_dir / "eval.csv")
        nominal = target_eval[target_eval["scenario"] == "nominal"].reset_index(drop=True)
        shared = source_eval[source_eval["scenario"] == "nominal"].reset_index(drop=True)
        pd.testing.assert_frame_equal(
            shared[["episode", "eval_seed", "metric", "value"]], nominal[["episode", "eval_seed", "metric", "value"]]
        )
        assert set(target_eval["scenario"]) == {"nominal", "noisy"}
    runtime = pd.read_csv(target_root / "runtime.csv", dtype={"training_reused_from": str}).fillna(
        {"training_reused_from": ""}
    )
    by_run = {(r.algorithm, r.train): r.training_reused_from for r in runtime.itertuples()}
    assert by_run[("plugin0", "default")] == "source/runs/plugin0/default/seed_0"
    assert by_run[("plugin0", "n16")] == "" and by_run[("plugin_c", "default")] == ""
    assert "took their trained policy" in (target_root / "summary.md").read_text()


def test_the_marl_eval_export_passes_marl_evals_own_checks_and_matrices(tmp_path: Path, plugin_dir: Path) -> None:
    processing = pytest.importorskip(
        "marl_eval.utils.data_processing_utils",
        reason="marl-eval is not installed: pip install --no-deps id-marl-eval==0.0.4 colorama (.ci/run does)",
    )
    from marl_eval.utils.diagnose_data_errors import DiagnoseData

    # Partial results on purpose: seed 1 of plugin0 only, so the export must trim to seed 0.
    suite = suite_from_mapping(tiny_suite(seeds=(0, 1)))
    run_sweep(suite, tmp_path, quiet=True, only={"seed": ["0"]})
    run_sweep(suite, tmp_path, quiet=True, only={"seed": ["1"], "algorithm": ["plugin0"]})
    root = tmp_path / "tiny"
    raw_json = json.loads((root / "marl_eval.json").read_text())
    assert set(raw_json["aes_flock_v0"]["default-nominal"]["plugin0"]) == {"seed_0"}
    checks = DiagnoseData(json.loads((root / "marl_eval.json").read_text())).check_data()
    assert checks == {
        "aes_flock_v0": {
            "valid_algorithms": True,
            "valid_algorithm_names": True,
            "valid_runs": True,
            "valid_steps": True,
            "valid_metrics": True,
        }
    }
    processed = processing.data_process_pipeline(raw_json, metrics_to_normalize=["return"])
    assert "extra" in processed  # the pipeline returns its input unchanged when it fails
    matrices, _ = processing.create_matrices_for_rliable(processed, "aes_flock_v0", ["return"])
    raw = pd.read_csv(root / "raw.csv")
    for label in ("plugin0", "plugin_c", "fixed_gains"):
        mine = raw[(raw.algorithm == label) & (raw.seed == 0) & (raw.scenario == "nominal")]
        expected = mine[mine.metric == "final_polarisation"]["value"].mean()
        assert matrices["mean_final_polarisation"][label].shape == (1, 1)
        assert matrices["mean_final_polarisation"][label][0, 0] == pytest.approx(expected)


def test_reuse_training_from_is_validated() -> None:
    with pytest.raises(ValueError, match="reuse_training_from"):
        suite_from_mapping({**tiny_suite(), "reuse_training_from": ["../paper"]})
    with pytest.raises(ValueError, match="reuse_training_from"):
        suite_from_mapping({**tiny_suite(), "reuse_training_from": "paper"})


def _start_sweep(suite_file: Path, results: Path, jobs: int) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "swarm_marl",
            "bench",
            str(suite_file),
            "--trust-code",
            "--results",
            str(results),
            "--jobs",
            str(jobs),
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group: the kill reaches the workers too
    )


def _kill_when(process: subprocess.Popen[bytes], root: Path, finished: int, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while len(finished_records(root)) < finished:
        if process.poll() is not None:
            pytest.fail(
                f"the sweep ended before it could be killed: {process.stderr.read().decode() if process.stderr else ''}"
            )
        if time.monotonic() > deadline:
            os.killpg(process.pid, signal.SIGKILL)
            pytest.fail("the sweep made no progress")
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()


def test_a_sweep_killed_with_sigkill_resumes_without_losing_or_duplicating_runs(
    tmp_path: Path, plugin_dir: Path
) -> None:
    data = tiny_suite(delay=0.15, levels=3)  # 5 algorithms x 2 seeds, each plug-in run about 0.5 s
    suite_file = write_toml(tmp_path / "tiny.toml", data)
    results = tmp_path / "results"
    root = results / "tiny"
    seen: dict[str, bytes] = {}
    for jobs, finished in ((2, 2), (1, 5)):  # killed mid-sweep twice: a pool of 2 workers, then in-process
        process = _start_sweep(suite_file, results, jobs)
        _kill_when(process, root, finished)
        records = finished_records(root)
        assert all(seen[key] == value for key, value in records.items() if key in seen)  # nothing redone
        seen.update(records)
        assert_complete_files(root)
    completed = subprocess.run(
        [sys.executable, "-m", "swarm_marl", "bench", str(suite_file), "--trust-code", "--results", str(results), "--quiet"],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert completed.returncode == 0, completed.stderr
    records = finished_records(root)
    assert len(records) == 10 and all(records[key] == value for key, value in seen.items())
    assert not [p for p in root.rglob("*") if p.name.endswith(".tmp")]
    raw = pd.read_csv(root / "raw.csv")
    assert len(raw) == expected_raw_rows(data)
    assert not raw.duplicated(["algorithm", "train", "scenario", "seed", "episode", "metric"]).any()
    manifest = json.loads((root / "manifest.json").read_text())
    executed = [run for invocation in manifest["invocations"] for run in invocation.get("executed", [])]
    assert sorted(executed) == sorted(set(executed))  # the last invocation ran only what was missing
    assert len(manifest["invocations"]) == 3


# ----------------------------------------------------------------------------- executors
def test_a_process_pool_gives_the_same_results_as_one_process(tmp_path: Path, plugin_dir: Path) -> None:
    suite = suite_from_mapping(tiny_suite(seeds=(0,)))
    run_sweep(suite, tmp_path / "one", quiet=True)
    run_sweep(suite, tmp_path / "two", quiet=True, jobs=2)
    one = pd.read_csv(tmp_path / "one" / "tiny" / "raw.csv").drop(columns="git_commit")
    two = pd.read_csv(tmp_path / "two" / "tiny" / "raw.csv").drop(columns="git_commit")
    pd.testing.assert_frame_equal(one, two)


def test_the_ray_executor_runs_the_same_sweep(tmp_path: Path, plugin_dir: Path) -> None:
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'ray>=2.9'); CI installs it")
    data = tiny_suite(seeds=(0,))
    for entry in data["algorithms"]:  # Ray workers do not share sys.path: name the plug-in by its file
        if entry["spec"] == "benchmark_plugin:Plugin":
            entry["spec"] = f"{plugin_dir / 'benchmark_plugin.py'}:Plugin"
            entry["hyperparameters"]["reference"] = entry["spec"]
    suite = suite_from_mapping(data)
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, object_store_memory=100 * 1024**2)
    try:
        result = run_sweep(suite, tmp_path / "ray", quiet=True, executor="ray")
    finally:
        ray.shutdown()
    assert len(result.executed) == 3 and not result.failed
    local = run_sweep(suite, tmp_path / "local", quiet=True)
    assert len(local.executed) == 3
    on_ray = pd.read_csv(tmp_path / "ray" / "tiny" / "raw.csv").drop(columns="git_commit")
    here = pd.read_csv(tmp_path / "local" / "tiny" / "raw.csv").drop(columns="git_commit")
    pd.testing.assert_frame_equal(on_ray, here)
    assert (tmp_path / "ray" / "tiny" / "runs" / "plugin0" / "default" / "seed_0" / "policy" / "policy.json").is_file()


def test_bench_lists_suites_and_dry_runs_without_running(
    tmp_path: Path, plugin_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "--list"]) == 0
    listing = capsys.readouterr().out
    assert all(name in listing for name in ("quick:", "paper:", "generalisation:"))
    suite_file = write_toml(tmp_path / "tiny.toml", tiny_suite())
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(tmp_path), "--dry-run", "--only", "seed=1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 6 and all(line.startswith("pending") for line in lines)
    assert sum("(not selected)" in line for line in lines) == 3
    assert not (tmp_path / "tiny").exists()
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(tmp_path), "--set", "eval_episode=3"]) == 2
    assert "unknown key(s) ['eval_episode']" in capsys.readouterr().err
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(tmp_path), "--dry-run", "--only", "algorithm=nope"]) == 2
    assert "matches no run" in capsys.readouterr().err
