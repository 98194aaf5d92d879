"""Tables from the finished runs of a results folder: raw rows, curves, runtimes, summaries, export.

Everything here is derived from the run folders alone (``swarm-marl report`` rebuilds it at any time).
Every run folder is read and checked first (:func:`swarm_marl.benchmark.runs.read_run`): if any is
damaged, :class:`DamagedRunsError` names them all and nothing is written. The tables are then built
in memory and each file written atomically, so a report killed half-way leaves complete files.

Files (under ``results/<suite>/``):

* ``raw.csv``: one row per (run, scenario, evaluation episode, metric): columns
  :data:`~swarm_marl.benchmark.runs.RAW_COLUMNS`.
* ``learning_curves.csv``: one row per training episode: :data:`~swarm_marl.benchmark.runs.CURVE_COLUMNS`.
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
  stratified-bootstrap intervals (scenarios as strata; see :func:`aggregate_over_scenarios`).
* ``marl_eval.json``: the evaluation episodes in marl-eval's raw-data format, the complete block
  its tools accept (see :func:`marl_eval_export`).
* ``plots/*.png``: see :mod:`swarm_marl.benchmark.plots`.
"""

from __future__ import annotations

import copy
import json
import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from swarm_marl.benchmark.io import SweepLock, atomic_write_csv, atomic_write_json, atomic_write_text
from swarm_marl.benchmark.runs import (
    CURVE_COLUMNS,
    RAW_COLUMNS,
    DamagedRunError,
    RunSpec,
    failure_file,
    plan_runs,
    read_run,
)
from swarm_marl.benchmark.stats import iqm, mean_ci, stratified_bootstrap_ci
from swarm_marl.benchmark.suites import Suite, suite_from_mapping
from swarm_marl.rollout import EPISODE_METRICS, FAILURE_METRICS

GROUP_KEYS = ["algorithm", "setting", "train", "scenario"]
SUMMARY_COLUMNS = [
    *GROUP_KEYS,
    "metric",
    "n_seeds",
    "n_episodes",
    "episodes_total",
    "mean",
    "ci_low",
    "ci_high",
    "iqm",
    "iqm_low",
    "iqm_high",
]
RUNTIME_COLUMNS = [
    "suite",
    "algorithm",
    "setting",
    "train",
    "seed",
    "env_steps",
    "training_episodes",
    "train_seconds",
    "eval_seconds",
    "env_steps_per_second",
    "group_size",
    "host",
    "started",
    "finished",
    "package_version",
    "git_commit",
    "training_reused_from",
]
#: Headline metrics of summary.md, with their column titles.
HEADLINE_METRICS = {
    "last100_polarisation": "polarisation, last 100 steps",
    "final_polarisation": "final polarisation",
    "final_mean_force_unit": "final F at k = 1",
    "mean_abs_strain": "mean abs strain",
    "time_to_order": "time to order",
    "return": "return",
    "diverged": "diverged",
}
MARL_EVAL_ENVIRONMENT = "aes_flock_v0"
MANIFEST_FILE = "manifest.json"


def read_manifest(root: str | Path) -> dict[str, Any]:
    """The ``manifest.json`` of a results folder (see :mod:`swarm_marl.benchmark.sweep`)."""
    file = Path(root) / MANIFEST_FILE
    if not file.is_file():
        raise FileNotFoundError(f"{file} does not exist: {root} holds no swarm-marl results")
    return json.loads(file.read_text(encoding="utf-8"))


def suite_of(root: str | Path) -> Suite:
    """The suite recorded in a results folder's manifest."""
    return suite_from_mapping(read_manifest(root)["suite"], f"{Path(root) / MANIFEST_FILE}")


@dataclass
class Collected:
    """The finished runs of a results folder, read back."""

    finished: list[tuple[RunSpec, dict[str, Any]]] = field(default_factory=list)
    pending: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    """Pending runs whose last attempt failed (traceback in ``failures/``)."""
    raw: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=list(RAW_COLUMNS)))
    curves: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=list(CURVE_COLUMNS)))
    runtime: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=RUNTIME_COLUMNS))


