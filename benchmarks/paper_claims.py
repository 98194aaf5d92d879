"""The seed paper's claims, measured on a results folder of the `paper` or `paper_v1` suite.

    swarm-marl bench paper --jobs 2            # the runs (resumable; hours on 2 cores)
    python benchmarks/paper_claims.py          # reads results/paper/, writes results/paper/claims.md
    python benchmarks/paper_claims.py results/paper_v1    # task v1's rows and its flocking columns
    python benchmarks/paper_claims.py --smoke --out DIR    # both committed folders, tables into DIR/<folder>/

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

On task v1 (the folder's suite is ``paper_v1``), whose return ranks by flocking, two more numbers
answer "does it learn to flock, and in how many episodes":

* **ordered episodes**: of all held-out episodes of a row (seeds x 10), how many reach
  polarisation 0.95 for good (``time_to_order`` is defined for them).
* **flocking episode**: the first training episode at which the 10-episode running mean of the
  training episodes' final polarisation is >= 0.95; none if it never is.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # for benchmarks._options, run from anywhere
from benchmarks._options import add_output_options, parse_output_options

ROOT = Path(__file__).resolve().parent.parent
WINDOW = 10
#: Rows of the headline table per suite: (label in results, description).
METHODS_V0 = (
    ("ddpg", "DDPG, centralised (ddpg)"),
    ("td3_shared", "TD3, shared, decentralised (ddpg)"),
    ("static_search_ddpg", "best static gains, search (ddpg box)"),
    ("trpo", "TRPO, centralised (trpo)"),
    ("ppo_shared", "PPO, shared, decentralised (trpo)"),
    ("static_search_trpo", "best static gains, search (trpo box)"),
    ("fixed_gains", "hand-tuned gains k = 1, beta = 0.816, alpha = 0.181 (model level, ddpg weights)"),
    ("random", "random actions (ddpg)"),
)
METHODS_V1 = (
    ("ddpg", "DDPG, centralised, seed-batched"),
    ("ddpg_gamma0995", "DDPG, centralised, gamma 0.995"),
    ("trpo", "TRPO, centralised"),
    ("td3_shared", "TD3, shared, decentralised, seed-batched"),
    ("ppo_shared", "PPO, shared, decentralised"),
    ("static_search", "best static gains, search"),
    ("fixed_gains", "hand-tuned gains k = 1, beta = 0.816, alpha = 0.181"),
    ("random", "random actions"),
)
METHODS = {"paper": METHODS_V0, "paper_v1": METHODS_V1}
#: The threshold of "ordered" (the benchmark's time-to-order threshold).
ORDERED = 0.95
#: The learners whose training curves the claims are about (the static search's episodes are a search).
LEARNERS = ("ddpg", "ddpg_gamma0995", "trpo", "td3_shared", "ppo_shared")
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


def ordered_episodes(raw: pd.DataFrame, label: str) -> str:
    """'k/n': of a row's held-out episodes, how many reached order for good."""
    times = raw[(raw["algorithm"] == label) & (raw["metric"] == "time_to_order")]["value"]
    return f"{int(times.notna().sum())}/{len(times)}"


def headline_table(summary: pd.DataFrame, methods=METHODS_V0, raw: pd.DataFrame | None = None) -> list[str]:
    """The README's table; with ``raw`` (task v1) an ordered-episodes column after the seeds."""
    extra = ["ordered episodes"] if raw is not None else []
    titles = [title for _, title, _ in COLUMNS]
    lines = [
        "| method (preset) | seeds | " + " | ".join(extra + titles) + " |",
        "|---|---|" + "---|" * (len(COLUMNS) + len(extra)),
    ]
    for label, description in methods:
        rows = summary[summary["algorithm"] == label].set_index("metric")
        if rows.empty:
            continue
        seeds = int(rows.loc["return", "n_seeds"])
        cells = [ordered_episodes(raw, label)] if raw is not None else []
        cells += [cell(rows.loc[metric], digits) for metric, _, digits in COLUMNS]
        lines.append(f"| {description} | {seeds} | " + " | ".join(cells) + " |")
    return lines


