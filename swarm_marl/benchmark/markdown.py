"""``summary.md``: a results folder's tables as Markdown, from the tables already computed.

:func:`summary_markdown` (headline metrics per training condition and scenario, the algorithms and
their budgets, what was not evaluated and why, runtimes), then :func:`aggregate_markdown` (the IQM
over scenarios) and :func:`marl_eval_markdown` (what ``marl_eval.json`` holds and leaves out).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd

from swarm_marl.benchmark.collect import Collected
from swarm_marl.benchmark.marl_eval import marl_eval_left_out
from swarm_marl.benchmark.plan import RunSpec
from swarm_marl.benchmark.suites import Suite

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


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(cell).replace("|", "\\|") for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def summary_markdown(suite: Suite, plan: Sequence[RunSpec], collected: Collected, summary: pd.DataFrame) -> str:
    """summary.md: headline metrics per training condition and scenario, budgets, skips, runtimes."""
    lines = [f"# Benchmark suite `{suite.name}`", ""]
    if suite.description:
        lines += [suite.description, ""]
    lines += _status_lines(suite, plan, collected)
    lines += _setup_lines(suite, plan)
    for condition in suite.train:
        for scenario in suite.scenarios:
            lines += _cell_lines(suite, condition.name, scenario.name, summary)
    lines += _skipped_lines(plan)
    if not collected.runtime.empty:
        lines += _runtime_lines(collected.runtime)
    return "\n".join(lines)


def _status_lines(suite: Suite, plan: Sequence[RunSpec], collected: Collected) -> list[str]:
    """How many runs finished, the code that made them, and the protocol in one paragraph."""
    finished_ids = {spec.run_id for spec, _ in collected.finished}
    commits = sorted(set(collected.raw["git_commit"].astype(str))) if not collected.raw.empty else []
    versions = sorted(set(collected.raw["package_version"].astype(str))) if not collected.raw.empty else []
    pending = collected.pending
    return [
        f"Runs finished: **{len(finished_ids)} of {len(plan)}**"
        + (f" (pending: {', '.join(pending[:12])}{' ...' if len(pending) > 12 else ''})" if pending else "")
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
    ]


def _options(options: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in options.items())


def _setup_lines(suite: Suite, plan: Sequence[RunSpec]) -> list[str]:
    """The algorithms with their budgets, the training conditions and the evaluation scenarios."""
    specs_by_label: dict[str, RunSpec] = {}
    for spec in plan:
        specs_by_label.setdefault(spec.label, spec)
    algorithm_rows = []
    for entry in suite.algorithms:
        spec = specs_by_label[entry.label]
        budget = f"{entry.episodes} episodes ({spec.total_steps})" if entry.episodes is not None else f"{entry.steps}"
        env, hyper = _options(entry.env) or "–", _options(entry.hyperparameters) or "–"
        algorithm_rows.append([f"`{entry.label}`", f"`{entry.spec}`", spec.setting, budget, env, hyper])
    condition_rows = [[c.name, _options({**suite.env, **c.env}) or "defaults"] for c in suite.train]
    scenario_rows = [[s.name, _options(s.env) or "the training env"] for s in suite.scenarios]
    return [
        "## Algorithms",
        "",
        table(["algorithm", "spec", "setting", "budget (env steps)", "env options", "hyperparameters"], algorithm_rows),
        "",
        "Training conditions:",
        "",
        table(["train", "env options"], condition_rows),
        "",
        "Evaluation scenarios (on top of the training env):",
        "",
        table(["scenario", "env options"], scenario_rows),
        "",
    ]


def _cell_lines(suite: Suite, train: str, scenario: str, summary: pd.DataFrame) -> list[str]:
    """One (training condition, scenario) cell: the mean table and the IQM table of the headline metrics."""
    part = summary[(summary["train"] == train) & (summary["scenario"] == scenario)]
    lines = [f"## Trained in `{train}`, evaluated on `{scenario}`", ""]
    if part.empty:
        return [*lines, "No finished run has been evaluated here yet.", ""]
    metrics = [m for m in HEADLINE_METRICS if m in set(part["metric"])]
    for title, columns in (
        ("Mean across seeds [95% CI]", ("mean", "ci_low", "ci_high")),
        ("IQM across seeds [95% stratified-bootstrap CI]", ("iqm", "iqm_low", "iqm_high")),
    ):
        rows = []
        for label in [e.label for e in suite.algorithms]:
            mine = part[part["algorithm"] == label].set_index("metric")
            if not mine.empty:
                rows.append(_algorithm_cells(label, mine, metrics, columns))
        lines += [
            f"{title}:",
            "",
            table(["algorithm", "setting", "seeds", *[HEADLINE_METRICS[m] for m in metrics]], rows),
            "",
        ]
    return lines


def _algorithm_cells(label: str, mine: pd.DataFrame, metrics: Sequence[str], columns: Sequence[str]) -> list[str]:
    """One algorithm's row of a cell's table: ``columns`` are the (centre, low, high) of each metric."""
    centre, low, high = columns
    cells = [f"`{label}`", str(mine.iloc[0]["setting"]), str(int(mine["n_seeds"].max()))]
    for metric in metrics:
        if metric not in mine.index:
            cells.append("–")
            continue
        row = mine.loc[metric]
        cell = _interval(row[centre], row[low], row[high])
        if metric == "time_to_order":
            cell += f" ({int(row['n_episodes'])}/{int(row['episodes_total'])} ep.)"
        cells.append(cell)
    return cells


def _skipped_lines(plan: Sequence[RunSpec]) -> list[str]:
    """The (algorithm, train, scenario) cells not evaluated, and why (empty when there are none)."""
    skipped = sorted(
        {
            (spec.label, spec.train, scenario.name, scenario.skip_reason)
            for spec in plan
            for scenario in spec.scenarios
            if scenario.skip_reason
        }
    )
    if not skipped:
        return []
    return [
        "## Not evaluated",
        "",
        table(["algorithm", "train", "scenario", "why"], [[f"`{a}`", t, s, r] for a, t, s, r in skipped]),
        "",
    ]


def _runtime_lines(runtime: pd.DataFrame) -> list[str]:
    """Mean runtimes per algorithm and training condition, and which runs took their training elsewhere."""
    runtime = runtime.copy()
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
    lines = [
        "## Runtime (means over finished runs; see runtime.csv)",
        "",
        table(["algorithm", "train", "runs", "env steps", "training s", "evaluation s", "env steps / s"], rows),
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
    return lines


def aggregate_markdown(suite: Suite, aggregate: pd.DataFrame) -> str:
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
            table(["algorithm", "setting", "seeds", *[HEADLINE_METRICS[m] for m in metrics]], rows),
        ]
    return "\n".join(lines) + "\n"


def marl_eval_markdown(collected: Collected, export: Mapping[str, Any]) -> str:
    """summary.md's closing lines on what marl_eval.json holds and leaves out."""
    kept = [task for tasks in export.values() for task in tasks]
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
        several = len({environment for environment, *_ in left_out}) > 1
        for environment, task, label, _ in left_out:
            task = f"{environment}/{task}" if several else task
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