class DamagedRunsError(RuntimeError):
    """Run folders of a results folder that exist but are not whole finished runs: the report
    writes nothing from them (``swarm-marl bench`` moves them aside and runs them again)."""

    def __init__(self, root: Path, damaged: Sequence[DamagedRunError]) -> None:
        self.damaged = list(damaged)
        names = "; ".join(f"{error.run_dir.relative_to(root)}: {error.reason}" for error in self.damaged)
        super().__init__(
            f"{len(self.damaged)} damaged run folder(s) in {root}, nothing written: {names} "
            "(rerun swarm-marl bench to set them aside and redo them)"
        )


def collect(root: Path, plan: Sequence[RunSpec]) -> Collected:
    """Read every finished run of ``plan`` (same fingerprint) under ``root``; raise
    :class:`DamagedRunsError` naming every damaged run folder of the plan."""
    collected = Collected()
    raws, curves, runtimes = [], [], []
    damaged: list[DamagedRunError] = []
    for spec in plan:
        try:
            run = read_run(root / spec.path)
        except FileNotFoundError:
            run = None
        except DamagedRunError as error:
            damaged.append(error)
            continue
        if run is None or run.record["fingerprint"] != spec.fingerprint:
            collected.pending.append(spec.run_id)
            if failure_file(root, spec).is_file():
                collected.failed.append(spec.run_id)
            continue
        record = run.record
        collected.finished.append((spec, record))
        raws.append(run.eval)
        if not run.curve.empty:
            curves.append(run.curve)
        runtimes.append(
            {
                "suite": spec.suite,
                "algorithm": spec.label,
                "setting": spec.setting,
                "train": spec.train,
                "seed": spec.seed,
                **{key: record.get(key) for key in RUNTIME_COLUMNS[5:-1]},
                "group_size": record.get("group_size") or 1,  # runs stored before seed groups: 1
                # the source run's folder, when the policy was trained in another results folder
                "training_reused_from": (record.get("training_reused_from") or {}).get("run", ""),
            }
        )
    if damaged:
        raise DamagedRunsError(root, damaged)
    if raws:
        collected.raw = pd.concat(raws, ignore_index=True)[list(RAW_COLUMNS)]
    if curves:
        collected.curves = pd.concat(curves, ignore_index=True)[list(CURVE_COLUMNS)]
    if runtimes:
        collected.runtime = pd.DataFrame(runtimes, columns=RUNTIME_COLUMNS)
    return collected


def _group_rng(seed: int, key: tuple[Any, ...]) -> np.random.Generator:
    """The bootstrap generator of one summary row: from the suite's seed and the row's key, so a
    row's interval does not change when other rows are added."""
    return np.random.default_rng([seed, zlib.crc32(repr(key).encode())])


