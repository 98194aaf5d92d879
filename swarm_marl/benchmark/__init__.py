"""The benchmark harness: suites, the held-out evaluation protocol, resumable sweeps, tables, plots.

Command line: ``swarm-marl bench quick`` writes ``runs/quick/``; ``swarm-marl compare runs/quick``
sets it beside the committed ``results/quick/`` (see :mod:`swarm_marl.benchmark.cli`). From Python::

    from swarm_marl.benchmark import load_suite, run_sweep

    suite = load_suite("quick", overrides=[("seeds", [0])])
    result = run_sweep(suite, "runs", jobs=2)
    print(result.root / "summary.md")

Modules: :mod:`~swarm_marl.benchmark.suites` (suite definitions and files),
:mod:`~swarm_marl.benchmark.protocol` (initial states, applicability, the evaluation episodes; the seed
rules it follows are :mod:`swarm_marl.seeding`'s),
:mod:`~swarm_marl.benchmark.plan` (the runs of a suite), :mod:`~swarm_marl.benchmark.execute` (one run's
training and evaluation), :mod:`~swarm_marl.benchmark.rows` (what a run yields, as rows),
:mod:`~swarm_marl.benchmark.store` (run folders on disk: write, read back, check, reuse), :mod:`~swarm_marl.benchmark.executors`
(local processes, Ray), :mod:`~swarm_marl.benchmark.sweep` (resume, manifest),
:mod:`~swarm_marl.benchmark.report` (rebuild a folder's outputs: the tables and
:mod:`~swarm_marl.benchmark.plots`), :mod:`~swarm_marl.benchmark.collect` (a results folder read
back), :mod:`~swarm_marl.benchmark.scores` (scores across seeds: summary and aggregate tables),
:mod:`~swarm_marl.benchmark.markdown` (summary.md), :mod:`~swarm_marl.benchmark.compare` (a folder beside
the committed results), :mod:`~swarm_marl.benchmark.marl_eval` (the
marl-eval export), :mod:`~swarm_marl.benchmark.stats` (mean CI, IQM, stratified bootstrap),
:mod:`~swarm_marl.benchmark.render` (GIF / MP4), :mod:`~swarm_marl.benchmark.io` (atomic files).
"""

from swarm_marl.benchmark.collect import suite_of
from swarm_marl.benchmark.execute import execute_run
from swarm_marl.benchmark.marl_eval import marl_eval_export
from swarm_marl.benchmark.plan import RunSpec, plan_runs
from swarm_marl.benchmark.protocol import applicability, evaluate_policy, initial_states
from swarm_marl.benchmark.report import build_report
from swarm_marl.benchmark.rows import CURVE_COLUMNS, RAW_COLUMNS
from swarm_marl.benchmark.scores import summarise
from swarm_marl.benchmark.stats import iqm, mean_ci, stratified_bootstrap_ci
from swarm_marl.benchmark.suites import (
    BUILTIN_SUITES,
    AlgorithmEntry,
    Condition,
    Suite,
    builtin_suite,
    load_suite,
    suite_from_mapping,
)
from swarm_marl.benchmark.sweep import SweepResult, run_sweep
from swarm_marl.seeding import DERIVED_SEED_SPAN, check_seeds_disjoint, evaluation_seeds

__all__ = [
    "BUILTIN_SUITES",
    "CURVE_COLUMNS",
    "DERIVED_SEED_SPAN",
    "RAW_COLUMNS",
    "AlgorithmEntry",
    "Condition",
    "RunSpec",
    "Suite",
    "SweepResult",
    "applicability",
    "build_report",
    "builtin_suite",
    "check_seeds_disjoint",
    "evaluate_policy",
    "evaluation_seeds",
    "execute_run",
    "initial_states",
    "iqm",
    "load_suite",
    "marl_eval_export",
    "mean_ci",
    "plan_runs",
    "run_sweep",
    "stratified_bootstrap_ci",
    "suite_from_mapping",
    "suite_of",
    "summarise",
]
