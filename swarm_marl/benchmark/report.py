"""Tables from the finished runs of a results folder: raw rows, curves, runtimes, summaries, export.

Everything here is derived from the run folders alone (``swarm-marl report`` rebuilds it at any time).
:func:`build_report` reads and checks every run folder first (:mod:`swarm_marl.benchmark.collect`): if
any is damaged, :class:`~swarm_marl.benchmark.collect.DamagedRunsError` names them all and nothing is
written. The tables are then built in memory (:mod:`~swarm_marl.benchmark.scores`,
:mod:`~swarm_marl.benchmark.markdown`, :mod:`~swarm_marl.benchmark.marl_eval`) and each file written
atomically, so a report killed half-way leaves complete files. The names of those modules that this
one held before they were split out are importable from here too (``__all__``).

Files (under ``results/<suite>/``):

* ``raw.csv``: one row per (run, scenario, evaluation episode, metric): columns
  :data:`~swarm_marl.benchmark.rows.RAW_COLUMNS`.
* ``learning_curves.csv``: one row per training episode: :data:`~swarm_marl.benchmark.rows.CURVE_COLUMNS`.
* ``runtime.csv``: one row per run: wall-clock of training and evaluation, env steps, env steps/s,
  ``group_size`` (seeds trained together in one ``train_seeds`` call; the training time is the
  group's wall-clock, so divide by it for the cost per seed).
* ``summary.csv``: per algorithm, training condition, scenario and metric: ``n_seeds`` (seeds with a
  finite score), ``n_episodes`` (finite episode values) of ``episodes_total``, the mean across seeds
  with its t-interval, and the IQM across seeds with its stratified-bootstrap interval. A seed's
  score is the mean over its evaluation episodes (NaN episodes, e.g. a time to order never
  reached, left out). Raw values: nothing is normalised.
* ``summary.md``: the same for the headline metrics, the algorithms' budgets, what was not
  evaluated and why, and the runtimes.
* ``aggregate.csv``: per algorithm and training condition, the IQM over (seeds x scenarios) with
  stratified-bootstrap intervals (scenarios as strata; see
  :func:`~swarm_marl.benchmark.scores.aggregate_over_scenarios`).
* ``marl_eval.json``: the evaluation episodes in marl-eval's raw-data format, the complete block
  its tools accept (see :func:`~swarm_marl.benchmark.marl_eval.marl_eval_export`).
* ``plots/*.png``: see :mod:`swarm_marl.benchmark.plots`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from swarm_marl.benchmark.collect import (
    MANIFEST_FILE,
    RUNTIME_COLUMNS,
    Collected,
    DamagedRunsError,
    collect,
    read_manifest,
    suite_of,
)
from swarm_marl.benchmark.io import SweepLock, atomic_write_csv, atomic_write_json, atomic_write_text
from swarm_marl.benchmark.markdown import HEADLINE_METRICS, aggregate_markdown, marl_eval_markdown, summary_markdown
from swarm_marl.benchmark.marl_eval import marl_eval_environment, marl_eval_export, marl_eval_left_out
from swarm_marl.benchmark.plan import RunSpec, plan_runs
from swarm_marl.benchmark.scores import (
    AGGREGATE_COLUMNS,
    GROUP_KEYS,
    SUMMARY_COLUMNS,
    aggregate_over_scenarios,
    seed_scores,
    summarise,
)
from swarm_marl.benchmark.suites import Suite

__all__ = [
    "AGGREGATE_COLUMNS",
    "GROUP_KEYS",
    "HEADLINE_METRICS",
    "MANIFEST_FILE",
    "RUNTIME_COLUMNS",
    "SUMMARY_COLUMNS",
    "Collected",
    "DamagedRunsError",
    "aggregate_over_scenarios",
    "build_report",
    "collect",
    "marl_eval_environment",
    "marl_eval_export",
    "marl_eval_left_out",
    "read_manifest",
    "seed_scores",
    "suite_of",
    "summarise",
    "summary_markdown",
]


def build_report(
    root: str | Path,
    suite: Suite | None = None,
    plan: Sequence[RunSpec] | None = None,
    quiet: bool = False,
    plots: bool = True,
    lock: bool = False,
) -> Collected:
    """Rebuild every table and plot of ``root`` from its finished runs. ``suite`` defaults to the
    one in the manifest; pass ``lock=True`` when no sweep holds the folder's lock already."""
    root = Path(root)
    if lock:
        with SweepLock(root):
            return build_report(root, suite, plan, quiet=quiet, plots=plots, lock=False)
    suite = suite or suite_of(root)
    plan = list(plan) if plan is not None else plan_runs(suite)
    collected = collect(root, plan)
    # Everything is computed before the first file is written.
    summary = summarise(collected.raw, suite.confidence, suite.bootstrap_reps, suite.bootstrap_seed)
    aggregate = aggregate_over_scenarios(collected.raw, suite.confidence, suite.bootstrap_reps, suite.bootstrap_seed)
    export = marl_eval_export(collected)
    markdown = (
        summary_markdown(suite, plan, collected, summary)
        + aggregate_markdown(suite, aggregate)
        + marl_eval_markdown(collected, export)
    )
    atomic_write_csv(root / "raw.csv", collected.raw)
    atomic_write_csv(root / "learning_curves.csv", collected.curves)
    atomic_write_csv(root / "runtime.csv", collected.runtime)
    atomic_write_csv(root / "summary.csv", summary)
    atomic_write_csv(root / "aggregate.csv", aggregate)
    atomic_write_text(root / "summary.md", markdown + "\n")
    # Key order matters to marl-eval (it reads a run's last key as its absolute metrics).
    atomic_write_json(root / "marl_eval.json", export, sort_keys=False)
    if plots:
        from swarm_marl.benchmark.plots import write_plots

        write_plots(root, suite, collected)
    if not quiet:
        import sys

        print(
            f"wrote {root}/summary.md, summary.csv, raw.csv, learning_curves.csv, runtime.csv, marl_eval.json"
            + (", plots/" if plots else "")
            + f" ({len(collected.finished)} of {len(plan)} runs finished)",
            file=sys.stderr,
        )
    return collected