def seed_scores(raw: pd.DataFrame) -> pd.DataFrame:
    """Per (group, metric, seed): the mean over finite episode values, their count and the total."""
    frame = raw.assign(finite=np.isfinite(raw["value"].astype(float)))
    grouped = frame.groupby([*GROUP_KEYS, "metric", "seed"], sort=True)
    return grouped.agg(
        score=("value", lambda v: float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")),
        n_episodes=("finite", "sum"),
        episodes_total=("value", "size"),
    ).reset_index()


def summarise(raw: pd.DataFrame, confidence: float = 0.95, reps: int = 10_000, seed: int = 0) -> pd.DataFrame:
    """The summary table (:data:`SUMMARY_COLUMNS`) of raw per-episode rows."""
    if raw.empty:
        return pd.DataFrame(columns=SUMMARY_COLUMNS)
    per_seed = seed_scores(raw)
    rows = []
    for key, group in per_seed.groupby([*GROUP_KEYS, "metric"], sort=True):
        scores = group["score"].to_numpy(dtype=float)
        finite = scores[np.isfinite(scores)]
        mean, low, high = mean_ci(finite, confidence)
        if finite.size:
            centre = float(iqm(finite))
            iqm_low, iqm_high = stratified_bootstrap_ci(
                finite[:, None], _group_rng(seed, key), reps=reps, confidence=confidence
            )
        else:
            centre, iqm_low, iqm_high = float("nan"), float("nan"), float("nan")
        rows.append(
            [
                *key,
                int(finite.size),
                int(group["n_episodes"].sum()),
                int(group["episodes_total"].sum()),
                mean,
                low,
                high,
                centre,
                iqm_low,
                iqm_high,
            ]
        )
    summary = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
    order = {name: index for index, name in enumerate(EPISODE_METRICS + FAILURE_METRICS)}
    summary["_order"] = summary["metric"].map(order).fillna(len(order))
    return (
        summary.sort_values(["train", "scenario", "algorithm", "_order"]).drop(columns="_order").reset_index(drop=True)
    )


AGGREGATE_COLUMNS = [
    "algorithm",
    "setting",
    "train",
    "scenarios",
    "metric",
    "n_seeds",
    "n_scenarios",
    "mean",
    "iqm",
    "iqm_low",
    "iqm_high",
]


def aggregate_over_scenarios(
    raw: pd.DataFrame, confidence: float = 0.95, reps: int = 10_000, seed: int = 0
) -> pd.DataFrame:
    """Per algorithm, training condition and metric: the IQM over (seeds x scenarios) with rliable's
    stratified-bootstrap interval, the scenarios being the strata (:data:`AGGREGATE_COLUMNS`).

    Only the scenarios evaluated for every algorithm of the training condition count (the same
    tasks for every method, as rliable requires), and only when there are 2 or more of them; an
    algorithm's seeds are those with a finite score in all of them. Raw values, not normalised.
    """
    if raw.empty:
        return pd.DataFrame(columns=AGGREGATE_COLUMNS)
    per_seed = seed_scores(raw)
    rows = []
    for train, part in per_seed.groupby("train", sort=True):
        algorithms = set(part["algorithm"])
        scenarios = sorted(
            scenario for scenario, cell in part.groupby("scenario") if set(cell["algorithm"]) == algorithms
        )
        if len(scenarios) < 2:
            continue
        block = part[part["scenario"].isin(scenarios)]
        for (label, setting, metric), group in block.groupby(["algorithm", "setting", "metric"], sort=True):
            matrix = group.pivot_table(index="seed", columns="scenario", values="score", aggfunc="first")
            matrix = matrix.reindex(columns=scenarios).dropna(axis=0, how="any")
            scores = matrix.to_numpy(dtype=float)
            key = (label, setting, train, "+".join(scenarios), metric)
            if scores.size:
                low, high = stratified_bootstrap_ci(scores, _group_rng(seed, key), reps=reps, confidence=confidence)
                centre, mean = float(iqm(scores)), float(scores.mean())
            else:
                low = high = centre = mean = float("nan")
            rows.append([*key, int(scores.shape[0]), len(scenarios), mean, centre, low, high])
    return pd.DataFrame(rows, columns=AGGREGATE_COLUMNS)


# ----------------------------------------------------------------------------- markdown
def _number(value: float) -> str:
    if value is None or not math.isfinite(value):
        return "–"
    magnitude = abs(value)
    if magnitude != 0 and (magnitude >= 1e4 or magnitude < 1e-3):
        return f"{value:.2e}"
    if magnitude >= 100:
        return f"{value:.1f}"
    return f"{value:.3f}"


def _interval(centre: float, low: float, high: float) -> str:
    if not math.isfinite(low) or not math.isfinite(high):
        return _number(centre)
    return f"{_number(centre)} [{_number(low)}, {_number(high)}]"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(cell).replace("|", "\\|") for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def summary_markdown(suite: Suite, plan: Sequence[RunSpec], collected: Collected, summary: pd.DataFrame) -> str:
    """summary.md: headline metrics per training condition and scenario, budgets, skips, runtimes."""
    lines = [f"# Benchmark suite `{suite.name}`", ""]
    if suite.description:
        lines += [suite.description, ""]
    finished_ids = {spec.run_id for spec, _ in collected.finished}
    commits = sorted(set(collected.raw["git_commit"].astype(str))) if not collected.raw.empty else []
    versions = sorted(set(collected.raw["package_version"].astype(str))) if not collected.raw.empty else []
    lines += [
        f"Runs finished: **{len(finished_ids)} of {len(plan)}**"
        + (
            f" (pending: {', '.join(collected.pending[:12])}{' ...' if len(collected.pending) > 12 else ''})"
            if collected.pending
            else ""
        )
        + "."
        + (
            f" Failed at their last attempt (tracebacks in `failures/`): {', '.join(collected.failed)}."
            if collected.failed
            else ""
        ),
        f"swarm_marl {', '.join(versions) or '–'}; git commit(s) {', '.join(f'`{c}`' for c in commits) or '–'}.",
        "",
        (f"Protocol: each trained policy is evaluated for {suite.eval_episodes} episodes per scenario, from "
        f"`reset(seed)` with seeds {suite.eval_seeds[0]}..{suite.eval_seeds[-1]}, disjoint from the training "
        f"seeds {list(suite.seeds)}; every method starts from the same initial states. A seed's score is the "
        f"mean over its episodes; tables give the mean across seeds with a {suite.confidence:.0%} t-interval, "
        f"and the interquartile mean (IQM) with a {suite.confidence:.0%} stratified-bootstrap percentile "
        f"interval ({suite.bootstrap_reps} resamples), as rliable does. Raw values, not normalised. "
        f"`seeds` is how many seeds a row holds; time to order averages the episodes that reached "
        f"polarisation 0.95 for good (`episodes` says how many of all). "
        f"Full statistics of every metric: `summary.csv`."),
        "",
        "## Algorithms",
        "",
    ]
    specs_by_label: dict[str, RunSpec] = {}
    for spec in plan:
        specs_by_label.setdefault(spec.label, spec)
    algorithm_rows = []
    for entry in suite.algorithms:
        spec = specs_by_label[entry.label]
        budget = f"{entry.episodes} episodes ({spec.total_steps})" if entry.episodes is not None else f"{entry.steps}"
        env = ", ".join(f"{k}={v}" for k, v in entry.env.items()) or "–"
        hyper = ", ".join(f"{k}={v}" for k, v in entry.hyperparameters.items()) or "–"
        algorithm_rows.append([f"`{entry.label}`", f"`{entry.spec}`", spec.setting, budget, env, hyper])
    lines += [
        _table(
            ["algorithm", "spec", "setting", "budget (env steps)", "env options", "hyperparameters"], algorithm_rows
        ),
        "",
    ]
    condition_rows = [
        [c.name, ", ".join(f"{k}={v}" for k, v in {**suite.env, **c.env}.items()) or "defaults"]
        for c in suite.train
    ]
    lines += ["Training conditions:", "", _table(["train", "env options"], condition_rows), ""]
    scenario_rows = [
        [s.name, ", ".join(f"{k}={v}" for k, v in s.env.items()) or "the training env"] for s in suite.scenarios
    ]
    lines += [
        "Evaluation scenarios (on top of the training env):",
        "",
        _table(["scenario", "env options"], scenario_rows),
        "",
    ]

    for condition in suite.train:
        for scenario in suite.scenarios:
            part = summary[(summary["train"] == condition.name) & (summary["scenario"] == scenario.name)]
            lines += [f"## Trained in `{condition.name}`, evaluated on `{scenario.name}`", ""]
            if part.empty:
                lines += ["No finished run has been evaluated here yet.", ""]
                continue
            metrics = [m for m in HEADLINE_METRICS if m in set(part["metric"])]
            for title, (centre, low, high) in (
                ("Mean across seeds [95% CI]", ("mean", "ci_low", "ci_high")),
                ("IQM across seeds [95% stratified-bootstrap CI]", ("iqm", "iqm_low", "iqm_high")),
            ):
                rows = []
                for label in [e.label for e in suite.algorithms]:
                    mine = part[part["algorithm"] == label].set_index("metric")
                    if mine.empty:
                        continue
                    first = mine.iloc[0]
                    cells = [f"`{label}`", str(first["setting"]), str(int(mine["n_seeds"].max()))]
                    for metric in metrics:
                        if metric in mine.index:
                            row = mine.loc[metric]
                            cell = _interval(row[centre], row[low], row[high])
                            if metric == "time_to_order":
                                cell += f" ({int(row['n_episodes'])}/{int(row['episodes_total'])} ep.)"
                            cells.append(cell)
                        else:
                            cells.append("–")
                    rows.append(cells)
                lines += [
                    f"{title}:",
                    "",
                    _table(["algorithm", "setting", "seeds", *[HEADLINE_METRICS[m] for m in metrics]], rows),
                    "",
                ]

    skipped = sorted(
        {
            (spec.label, spec.train, scenario.name, scenario.skip_reason)
            for spec in plan
            for scenario in spec.scenarios
            if scenario.skip_reason
        }
    )
    if skipped:
        lines += [
            "## Not evaluated",
            "",
            _table(["algorithm", "train", "scenario", "why"], [[f"`{a}`", t, s, r] for a, t, s, r in skipped]),
            "",
        ]
    if not collected.runtime.empty:
        runtime = collected.runtime.copy()
        runtime["train_seconds"] = runtime["train_seconds"].astype(float)
        runtime["env_steps_per_second"] = pd.to_numeric(runtime["env_steps_per_second"], errors="coerce")
        grouped = (
            runtime.groupby(["algorithm", "train"], sort=False)
            .agg(
                runs=("seed", "size"),
                env_steps=("env_steps", "mean"),
                train_seconds=("train_seconds", "mean"),
                eval_seconds=("eval_seconds", "mean"),
                steps_per_second=("env_steps_per_second", "mean"),
            )
            .reset_index()
        )
        rows = [
            [
                f"`{r.algorithm}`",
                r.train,
                str(r.runs),
                f"{r.env_steps:.0f}",
                f"{r.train_seconds:.1f}",
                f"{float(r.eval_seconds):.1f}",
                f"{r.steps_per_second:.0f}" if math.isfinite(r.steps_per_second) else "–",
            ]
            for r in grouped.itertuples()
        ]
        lines += [
            "## Runtime (means over finished runs; see runtime.csv)",
            "",
            _table(["algorithm", "train", "runs", "env steps", "training s", "evaluation s", "env steps / s"], rows),
            "",
        ]
        reused = runtime[runtime["training_reused_from"].fillna("").astype(str) != ""]
        if not reused.empty:
            folders = sorted({str(source).split("/runs/")[0] for source in reused["training_reused_from"]})
            lines += [
                (f"{len(reused)} run(s) took their trained policy, learning curve and training time from "
                f"an identically defined run in {', '.join(f'`{f}`' for f in folders)} (`training_reused_from` "
                "in runtime.csv and run.json); only their evaluation ran here."),
                "",
            ]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- marl-eval
def marl_eval_export(collected: Collected) -> dict[str, Any]:
    """The evaluation episodes in marl-eval's raw-data JSON layout, as a block its tools accept.

    Mapping: environment ``"aes_flock_v0"``; task ``"<train>-<scenario>"`` (lower case, as marl-eval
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
    environment to hold the same algorithms, each with the same runs. So the export holds the tasks
    evaluated for every algorithm of the results, and in them the seeds finished by every algorithm;
    the other cells (centralised policies at another N, seeds still running) are left out here, and
    :func:`marl_eval_left_out` names them (summary.md lists them). ``raw.csv`` holds everything.
    """
    cells = _marl_eval_cells(collected)
    algorithms = {label for task in cells.values() for label in task}
    complete = [task for task, by_label in cells.items() if set(by_label) == algorithms]
    seed_sets = [set(runs) for task in complete for runs in cells[task].values()]
    seeds = sorted(set.intersection(*seed_sets), key=lambda run: int(run.split("_")[1])) if seed_sets else []
    export = {
        task: {label: {run: cells[task][label][run] for run in seeds} for label in sorted(cells[task])}
        for task in complete
    }
    return {MARL_EVAL_ENVIRONMENT: export if seeds else {}}


def marl_eval_left_out(collected: Collected, export: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    """The (task, algorithm, run) cells of the results that ``export`` (:func:`marl_eval_export`) leaves out."""
    kept = export.get(MARL_EVAL_ENVIRONMENT, {})
    if collected.raw.empty:
        return []
    present = collected.raw[["train", "scenario", "algorithm", "seed"]].drop_duplicates()
    left_out = []
    for row in present.itertuples():
        task, run = _marl_eval_names(row.train, row.scenario, row.seed)
        if run not in kept.get(task, {}).get(str(row.algorithm), {}):
            left_out.append((task, str(row.algorithm), run))
    return sorted(left_out)


def _aggregate_markdown(suite: Suite, aggregate: pd.DataFrame) -> str:
    """summary.md's section on the IQM over scenarios (empty when no training condition has one)."""
    if aggregate.empty:
        return ""
    lines = ["", "## Over scenarios: IQM of (seeds x scenarios) [95% stratified-bootstrap CI, scenarios as strata]"]
    metrics = [m for m in HEADLINE_METRICS if m in set(aggregate["metric"])]
    for train, part in aggregate.groupby("train", sort=False):
        scenarios = str(part["scenarios"].iloc[0]).replace("+", ", ")
        rows = []
        for label in [e.label for e in suite.algorithms]:
            mine = part[part["algorithm"] == label].set_index("metric")
            if mine.empty:
                continue
            cells = [f"`{label}`", str(mine["setting"].iloc[0]), str(int(mine["n_seeds"].max()))]
            for metric in metrics:
                row = mine.loc[metric] if metric in mine.index else None
                cells.append(_interval(row["iqm"], row["iqm_low"], row["iqm_high"]) if row is not None else "–")
            rows.append(cells)
        lines += [
            "",
            (f"Trained in `{train}`, over the scenarios every algorithm was evaluated on: {scenarios} "
            "(`aggregate.csv`)."),
            "",
            _table(["algorithm", "setting", "seeds", *[HEADLINE_METRICS[m] for m in metrics]], rows),
        ]
    return "\n".join(lines) + "\n"


def _marl_eval_note(collected: Collected, export: Mapping[str, Any]) -> str:
    """summary.md's closing lines on what marl_eval.json holds and leaves out."""
    kept = export.get(MARL_EVAL_ENVIRONMENT, {})
    left_out = marl_eval_left_out(collected, export)
    lines = [
        "",
        "## marl-eval export",
        "",
        (f"`marl_eval.json` holds {len(kept)} task(s) with every algorithm and the seeds every algorithm "
        "finished, the block marl-eval's `data_process_pipeline` and `create_matrices_for_rliable` accept."),
    ]
    if left_out:
        by_task: dict[str, dict[str, int]] = {}
        for task, label, _ in left_out:
            by_task.setdefault(task, {}).setdefault(label, 0)
            by_task[task][label] += 1
        lines += [
            "",
            f"Left out ({len(left_out)} evaluated (task, algorithm, seed) cell(s), all in `raw.csv`): "
            + "; ".join(
                f"{task}: " + ", ".join(f"{label} ({count} seed(s))" for label, count in sorted(labels.items()))
                for task, labels in sorted(by_task.items())
            )
            + "."
        ]
    return "\n".join(lines)


def _marl_eval_names(train: str, scenario: str, seed: Any) -> tuple[str, str]:
    """marl-eval's task and run names of a (train, scenario, seed) cell."""
    return f"{train}-{scenario}".lower(), f"seed_{int(seed)}"


def _marl_eval_cells(collected: Collected) -> dict[str, dict[str, dict[str, dict[str, Any]]]]:
    """task -> algorithm -> run -> {"step_0": ..., "absolute_metrics": ...} for every evaluated cell."""
    cells: dict[str, dict[str, dict[str, dict[str, Any]]]] = {}
    if collected.raw.empty:
        return cells
    runtime = {(r.algorithm, r.train, int(r.seed)): r for r in collected.runtime.itertuples()}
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
        cells.setdefault(task, {}).setdefault(str(label), {})[run] = {
            "step_0": {"step_count": int(info.env_steps) if info is not None else 0, **metrics},
            "absolute_metrics": {key: copy.copy(values) for key, values in metrics.items()},
        }
    return cells


# ----------------------------------------------------------------------------- build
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
        + _aggregate_markdown(suite, aggregate)
        + _marl_eval_note(collected, export)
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
