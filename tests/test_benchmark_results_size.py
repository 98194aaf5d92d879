"""The results-size rule (results/README.md): a run stores per-step traces as means over its
evaluation episodes plus the snapshots; folders written before the rule are compacted in place
(:func:`swarm_marl.benchmark.store.compact_run`) without changing a table, a plot or a run's status."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_benchmark_sweep import TINY_OUTPUTS, finished_records, plugin_dir, tiny_suite

from swarm_marl.benchmark import run_sweep, suite_from_mapping
from swarm_marl.benchmark.cli import main
from swarm_marl.benchmark.plan import plan_runs
from swarm_marl.benchmark.protocol import TRACE_KEYS
from swarm_marl.benchmark.stats import column_means
from swarm_marl.benchmark.store import TRACES_FILE, compact_run, run_status

__all__ = ["plugin_dir"]

def _arrays(run_dir: Path) -> dict[str, np.ndarray]:
    with np.load(run_dir / TRACES_FILE) as data:
        return {key: data[key] for key in data.files}


def _outputs(root: Path) -> dict[str, bytes]:
    return {name: (root / name).read_bytes() for name in TINY_OUTPUTS}


def test_old_folders_compact_to_what_a_new_run_stores_and_report_the_same(
    tmp_path: Path, plugin_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    suite = suite_from_mapping(tiny_suite())
    # A sweep as written before the rule: every episode's trace kept.
    with monkeypatch.context() as patch:
        patch.setattr("swarm_marl.benchmark.rows.compact_traces", dict)
        run_sweep(suite, tmp_path / "old", quiet=True)
    run_sweep(suite, tmp_path / "new", quiet=True)
    old, new = tmp_path / "old" / "tiny", tmp_path / "new" / "tiny"
    plan = plan_runs(suite)
    reported = _outputs(old)
    records = finished_records(old)

    sample = old / plan[0].path
    assert _arrays(sample)["nominal/polarisation"].shape == (2, 21)  # episodes x steps
    for spec in plan:
        assert compact_run(old / spec.path)
        assert run_status(old, spec) == "finished"
        compacted, written = _arrays(old / spec.path), _arrays(new / spec.path)
        assert compacted.keys() == written.keys()
        for key in compacted:
            np.testing.assert_array_equal(compacted[key], written[key], err_msg=key)
        evaluated = [s.name for s in spec.scenarios if s.skip_reason is None]
        assert {f"{s}/{k}_mean" for s in evaluated for k in TRACE_KEYS} <= set(compacted)
        assert not {f"{s}/{k}" for s in evaluated for k in TRACE_KEYS} & set(compacted)
        assert not compact_run(old / spec.path)  # a compact folder is left alone

    # Only the traces' digest changed in run.json; the report rebuilds the same bytes, plots included.
    after = finished_records(old)
    assert after.keys() == records.keys() and all(after[k] != records[k] for k in records)
    for name in TINY_OUTPUTS:
        (old / name).unlink()
    assert main(["report", str(old), "--quiet"]) == 0
    assert _outputs(old) == reported


def test_the_stored_mean_is_the_mean_over_episodes_of_the_full_trace(tmp_path: Path, plugin_dir: Path) -> None:
    suite = suite_from_mapping(tiny_suite(seeds=(0,)))
    run_sweep(suite, tmp_path, quiet=True, report=False)
    spec = plan_runs(suite)[0]
    run_dir = tmp_path / "tiny" / spec.path
    stored = _arrays(run_dir)
    # The evaluation's own per-episode traces (NaN after an early end) give the stored means.
    from swarm_marl.algorithms import load_policy
    from swarm_marl.benchmark.protocol import evaluate_policy

    scenario = spec.scenarios[0]
    evaluation = evaluate_policy(
        lambda: load_policy(run_dir / "policy", trust_code=True), scenario.options, spec.eval_seeds
    )
    for key in TRACE_KEYS:
        np.testing.assert_array_equal(stored[f"{scenario.name}/{key}_mean"], column_means(evaluation.traces[key]))
