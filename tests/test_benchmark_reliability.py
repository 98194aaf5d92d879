"""What a hostile or careless user of ``swarm-marl`` can do, and what the harness does about it.

Folder names that leave ``--results``, a clean-up that only touches its own temporaries, code named
only inside a ``policy.json``, a policy that edits its own evaluation env, seed selections that must
not shrink the tables, damaged run folders, a killed driver's workers, and the one-line errors for
file system failures, unreadable files and loose command-line input.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from test_benchmark_sweep import expected_raw_rows, finished_records, plugin_dir, tiny_suite, write_toml

from swarm_marl.benchmark import run_sweep, suite_from_mapping
from swarm_marl.benchmark.cli import build_parser, main
from swarm_marl.benchmark.store import RUN_DIR_NAME, find_trained_runs

__all__ = ["plugin_dir"]  # the fixture, shared with test_benchmark_sweep

TABLES = ("raw.csv", "learning_curves.csv", "runtime.csv", "summary.csv", "summary.md", "aggregate.csv", "marl_eval.json")


def _one_line_error(text: str, *needles: str) -> None:
    """stderr of a refused command: one error line (plus the traceback hint), no traceback."""
    lines = [line for line in text.splitlines() if line.strip()]
    assert "Traceback" not in text, text
    errors = [line for line in lines if ": error: " in line]
    assert len(errors) == 1, text
    for needle in needles:
        assert needle in errors[0], (needle, errors[0])


# ----------------------------------------------------------------------------- folder names, clean-up
@pytest.mark.parametrize("name", ["..", "../x", ".", "a/b", "/tmp/x", ".hidden", "x\n"])
def test_a_results_folder_name_is_one_folder_under_results(
    tmp_path: Path, plugin_dir: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    results = tmp_path / "r"
    results.mkdir()
    stranger = tmp_path / ".editor.tmp"
    stranger.write_text("unsaved work")
    suite_file = write_toml(tmp_path / "tiny.toml", tiny_suite(seeds=(0,)))
    for extra in ([], ["--dry-run"]):
        assert main(["bench", str(suite_file), "--trust-code", "--results", str(results), "--name", name, "--quiet", *extra]) == 2
        _one_line_error(capsys.readouterr().err, "--name", repr(name))
    with pytest.raises(ValueError, match="one folder"):
        run_sweep(suite_from_mapping(tiny_suite(seeds=(0,))), results, name=name, quiet=True)
    assert stranger.read_text() == "unsaved work"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".editor.tmp", "plugins", "r", "tiny.toml"]
    assert list(results.iterdir()) == []


def test_every_name_that_becomes_a_folder_is_checked_the_same_way() -> None:
    for key, value in (("name", ".."), ("name", "a/b")):
        with pytest.raises(ValueError, match="suite name .* one folder"):
            suite_from_mapping({**tiny_suite(), key: value})
    data = tiny_suite()
    data["algorithms"][0]["label"] = ".."
    with pytest.raises(ValueError, match="algorithm label '..' is invalid"):
        suite_from_mapping(data)
    with pytest.raises(ValueError, match="train condition name '../x' is invalid"):
        suite_from_mapping({**tiny_suite(), "train": [{"name": "../x"}]})


def test_the_start_up_clean_up_removes_only_this_sweeps_own_temporaries(tmp_path: Path, plugin_dir: Path) -> None:
    suite = suite_from_mapping(tiny_suite(seeds=(0,)))
    results = tmp_path / "r"
    run_sweep(suite, results, quiet=True, report=False)
    root = results / "tiny"
    runs_parent = root / "runs" / "plugin0" / "default"
    strangers = [
        results / ".editor.tmp",  # beside the suite's folder: not its own
        root / ".editor.tmp",
        root / ".notes.md.tmp",
        root / "runs" / "plugin0" / "default" / "seed_0" / ".x.0123456789ab.tmp",  # inside a finished run
        root / "mine" / ".raw.csv.0123456789ab.tmp",  # a folder the sweep does not write
    ]
    for path in strangers:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("someone else's")
    own = [root / ".raw.csv.0123456789ab.tmp", root / "plots" / ".a.png.abcdef012345.tmp"]
    for path in own:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("left by a killed writer")
    staging = runs_parent / ".seed_0.4242.tmp"
    staging.mkdir()
    (staging / "eval.csv").write_text("half")
    old = runs_parent / ".seed_0.old.4242.tmp"
    old.mkdir()
    # The run folder with a damaged digest would be set aside; keep it whole so only clean-up acts.
    run_sweep(suite, results, quiet=True, report=False)
    assert all(path.read_text() == "someone else's" for path in strangers)
    assert not any(path.exists() for path in [*own, staging, old])


# ----------------------------------------------------------------------------- trust, env overrides
def test_eval_and_render_refuse_code_named_only_in_policy_json(
    tmp_path: Path, plugin_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / "ran.txt"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "x.py").write_text(f"open({str(marker)!r}, 'w').write('imported')\n")
    run_sweep(suite_from_mapping(tiny_suite(seeds=(0,))), tmp_path, quiet=True, report=False)
    policy = tmp_path / "tiny" / "runs" / "fixed_gains" / "default" / "seed_0" / "policy"
    metadata = json.loads((policy / "policy.json").read_text())
    (policy / "policy.json").write_text(json.dumps({**metadata, "algorithm": f"{elsewhere / 'x.py'}:X"}))
    for command in (["eval", str(policy), "--episodes", "1"], ["render", str(policy), "-o", str(tmp_path / "e.gif")]):
        assert main(command) == 2
        _one_line_error(capsys.readouterr().err, "policy.json names the algorithm", "x.py:X", "--trust-code")
    assert not marker.exists() and not (tmp_path / "e.gif").exists()
    assert main(["eval", str(policy), "--episodes", "1", "--trust-code"]) == 2  # imported now, and not an algorithm
    assert marker.read_text() == "imported"
    _one_line_error(capsys.readouterr().err, "no attribute 'X'")


def test_eval_refuses_a_policy_that_edits_its_own_evaluation_env(
    tmp_path: Path, plugin_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_sweep(suite_from_mapping(tiny_suite(seeds=(0,))), tmp_path, quiet=True, report=False)
    policy = tmp_path / "tiny" / "runs" / "fixed_gains" / "default" / "seed_0" / "policy"
    assert main(["eval", str(policy), "--episodes", "1"]) == 0  # its declared action_bounds_override is fine
    capsys.readouterr()
    state = json.loads((policy / "reference.json").read_text())
    state["env_overrides"]["max_cycles"] = 1
    (policy / "reference.json").write_text(json.dumps(state))
    assert main(["eval", str(policy), "--episodes", "1"]) == 2
    _one_line_error(capsys.readouterr().err, "env_overrides ['max_cycles']", "the evaluation env is the scenario's")


# ----------------------------------------------------------------------------- seeds, damaged runs
def test_seeds_select_what_runs_and_the_tables_keep_every_finished_seed(
    tmp_path: Path, plugin_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = tiny_suite(seeds=(0, 1))
    suite_file = write_toml(tmp_path / "tiny.toml", data)
    common = ["--results", str(tmp_path), "--quiet"]
    assert main(["bench", str(suite_file), "--trust-code", *common]) == 0
    root = tmp_path / "tiny"
    before = finished_records(root)
    assert main(["bench", str(suite_file), "--trust-code", *common, "--seeds", "2", "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert sum(line.startswith("pending") for line in lines) == 3 and len(lines) == 9
    assert all(("seed_2" in line) == ("(not selected)" not in line) for line in lines)
    assert main(["bench", str(suite_file), "--trust-code", *common, "--seeds", "2"]) == 0
    records = finished_records(root)
    assert len(records) == 9 and all(records[key] == value for key, value in before.items())
    raw = pd.read_csv(root / "raw.csv")
    assert set(raw["seed"]) == {0, 1, 2} and len(raw) == expected_raw_rows({**data, "seeds": [0, 1, 2]})
    assert json.loads((root / "manifest.json").read_text())["train_seeds"] == [0, 1, 2]
    # A later plain rerun or report keeps all three seeds in the tables.
    assert main(["bench", str(suite_file), "--trust-code", *common]) == 0
    assert main(["report", str(root), "--quiet", "--no-plots"]) == 0
    assert set(pd.read_csv(root / "raw.csv")["seed"]) == {0, 1, 2}
    assert "Runs finished: **9 of 9**" in (root / "summary.md").read_text()
    for bad in ("1,,2", "1,", ",", "x"):
        with pytest.raises(SystemExit) as caught:
            main(["bench", str(suite_file), "--trust-code", *common, "--seeds", bad])
        assert caught.value.code == 2
        assert "expected comma-separated integers" in capsys.readouterr().err


def _damage(root: Path) -> dict[str, Path]:
    cut = root / "runs" / "plugin0" / "default" / "seed_0"
    text = (cut / "eval.csv").read_text()
    (cut / "eval.csv").write_text(text[: len(text) // 2])
    gone = root / "runs" / "fixed_gains" / "default" / "seed_1"
    (gone / "eval.csv").unlink()
    return {"runs/plugin0/default/seed_0": cut, "runs/fixed_gains/default/seed_1": gone}


def test_report_names_damaged_runs_and_writes_nothing(
    tmp_path: Path, plugin_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    suite_file = write_toml(tmp_path / "tiny.toml", tiny_suite())
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(tmp_path), "--quiet"]) == 0
    root = tmp_path / "tiny"
    tables = {name: (root / name).read_bytes() for name in TABLES}
    plots = {p.name: p.read_bytes() for p in (root / "plots").iterdir()}
    damaged = _damage(root)
    assert main(["report", str(root), "--quiet"]) == 1
    err = capsys.readouterr().err
    _one_line_error(err, "2 damaged run folder(s)", "nothing written", *damaged)
    assert {name: (root / name).read_bytes() for name in TABLES} == tables
    assert {p.name: p.read_bytes() for p in (root / "plots").iterdir()} == plots
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(tmp_path), "--dry-run"]) == 0
    states = {line.split()[1]: line.split()[0] for line in capsys.readouterr().out.splitlines()}
    assert {run for run, state in states.items() if state == "damaged"} == {
        "plugin0/default/seed_0",
        "fixed_gains/default/seed_1",
    }


def test_bench_moves_damaged_runs_aside_and_runs_them_again(tmp_path: Path, plugin_dir: Path) -> None:
    data = tiny_suite()
    suite = suite_from_mapping(data)
    run_sweep(suite, tmp_path, quiet=True)
    root = tmp_path / "tiny"
    damaged = _damage(root)
    cut_text = (damaged["runs/plugin0/default/seed_0"] / "eval.csv").read_text()
    # A file changed after the run finished is damage too (run.json records every file's digest).
    changed = root / "runs" / "plugin_c" / "default" / "seed_1" / "curve.csv"
    changed.write_text(changed.read_text().replace("plugin_c", "plugin_x"))
    result = run_sweep(suite, tmp_path, quiet=True)
    assert sorted(result.executed) == ["fixed_gains/default/seed_1", "plugin0/default/seed_0", "plugin_c/default/seed_1"]
    for run_dir in [*damaged.values(), changed.parent]:
        aside = list(run_dir.parent.glob(f"{run_dir.name}.damaged-*"))
        assert len(aside) == 1 and (aside[0] / "run.json").is_file()
    assert (next(damaged["runs/plugin0/default/seed_0"].parent.glob("seed_0.damaged-*")) / "eval.csv").read_text() == cut_text
    raw = pd.read_csv(root / "raw.csv")
    assert len(raw) == expected_raw_rows(data)
    manifest = json.loads((root / "manifest.json").read_text())
    assert set(manifest["invocations"][-1]["set_aside"]) == {
        "plugin0/default/seed_0",
        "fixed_gains/default/seed_1",
        "plugin_c/default/seed_1",
    }
    # The set-aside folders are not runs: a suite reusing this folder's training ignores them.
    assert len(list(root.glob("runs/*/*/*/run.json"))) == 9
    lent = find_trained_runs(tmp_path, ["tiny"])
    assert len(lent) == 6 and all(RUN_DIR_NAME.fullmatch(path.name) for path in lent.values())


def test_a_failure_scenario_beside_a_nominal_one_is_a_finished_run_not_damage(
    tmp_path: Path, plugin_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Failure scenarios record two more metrics (recovery_time, n_failed) than the nominal one, so
    # a run's eval.csv has a different number of rows per scenario; that is what a finished run is.
    data = {
        **tiny_suite(seeds=(0,)),
        "scenarios": [
            {"name": "nominal"},
            {"name": "vanish", "env": {"failure_fraction": 0.3, "failure_step": 5, "failure_mode": "vanish"}},
        ],
    }
    suite_file = write_toml(tmp_path / "tiny.toml", data)
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(tmp_path), "--quiet"]) == 0
    root = tmp_path / "tiny"
    assert main(["report", str(root), "--quiet", "--no-plots"]) == 0
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(tmp_path), "--dry-run"]) == 0
    states = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert states and set(states) == {"finished"}
    raw = pd.read_csv(root / "raw.csv")
    assert set(raw.loc[raw["metric"] == "recovery_time", "scenario"]) == {"vanish"}
    assert not list(root.glob("runs/*/*/*.damaged-*"))


# ----------------------------------------------------------------------------- a killed driver
def _children(pid: int) -> set[int]:
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.add(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the workers through Linux's /proc")
def test_the_workers_of_a_killed_sweep_exit_with_it(tmp_path: Path, plugin_dir: Path) -> None:
    suite_file = write_toml(tmp_path / "tiny.toml", tiny_suite(delay=2.0, levels=2))
    process = subprocess.Popen(
        [sys.executable, "-m", "swarm_marl", "bench", str(suite_file), "--trust-code", "--results", str(tmp_path), "--jobs", "2", "-q"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        children: set[int] = set()
        while len(children) < 3:  # two workers and the resource tracker
            assert time.monotonic() < deadline, "the pool did not start"
            assert process.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.2)
            children = _children(process.pid)
        time.sleep(3.0)  # the workers are inside their runs
        children = _children(process.pid)
        assert len(children) >= 3 and process.poll() is None
        os.kill(process.pid, signal.SIGKILL)  # the driver alone, as `kill -KILL <pid>` does
        process.wait()
        deadline = time.monotonic() + 10
        while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [pid for pid in children if _alive(pid)], "workers outlived their driver"
    finally:
        try:
            os.killpg(process.pid, signal.SIGKILL)  # whatever is left of its process group
        except ProcessLookupError:
            pass
        process.wait()


# ----------------------------------------------------------------------------- one-line errors
def test_file_system_errors_are_one_line_naming_the_file(
    tmp_path: Path, plugin_dir: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    suite_file = write_toml(tmp_path / "tiny.toml", tiny_suite(seeds=(0,)))
    blocker = tmp_path / "file"
    blocker.write_text("a file where a folder should be")
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(blocker), "--quiet"]) == 1
    _one_line_error(capsys.readouterr().err, "Not a directory", str(blocker))

    from swarm_marl.benchmark import store

    def disk_full(root: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(store, "fsync_tree", disk_full)
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(tmp_path / "r"), "--quiet"]) == 1
    _one_line_error(capsys.readouterr().err, "No space left on device", "seed_0")
    assert finished_records(tmp_path / "r" / "tiny") == {}


def test_unreadable_suite_files_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.yaml").write_text("name: x\nseeds: [0, 1\nalgorithms:\n  - label: a\n")
    (tmp_path / "bad.toml").write_text('name = "x"\nseeds = [0,\n')
    for name, needle in (("bad.yaml", "is not valid YAML at line"), ("bad.toml", "is not valid TOML")):
        assert main(["bench", str(tmp_path / name), "--trust-code", "--results", str(tmp_path), "--dry-run"]) == 2
        _one_line_error(capsys.readouterr().err, str(tmp_path / name), needle)


def _sb3_policy(directory: Path) -> Path:
    from swarm_marl.algorithms import get_algorithm
    from swarm_marl.algorithms.common.sb3_policy import SB3Policy
    from swarm_marl.algorithms.policy_io import spaces_of

    algorithm = get_algorithm("ppo_shared")
    options = {"n_robots": 9, "max_cycles": 10}
    network = algorithm.build_policy(*spaces_of("decentralised", options))
    SB3Policy(network, "decentralised", algorithm="ppo_shared", hyperparameters={}, env_options=options).save(directory)
    return directory


def test_unreadable_weights_are_one_line_errors_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import torch

    policy = _sb3_policy(tmp_path / "policy")
    assert main(["eval", str(policy), "--episodes", "1"]) == 0
    capsys.readouterr()
    weights = policy / "weights.pt"
    data = weights.read_bytes()
    (tmp_path / "notes.txt").write_text("not a tensor file\n" * 50)
    torch.save({"policy": {"x": build_parser}}, tmp_path / "evil.pt")  # a function: a blocked global
    for make, needle in (
        (lambda: weights.write_bytes(data[: len(data) // 2]), "is not a whole tensor file"),
        (lambda: weights.symlink_to(tmp_path / "notes.txt"), "is not a whole tensor file"),
        (lambda: weights.write_bytes((tmp_path / "evil.pt").read_bytes()), "weights_only loading refuses"),
    ):
        weights.unlink()
        make()
        assert main(["eval", str(policy), "--episodes", "1"]) == 2
        _one_line_error(capsys.readouterr().err, str(weights), needle)


def test_loose_eval_input_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for command, flag, value in (
        ("eval", "--episodes", "0"),
        ("eval", "--episodes", "-3"),
        ("eval", "--eval-seed-base", "-5"),
        ("render", "--seed", "-1"),
        ("bench", "--max-runs", "-1"),
        ("bench", "--jobs", "0"),
    ):
        with pytest.raises(SystemExit) as caught:
            main([command, str(tmp_path), flag, value])
        assert caught.value.code == 2
        err = capsys.readouterr().err
        assert f"{value!r} is invalid: expected an integer >=" in err and "Traceback" not in err
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    text = capsys.readouterr().out
    assert "95% t-interval" in text and "%%" not in text


# ----------------------------------------------------------------------------- the bare protocol
BARE_PLUGIN = '''
"""An algorithm written from swarm_marl/api.py alone: it imports nothing from swarm_marl."""

import json
from pathlib import Path

import numpy as np


class BarePolicy:
    def __init__(self, level, setting):
        self.level, self.setting = float(level), setting

    def act(self, observations):
        return np.full((len(observations), 3), self.level, dtype=np.float32)

    def save(self, path):
        Path(path).mkdir(parents=True, exist_ok=True)
        (Path(path) / "level.json").write_text(json.dumps(self.level))  # its own file only, no policy.json


class Bare:
    name = "bare"

    def __init__(self, setting="decentralised", level=0.4):
        self.setting, self.level = setting, level

    def train(self, env_factory, total_steps, seed, callback=None):
        env = env_factory()
        env.reset(seed=seed)
        env.close()
        if callback is not None:
            callback.on_start(total_steps)
            callback.on_end(0)
        return BarePolicy(self.level, self.setting)

    def load_policy(self, path):
        return BarePolicy(json.loads((Path(path) / "level.json").read_text()), self.setting)
'''


def test_a_plug_in_implementing_only_the_two_protocols_runs_through_bench_eval_and_render(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plugin = tmp_path / "bare_plugin.py"
    plugin.write_text(BARE_PLUGIN)
    assert "swarm_marl" not in BARE_PLUGIN.split('"""', 2)[2]
    spec = f"{plugin}:Bare"
    data = {
        "name": "bare",
        "seeds": [0],
        "env": {"n_robots": 9, "max_cycles": 20},
        "algorithms": [
            {"label": "bare", "spec": spec, "steps": 0, "hyperparameters": {"level": 0.25}},
            {"label": "bare_c", "spec": spec, "steps": 0, "hyperparameters": {"setting": "centralised"}},
        ],
        "scenarios": [{"name": "nominal"}],
        "eval_episodes": 2,
        "snapshot_steps": [0, 20],
        "bootstrap_reps": 100,
    }
    suite_file = write_toml(tmp_path / "bare.toml", data)
    assert main(["bench", str(suite_file), "--trust-code", "--results", str(tmp_path), "--quiet"]) == 0
    root = tmp_path / "bare"
    raw = pd.read_csv(root / "raw.csv")
    assert set(raw["algorithm"]) == {"bare", "bare_c"} and len(raw) == 2 * 2 * len(set(raw["metric"]))
    policy = root / "runs" / "bare" / "default" / "seed_0" / "policy"
    metadata = json.loads((policy / "policy.json").read_text())  # written by the harness around level.json
    assert metadata["algorithm"] == spec and metadata["hyperparameters"] == {"level": 0.25}
    assert metadata["setting"] == "decentralised" and metadata["env_options"]["n_robots"] == 9
    assert sorted(p.name for p in policy.iterdir()) == ["level.json", "policy.json"]
    out = tmp_path / "eval.csv"
    assert main(["eval", str(policy), "--episodes", "2", "--out", str(out), "--trust-code"]) == 0
    evaluated = pd.read_csv(out).set_index(["episode", "metric"])["value"].sort_index()
    mine = raw[raw.algorithm == "bare"].set_index(["episode", "metric"])["value"].sort_index()
    pd.testing.assert_series_equal(evaluated, mine, check_names=False)
    gif = tmp_path / "bare.gif"
    assert main(["render", str(policy), "--trust-code", "-o", str(gif), "--every", "10", "-q"]) == 0
    assert gif.read_bytes()[:6] == b"GIF89a"
    assert main(["render", "--algorithm", spec, "--hp", "setting=\"centralised\"", "-o", str(gif), "-q"]) == 0
    capsys.readouterr()
