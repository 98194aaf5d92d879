"""The benchmark harness: suites, the held-out evaluation protocol, resumable sweeps, tables, plots.

Command line: ``swarm-marl bench quick`` (see :mod:`swarm_marl.benchmark.cli`). From Python::

    from swarm_marl.benchmark import load_suite, run_sweep

    suite = load_suite("quick", overrides=[("seeds", [0])])
    result = run_sweep(suite, "results", jobs=2)
    print(result.root / "summary.md")

Modules: :mod:`~swarm_marl.benchmark.suites` (suite definitions and files),
:mod:`~swarm_marl.benchmark.protocol` (initial states, applicability, the evaluation episodes; the seed
rules it follows are :mod:`swarm_marl.seeding`'s),
:mod:`~swarm_marl.benchmark.runs` (one run: plan, execute, store), :mod:`~swarm_marl.benchmark.executors`
(local processes, Ray), :mod:`~swarm_marl.benchmark.sweep` (resume, manifest),
:mod:`~swarm_marl.benchmark.report` and :mod:`~swarm_marl.benchmark.plots` (outputs),
:mod:`~swarm_marl.benchmark.stats` (mean CI, IQM, stratified bootstrap),
:mod:`~swarm_marl.benchmark.render` (GIF / MP4), :mod:`~swarm_marl.benchmark.io` (atomic files).
"""

from swarm_marl.benchmark.protocol import applicability, evaluate_policy, initial_states
from swarm_marl.benchmark.report import build_report, marl_eval_export, suite_of, summarise
from swarm_marl.benchmark.runs import CURVE_COLUMNS, RAW_COLUMNS, RunSpec, execute_run, plan_runs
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
