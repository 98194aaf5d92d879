"""The evaluation episodes in marl-eval's raw-data JSON format (``marl_eval.json``).

See :func:`marl_eval_export` for the mapping of runs to marl-eval's environment, task, algorithm and
run names, and for which cells the export leaves out (:func:`marl_eval_left_out` names them). The
environment is the evaluated task's marl-eval name (``task.ids.marl_eval``: ``"aes_flock_v0"``,
``"aes_flock_v1"``, ...; :func:`marl_eval_environment`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from swarm_marl.benchmark.collect import Collected
from swarm_marl.config import CONFIG_DEFAULTS
from swarm_marl.rollout import EPISODE_METRICS
from swarm_marl.tasks import get_task


def marl_eval_environment(task: str) -> str:
    """marl-eval's environment name of the task ``task`` (its ``ids.marl_eval``, e.g. ``"aes_flock_v1"``)."""
    return get_task(task).ids.marl_eval


def marl_eval_export(collected: Collected) -> dict[str, Any]:
    """The evaluation episodes in marl-eval's raw-data JSON layout, as a block its tools accept.

    Mapping: environment: the evaluated task's (:func:`marl_eval_environment`, ``"aes_flock_v0"`` on
    task v0); task ``"<train>-<scenario>"`` (lower case, as marl-eval
    lower-cases tasks); algorithm: the suite's label; run ``"seed_<seed>"`` (as marl-eval's own
    JsonLogger names runs); one logging step ``"step_0"`` holding ``step_count`` = env steps trained,
    ``elapsed_time`` = training seconds and every metric as the list of its evaluation-episode
    values; ``"absolute_metrics"`` (the last key of the run, where marl-eval looks) holds the same
    metrics and ``elapsed_time`` (marl-eval's ``DiagnoseData`` asks every step for the same keys
    apart from ``step_count``), since the benchmark evaluates the final policy only.
    ``time_to_order`` is NaN when the swarm never orders, which JSON cannot hold, so it is exported
    as ``time_to_order_censored``: the step, or the episode length when never reached. Other
    non-finite values become ``null``.

    marl-eval's ``data_process_pipeline`` and ``create_matrices_for_rliable`` need every task of an
    environment to hold the same algorithms, each with the same runs. So each environment's block
    holds the tasks evaluated for every algorithm evaluated there, and in them the seeds finished by
    every one of those algorithms; the other cells (centralised policies at another N, seeds still
    running) are left out here, and :func:`marl_eval_left_out` names them (summary.md lists them).
    ``raw.csv`` holds everything. With no results, the default task's environment holds nothing.
    """
    environments = _marl_eval_cells(collected) or {marl_eval_environment(CONFIG_DEFAULTS["task"]): {}}
    return {environment: _complete_block(cells) for environment, cells in environments.items()}


def _complete_block(cells: dict[str, dict[str, dict[str, dict[str, Any]]]]) -> dict[str, Any]:
    """The tasks of one environment that hold every algorithm, each with the seeds every algorithm finished."""
    algorithms = {label for task in cells.values() for label in task}
    complete = [task for task, by_label in cells.items() if set(by_label) == algorithms]
    seed_sets = [set(runs) for task in complete for runs in cells[task].values()]
    seeds = sorted(set.intersection(*seed_sets), key=lambda run: int(run.split("_")[1])) if seed_sets else []
    if not seeds:
        return {}
    return {task: {label: {run: cells[task][label][run] for run in seeds} for label in sorted(cells[task])}
            for task in complete}


def marl_eval_left_out(collected: Collected, export: Mapping[str, Any]) -> list[tuple[str, str, str, str]]:
    """The (environment, task, algorithm, run) cells of the results that ``export``
    (:func:`marl_eval_export`) leaves out."""
    left_out = []
    for environment, cells in _marl_eval_cells(collected).items():
        kept = export.get(environment, {})
        for task, by_label in cells.items():
            for label, runs in by_label.items():
                left_out += [(environment, task, label, run) for run in runs if run not in kept.get(task, {}).get(label, {})]
    return sorted(left_out)


def _marl_eval_names(train: str, scenario: str, seed: Any) -> tuple[str, str]:
    """marl-eval's task and run names of a (train, scenario, seed) cell."""
    return f"{train}-{scenario}".lower(), f"seed_{int(seed)}"


def _evaluated_tasks(collected: Collected) -> dict[tuple[str, str, str], str]:
    """The task evaluated in each (algorithm, train, scenario) of the finished runs."""
    return {
        (spec.label, spec.train, scenario.name): str(scenario.options.get("task", CONFIG_DEFAULTS["task"]))
        for spec, _ in collected.finished
        for scenario in spec.scenarios
    }


def _marl_eval_cells(collected: Collected) -> dict[str, dict[str, dict[str, dict[str, dict[str, Any]]]]]:
    """environment -> task -> algorithm -> run -> {"step_0": ..., "absolute_metrics": ...} for every
    evaluated cell."""
    cells: dict[str, dict[str, dict[str, dict[str, dict[str, Any]]]]] = {}
    if collected.raw.empty:
        return cells
    runtime = {(r.algorithm, r.train, int(r.seed)): r for r in collected.runtime.itertuples()}
    tasks = _evaluated_tasks(collected)
    for (label, train, scenario, seed), group in collected.raw.groupby(
        ["algorithm", "train", "scenario", "seed"], sort=True
    ):
        wide = group.pivot_table(
            index="episode", columns="metric", values="value", aggfunc="first", dropna=False
        ).sort_index()
        metrics: dict[str, Any] = {}
        for metric in EPISODE_METRICS:
            if metric not in wide:
                continue
            values = wide[metric].to_numpy(dtype=float)
            if metric == "time_to_order":
                lengths = wide["length"].to_numpy(dtype=float)
                values = np.where(np.isfinite(values), values, lengths)
                metric = "time_to_order_censored"
            metrics[metric] = [float(v) if math.isfinite(v) else None for v in values]
        info = runtime.get((label, train, int(seed)))
        metrics["elapsed_time"] = float(info.train_seconds) if info is not None else 0.0
        task, run = _marl_eval_names(train, scenario, seed)
        environment = marl_eval_environment(tasks.get((str(label), str(train), str(scenario)), CONFIG_DEFAULTS["task"]))
        cells.setdefault(environment, {}).setdefault(task, {}).setdefault(str(label), {})[run] = {
            "step_0": {"step_count": int(info.env_steps) if info is not None else 0, **metrics},
            "absolute_metrics": {key: copy.copy(values) for key, values in metrics.items()},
        }
    return cells
