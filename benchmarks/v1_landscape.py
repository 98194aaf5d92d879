"""The return and ordering landscape of task v1's static gains at k = 1, over beta x alpha.

    python benchmarks/v1_landscape.py                       # 21 x 21 grid, 16 starts: results/v1_landscape/
    python benchmarks/v1_landscape.py --points 6 --seeds 2  # a smaller grid
    python benchmarks/v1_landscape.py --smoke --out DIR     # 3 x 3 cells, 2 starts, N = 25: a check of the script

Every grid cell holds the gains (k, beta, alpha) = (1, beta, alpha) fixed for whole episodes (N = 100,
1000 steps, task v1's defaults) from the same starts, reset seeds 0 .. seeds-1 (neither the
benchmark's training seeds, which are >= 2**31, nor its held-out seeds from 1,000,000), through the
batched static-action episodes (:func:`swarm_marl.algorithms.references.static_action_episodes`,
whose returns equal the env's bit for bit). The gains are normalised actions of v1's box
(1, 100, 2), rounded to float32 as a policy's output is. With noise off the motion depends only on
k beta and k alpha, so k = 1 covers the box's dynamics. Springs off (k = 0) and the box centre are
measured on the same starts for reference.

Writes ``landscape.csv`` (one row per cell: mean return and its standard deviation over the
starts, the fraction ordered, i.e. psi >= 0.95 from some step to the end, the mean time to order
of those, mean final polarisation, diverged fraction; tagged with version and commit),
``references.csv`` (springs off, box centre), ``meta.json`` (command, seeds, grid, timing) and
``landscape.png`` (return and ordered fraction over beta x alpha).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import swarm_marl
from benchmarks._options import add_output_options, parse_output_options
from swarm_marl.algorithms.references import StaticEpisodes, static_action_episodes
from swarm_marl.config import AESFlockConfig


def commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def cell_rows(gains: np.ndarray, episodes: StaticEpisodes, n_seeds: int) -> list[dict[str, float]]:
    """One summary row per gain set; episodes are ordered gain set by gain set, ``n_seeds`` each."""
    rows = []
    for index, (k, beta, alpha) in enumerate(gains):
        part = slice(index * n_seeds, (index + 1) * n_seeds)
        returns, to_order = episodes.returns[part], episodes.time_to_order[part]
        ordered = np.isfinite(to_order)
        rows.append({
            "k": float(k), "beta": float(beta), "alpha": float(alpha),
            "mean_return": float(returns.mean()), "std_return": float(returns.std(ddof=1)) if n_seeds > 1 else 0.0,
            "ordered_fraction": float(ordered.mean()),
            "mean_time_to_order": float(to_order[ordered].mean()) if ordered.any() else float("nan"),
            "mean_final_polarisation": float(episodes.final_polarisation[part].mean()),
            "diverged_fraction": float(episodes.diverged[part].mean()),
        })
    return rows


def write_csv(path: Path, rows: list[dict[str, object]], tags: dict[str, str]) -> None:
    """Rows and the tags as columns; numbers as their float64 repr (exact), text as it is."""
    keys = [*rows[0], *tags]

    def cell(value: object) -> str:
        return str(value) if isinstance(value, str) else repr(float(value))  # type: ignore[arg-type]

    lines = [",".join(keys)] + [",".join(cell({**row, **tags}[key]) for key in keys) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def plot(path: Path, betas: np.ndarray, alphas: np.ndarray, rows: list[dict[str, float]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shape = (len(betas), len(alphas))
    returns = np.array([row["mean_return"] for row in rows]).reshape(shape).T  # (alpha, beta)
    ordered = np.array([row["ordered_fraction"] for row in rows]).reshape(shape).T
    extent = (betas[0] - (betas[1] - betas[0]) / 2, betas[-1] + (betas[1] - betas[0]) / 2,
              alphas[0] - (alphas[1] - alphas[0]) / 2, alphas[-1] + (alphas[1] - alphas[0]) / 2)
    figure, axes = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    # Returns span about -1e5 (blown apart) to +2.8e3: clip the colour scale below at 0 so the ordering
    # region is readable; cells below 0 are the darkest.
    shown = axes[0].imshow(np.maximum(returns, 0.0), origin="lower", extent=extent, aspect="auto", cmap="viridis")
    figure.colorbar(shown, ax=axes[0], label="mean episode return (clipped below at 0)")
    axes[0].set_title("task v1, k = 1: mean return")
    shown = axes[1].imshow(ordered, origin="lower", extent=extent, aspect="auto", cmap="magma", vmin=0, vmax=1)
    figure.colorbar(shown, ax=axes[1], label="fraction of starts ordered (psi >= 0.95 to the end)")
    axes[1].set_title("task v1, k = 1: ordered fraction")
    best = int(np.argmax([row["mean_return"] for row in rows]))
    for axis in axes:
        axis.set_xlabel("beta (k beta)")
        axis.set_ylabel("alpha (k alpha)")
        axis.plot(rows[best]["beta"], rows[best]["alpha"], marker="*", color="red", markersize=12, linestyle="none")
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=21, help="grid points per axis (>= 2)")
    parser.add_argument("--seeds", type=int, default=16, help="episode starts per cell (reset seeds 0 .. seeds-1)")
    parser.add_argument("--n-robots", type=int, default=100)
    add_output_options(parser, "results/v1_landscape", "--points 3 --seeds 2 --n-robots 25")
    args = parse_output_options(parser, argv, ROOT / "results" / "v1_landscape")
    if args.smoke:
        args.points, args.seeds, args.n_robots = 3, 2, 25
    if args.points < 2 or args.seeds < 1:
        parser.error("--points must be >= 2 and --seeds >= 1")
    config = AESFlockConfig(task="v1", n_robots=args.n_robots)
    bounds = config.action_bounds
    betas = np.linspace(0.0, 100.0, args.points)
    alphas = np.linspace(0.0, 2.0, args.points)
    gains = np.array([(1.0, beta, alpha) for beta in betas for alpha in alphas])
    seeds = list(range(args.seeds))
    references = np.array([(0.0, 50.0, 1.0), (0.5, 50.0, 1.0)])  # springs off; the box centre (0.5, 0.5, 0.5)
    started = time.perf_counter()
    everything = np.concatenate([gains, references])
    episodes = static_action_episodes(config, np.repeat(everything / bounds, len(seeds), axis=0),
                                      seeds * len(everything))
    seconds = time.perf_counter() - started
    rows = cell_rows(everything, episodes, len(seeds))
    args.out.mkdir(parents=True, exist_ok=True)
    tags = {"package_version": swarm_marl.__version__, "git_commit": commit()}
    write_csv(args.out / "landscape.csv", rows[: len(gains)], tags)
    names = ("springs_off", "box_centre")
    reference_rows = rows[len(gains):]
    write_csv(args.out / "references.csv", [{"name": name, **row} for name, row in zip(names, reference_rows)], tags)
    plot(args.out / "landscape.png", betas, alphas, rows[: len(gains)])
    best = max(rows[: len(gains)], key=lambda row: row["mean_return"])
    meta = {
        "command": " ".join(["python benchmarks/v1_landscape.py", *(argv if argv is not None else sys.argv[1:])]),
        "grid": {"k": 1.0, "beta": [0.0, 100.0], "alpha": [0.0, 2.0], "points_per_axis": args.points},
        "reset_seeds": seeds, "n_robots": args.n_robots, "max_cycles": config.max_cycles,
        "episodes": len(episodes.returns), "wall_seconds": round(seconds, 1),
        "best_cell": best, "references": dict(zip(names, reference_rows)), **tags,
    }
    (args.out / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(f"{len(episodes.returns)} episodes in {seconds:.0f} s; best cell {best}")
    for name, row in zip(names, reference_rows):
        print(f"{name}: mean return {row['mean_return']:.1f}, ordered {row['ordered_fraction']:.2f}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
