"""The seed paper's claims, measured on a results folder of the `paper` suite.

    swarm-marl bench paper --jobs 2            # the runs (resumable; hours on 2 cores)
    python benchmarks/paper_claims.py          # reads results/paper/, writes results/paper/claims.md

Reads ``summary.csv``, ``raw.csv`` and ``learning_curves.csv`` (what the sweep wrote) and writes
``claims.md`` (and ``claims_per_seed.csv``): the headline table of the README's "Reproducing the
paper" section, and one number per claim and seed. The README's numbers come from this script.

Definitions (the paper gives none; these are stated so that the numbers can be checked):

* **convergence episode**: the first training episode at which the 10-episode running mean of the
  return has covered 90% of its rise, from its first value (episodes 0-9) to its last (the final
  10 episodes). The paper reads about 25 episodes for DDPG and about 100 for TRPO off Fig. 5.
* **force overshoot**: on the 10-episode running mean of the training mean force, how far it goes
  past its final value in its direction of travel (below it for a falling curve, above it for a
  rising one), as a fraction of the total change; 0 when it never passes the final value.
* **force roughness**: the mean absolute change of the mean force from one training episode to
  the next, as a fraction of the curve's range (higher: more oscillatory).
* **seed sensitivity**: the spread of the evaluation return and polarisation across seeds
  (standard deviation over the per-seed means of the 10 held-out episodes).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
WINDOW = 10
#: Rows of the headline table: (label in results, description).
METHODS = (
    ("ddpg", "DDPG, centralised (ddpg)"),
    ("td3_shared", "TD3, shared, decentralised (ddpg)"),
    ("static_search_ddpg", "best static gains, search (ddpg box)"),
    ("trpo", "TRPO, centralised (trpo)"),
    ("ppo_shared", "PPO, shared, decentralised (trpo)"),
    ("static_search_trpo", "best static gains, search (trpo box)"),
    ("fixed_gains", "hand-tuned gains k = 1, beta = 0.816, alpha = 0.181 (model level, ddpg weights)"),
    ("random", "random actions (ddpg)"),
)
#: The learners whose training curves the claims are about (the static search's episodes are a search).
LEARNERS = ("ddpg", "trpo", "td3_shared", "ppo_shared")
COLUMNS = (
    ("final_polarisation", "final polarisation", 3),
    ("last100_polarisation", "last-100-step polarisation", 3),
    ("final_mean_force_unit", "final F at k = 1", 2),
    ("mean_abs_strain", "mean abs strain", 2),
    ("return", "return", 1),
)


def cell(row: pd.Series, digits: int) -> str:
    text = f"{row['mean']:.{digits}f}"
    if row["n_seeds"] >= 2 and np.isfinite(row["ci_low"]):
        text += f" [{row['ci_low']:.{digits}f}, {row['ci_high']:.{digits}f}]"
    return text


def headline_table(summary: pd.DataFrame) -> list[str]:
    lines = [
        "| method (preset) | seeds | " + " | ".join(title for _, title, _ in COLUMNS) + " |",
        "|---|---|" + "---|" * len(COLUMNS),
    ]
    for label, description in METHODS:
        rows = summary[summary["algorithm"] == label].set_index("metric")
        if rows.empty:
            continue
        seeds = int(rows.loc["return", "n_seeds"])
        cells = [cell(rows.loc[metric], digits) for metric, _, digits in COLUMNS]
        lines.append(f"| {description} | {seeds} | " + " | ".join(cells) + " |")
    return lines


def running_mean(values: np.ndarray) -> np.ndarray:
    return pd.Series(values).rolling(WINDOW, min_periods=WINDOW).mean().to_numpy()[WINDOW - 1 :]


def convergence_episode(returns: np.ndarray) -> int:
    smooth = running_mean(returns)
    start, end = smooth[0], smooth[-1]
    target = start + 0.9 * (end - start)
    reached = smooth >= target if end >= start else smooth <= target
    return int(np.argmax(reached)) + WINDOW - 1


def force_overshoot(force: np.ndarray) -> float:
    smooth = running_mean(force)
    start, end = smooth[0], smooth[-1]
    change = end - start
    if change == 0:
        return 0.0
    beyond = (smooth - end) / change  # > 0 where the curve lies past its final value
    return float(max(0.0, beyond.max()))


def force_roughness(force: np.ndarray) -> float:
    spread = np.ptp(force)
    return float(np.abs(np.diff(force)).mean() / spread) if spread > 0 else 0.0


def per_seed(curves: pd.DataFrame, raw: pd.DataFrame) -> pd.DataFrame:
    rows = []
    evaluation = (
        raw[raw["metric"].isin(["return", "final_polarisation"])]
        .groupby(["algorithm", "seed", "metric"])["value"]
        .mean()
        .unstack("metric")
    )
    learners = curves[curves["algorithm"].isin(LEARNERS)]
    for (label, seed), run in learners.groupby(["algorithm", "seed"], sort=True):
        run = run.sort_values("episode")
        returns, force = run["return"].to_numpy(float), run["mean_force"].to_numpy(float)
        if len(returns) < 2 * WINDOW:
            continue
        rows.append(
            {
                "algorithm": label,
                "seed": int(seed),
                "training_episodes": len(returns),
                "convergence_episode": convergence_episode(returns),
                "force_first": float(force[0]),
                "force_max_episode": int(np.argmax(force)),
                "force_final": float(force[-WINDOW:].mean()),
                "force_overshoot": force_overshoot(force),
                "force_roughness": force_roughness(force),
                "force_std_last50": float(force[-50:].std()),
                "eval_return": float(evaluation.loc[(label, seed), "return"]),
                "eval_final_polarisation": float(evaluation.loc[(label, seed), "final_polarisation"]),
            }
        )
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="?", type=Path, default=ROOT / "results" / "paper")
    args = parser.parse_args()
    summary = pd.read_csv(args.results / "summary.csv")
    summary = summary[summary["scenario"] == "nominal"]
    curves = pd.read_csv(args.results / "learning_curves.csv")
    raw = pd.read_csv(args.results / "raw.csv")
    seeds = per_seed(curves, raw)
    seeds.to_csv(args.results / "claims_per_seed.csv", index=False)

    lines = [
        f"# The paper's claims on `{args.results.name}` (`python benchmarks/paper_claims.py`)",
        "",
        ("Definitions: see the docstring of `benchmarks/paper_claims.py`. Evaluation: 10 held-out episodes per "
        "policy; mean across seeds with a 95% t-interval where there are 2 or more seeds."),
        "",
        *headline_table(summary),
        "",
        "## Per seed (learning curves and evaluation)",
        "",
        ("| algorithm | seed | convergence episode | force: first, final | overshoot | roughness | std last 50 | "
        "eval return | eval polarisation |"),
        "|---|---:|---:|---|---:|---:|---:|---:|---:|",
    ]
    for r in seeds.itertuples():
        lines.append(
            f"| {r.algorithm} | {r.seed} | {r.convergence_episode} of {r.training_episodes} | "
            f"{r.force_first:.4f}, {r.force_final:.4f} | {r.force_overshoot:.3f} | {r.force_roughness:.3f} | "
            f"{r.force_std_last50:.5f} | {r.eval_return:.1f} | {r.eval_final_polarisation:.3f} |"
        )
    grouped = seeds.groupby("algorithm").agg(
        seeds=("seed", "size"),
        convergence_median=("convergence_episode", "median"),
        overshoot_mean=("force_overshoot", "mean"),
        roughness_mean=("force_roughness", "mean"),
        return_sd=("eval_return", "std"),
        polarisation_sd=("eval_final_polarisation", "std"),
    )
    lines += [
        "",
        "## Per algorithm (over seeds)",
        "",
        ("| algorithm | seeds | median convergence episode | mean force overshoot | mean force roughness | "
        "sd of eval return across seeds | sd of eval polarisation across seeds |"),
        "|---|---:|---:|---:|---:|---:|---:|",
        *[
            f"| {label} | {int(g.seeds)} | {g.convergence_median:.0f} | {g.overshoot_mean:.3f} | {g.roughness_mean:.3f} | "
            f"{g.return_sd:.2f} | {g.polarisation_sd:.3f} |"
            for label, g in grouped.iterrows()
        ],
        "",
    ]
    text = "\n".join(lines)
    (args.results / "claims.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