def flocking_episode(final_polarisation: np.ndarray) -> int | None:
    """The first episode whose 10-episode running mean of final polarisation is >= 0.95."""
    smooth = running_mean(final_polarisation)
    reached = np.flatnonzero(smooth >= ORDERED)
    return int(reached[0]) + WINDOW - 1 if reached.size else None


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
                "flocking_episode": flocking_episode(run["final_polarisation"].to_numpy(float)),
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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="*", type=Path,
                        help="results folders of the paper or paper_v1 suite (default: results/paper; with --smoke "
                             "results/paper and results/paper_v1)")
    add_output_options(parser, "each results folder; with one, each folder's tables go to OUT/<folder name>/",
                       "the tables of both committed folders (v0 and v1), into OUT/<folder name>/")
    args = parse_output_options(parser, argv)
    folders = args.results or [ROOT / "results" / name for name in (("paper", "paper_v1") if args.smoke else ("paper",))]
    for folder in folders:
        suite = json.loads((folder / "manifest.json").read_text())["suite"]["name"]
        if suite not in METHODS:
            parser.error(f"{folder} holds suite {suite!r}; this script reads {sorted(METHODS)}")
        write_claims(folder, suite, folder if args.out is None else args.out / folder.name)


def write_claims(results: Path, suite: str, out: Path) -> None:
    """Read the sweep's tables in ``results``; write ``claims.md`` and ``claims_per_seed.csv`` to ``out``."""
    v1 = suite == "paper_v1"
    summary = pd.read_csv(results / "summary.csv")
    summary = summary[summary["scenario"] == "nominal"]
    curves = pd.read_csv(results / "learning_curves.csv")
    raw = pd.read_csv(results / "raw.csv")
    raw = raw[raw["scenario"] == "nominal"]
    seeds = per_seed(curves, raw)
    if not v1:
        seeds = seeds.drop(columns="flocking_episode")
    out.mkdir(parents=True, exist_ok=True)
    seeds.to_csv(out / "claims_per_seed.csv", index=False)

    lines = [
        f"# The paper's claims on `{results.name}` (`python benchmarks/paper_claims.py`)",
        "",
        ("Definitions: see the docstring of `benchmarks/paper_claims.py`. Evaluation: 10 held-out episodes per "
        "policy; mean across seeds with a 95% t-interval where there are 2 or more seeds."),
        "",
        *headline_table(summary, METHODS[suite], raw if v1 else None),
        "",
        "## Per seed (learning curves and evaluation)",
        "",
        ("| algorithm | seed | convergence episode | "
         + ("flocking episode | " if v1 else "")
         + "force: first, final | overshoot | roughness | std last 50 | eval return | eval polarisation |"),
        "|---|---:|---:|" + ("---:|" if v1 else "") + "---|---:|---:|---:|---:|---:|",
    ]
    for r in seeds.itertuples():
        flocking = ""
        if v1:
            flocking = "never | " if pd.isna(r.flocking_episode) else f"{int(r.flocking_episode)} | "
        lines.append(
            f"| {r.algorithm} | {r.seed} | {r.convergence_episode} of {r.training_episodes} | {flocking}"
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
    if v1:
        flocked = seeds.groupby("algorithm")["flocking_episode"]
        lines += [
            "## Does it learn to flock? (task v1)",
            "",
            "| algorithm | seeds whose training flocks | median flocking episode of those |",
            "|---|---:|---:|",
            *[
                f"| {label} | {int(episodes.notna().sum())} of {len(episodes)} | "
                + (f"{episodes.dropna().median():.0f}" if episodes.notna().any() else "–")
                + " |"
                for label, episodes in flocked
            ],
            "",
        ]
    text = "\n".join(lines)
    (out / "claims.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
