"""PNG plots of a results folder, drawn with matplotlib's Agg canvas (no pyplot, no display).

* ``plots/learning_curves_<train>.png``: per training episode, return, mean force F (at the applied
  gains) and final polarisation, one line per algorithm: the mean across seeds, with a band from
  the lowest to the highest seed (the paper's Fig. 5). One row per reward preset, since returns
  of different presets are on different scales.
* ``plots/eval_polarisation_<train>.png``: polarisation over time in the evaluation episodes, one
  panel per scenario: the mean over seeds and episodes, band from the lowest to the highest seed's
  mean.
* ``plots/snapshots_<train>_<scenario>.png``: the swarm at the suite's snapshot steps (the paper's
  t = 0, 500, 1000) in the first evaluation episode of the first finished seed, one row per
  algorithm: robots as arrows along their heading, bonds as grey lines.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from swarm_marl.benchmark.io import atomic_writer
from swarm_marl.benchmark.plan import RunSpec
from swarm_marl.benchmark.rows import mean_trace
from swarm_marl.benchmark.stats import column_means
from swarm_marl.benchmark.store import TRACES_FILE
from swarm_marl.benchmark.suites import Suite
from swarm_marl.config import CONFIG_DEFAULTS

PLOTS_DIR = "plots"


def _figure(rows: int, cols: int, width: float, height: float) -> tuple[Any, np.ndarray]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width * cols, height * rows), layout="constrained")
    FigureCanvasAgg(figure)
    axes = np.atleast_2d(figure.subplots(rows, cols, squeeze=False))
    return figure, axes


def _save(figure: Any, path: Path) -> Path:
    with atomic_writer(path, "wb") as handle:
        figure.savefig(handle, format="png", dpi=110)
    return path


def _colours(labels: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10" if len(labels) <= 10 else "tab20"]
    return {label: cmap(index % cmap.N) for index, label in enumerate(labels)}


def _band(axis: Any, x: np.ndarray, table: np.ndarray, colour: Any, label: str) -> None:
    """Mean line over rows of ``table`` (seeds x points, NaN where a seed has no value), min-max band."""
    keep = np.isfinite(table).any(axis=0)
    if not keep.any():
        return
    mean = column_means(table[:, keep])
    low, high = np.nanmin(table[:, keep], axis=0), np.nanmax(table[:, keep], axis=0)
    axis.plot(x[keep], mean, color=colour, label=label, linewidth=1.4)
    if table.shape[0] > 1:
        axis.fill_between(x[keep], low, high, color=colour, alpha=0.2, linewidth=0)


def learning_curve_plots(
    root: Path, suite: Suite, curves: pd.DataFrame, finished: Sequence[tuple[RunSpec, dict]]
) -> list[Path]:
    written: list[Path] = []
    if curves.empty:
        return written
    presets = {
        (spec.label, spec.train): spec.train_options.get("preset", CONFIG_DEFAULTS["preset"])
        for spec, _ in finished
    }
    labels = [entry.label for entry in suite.algorithms]
    colours = _colours(labels)
    panels = (
        ("return", "episode return"),
        ("mean_force", "mean force F"),
        ("final_polarisation", "final polarisation"),
    )
    for condition in suite.train:
        part = curves[curves["train"] == condition.name]
        if part.empty:
            continue
        rows = sorted(
            {presets.get((label, condition.name), CONFIG_DEFAULTS["preset"]) for label in part["algorithm"].unique()}
        )
        figure, axes = _figure(len(rows), len(panels), 4.2, 3.0)
        for r, preset in enumerate(rows):
            for label in labels:
                if presets.get((label, condition.name)) != preset:
                    continue
                mine = part[part["algorithm"] == label]
                if mine.empty:
                    continue
                seeds = sorted(mine["seed"].unique())
                episodes = int(mine["episode"].max()) + 1
                x = np.arange(episodes)
                for c, (column, _) in enumerate(panels):
                    table = np.full((len(seeds), episodes), np.nan)
                    for i, seed in enumerate(seeds):
                        rows_of_seed = mine[mine["seed"] == seed]
                        table[i, rows_of_seed["episode"].to_numpy(dtype=int)] = rows_of_seed[column].to_numpy(
                            dtype=float
                        )
                    _band(axes[r, c], x, table, colours[label], f"{label} ({len(seeds)} seeds)")
            for c, (_, title) in enumerate(panels):
                axes[r, c].set_xlabel("training episode")
                axes[r, c].set_ylabel(title)
                axes[r, c].set_title(f"{title} ({preset} preset)")
                axes[r, c].grid(alpha=0.3)
            handles, _ = axes[r, 0].get_legend_handles_labels()
            if handles:
                axes[r, 0].legend(fontsize=7, loc="best")
        figure.suptitle(f"{suite.name}: learning curves, trained in {condition.name} (mean across seeds, band min-max)")
        written.append(_save(figure, root / PLOTS_DIR / f"learning_curves_{condition.name}.png"))
    return written


def _traces(root: Path, spec: RunSpec) -> dict[str, np.ndarray]:
    file = root / spec.path / TRACES_FILE
    if not file.is_file():
        return {}
    with np.load(file) as data:
        return {key: data[key] for key in data.files}


def evaluation_plots(root: Path, suite: Suite, finished: Sequence[tuple[RunSpec, dict]]) -> list[Path]:
    written: list[Path] = []
    labels = [entry.label for entry in suite.algorithms]
    colours = _colours(labels)
    traces = {spec.run_id: _traces(root, spec) for spec, _ in finished}
    for condition in suite.train:
        mine = [spec for spec, _ in finished if spec.train == condition.name]
        if not mine:
            continue
        figure, axes = _figure(1, len(suite.scenarios), 4.2, 3.2)
        for c, scenario in enumerate(suite.scenarios):
            axis = axes[0, c]
            for label in labels:
                per_seed = []
                for spec in mine:
                    series = mean_trace(traces[spec.run_id], scenario.name, "polarisation")
                    if spec.label == label and series is not None:
                        per_seed.append(series)
                if per_seed:
                    width = max(s.shape[0] for s in per_seed)
                    table = np.full((len(per_seed), width), np.nan)
                    for i, s in enumerate(per_seed):
                        table[i, : s.shape[0]] = s
                    _band(axis, np.arange(width), table, colours[label], label)
            axis.set_title(f"scenario {scenario.name}")
            axis.set_xlabel("step")
            axis.set_ylabel("polarisation")
            axis.set_ylim(-0.02, 1.02)
            axis.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, loc="best")
        figure.suptitle(
            f"{suite.name}: polarisation at evaluation, trained in {condition.name} (mean, band min-max over seeds)"
        )
        written.append(_save(figure, root / PLOTS_DIR / f"eval_polarisation_{condition.name}.png"))
    return written


def draw_swarm(
    axis: Any, positions: np.ndarray, headings: np.ndarray, bonds: np.ndarray | None, colour: Any = "tab:blue"
) -> None:
    """Robots as arrows along their heading, bonds (index pairs) as thin grey lines."""
    from matplotlib.collections import LineCollection

    finite = np.isfinite(positions).all(axis=1)
    if bonds is not None and len(bonds):
        ok = finite[bonds[:, 0]] & finite[bonds[:, 1]]
        segments = np.stack([positions[bonds[ok, 0]], positions[bonds[ok, 1]]], axis=1)
        axis.add_collection(LineCollection(list(segments), colors="0.75", linewidths=0.6, zorder=1))
    spread = np.ptp(positions[finite], axis=0).max() if finite.any() else 1.0
    length = max(spread, 1.0) * 0.06
    axis.quiver(
        positions[finite, 0],
        positions[finite, 1],
        np.cos(headings[finite]),
        np.sin(headings[finite]),
        color=colour,
        angles="xy",
        scale_units="xy",
        scale=1.0 / length,
        width=0.006,
        zorder=2,
    )
    axis.set_aspect("equal", adjustable="datalim")
    axis.autoscale_view()
    axis.set_xticks([])
    axis.set_yticks([])


def snapshot_plots(root: Path, suite: Suite, finished: Sequence[tuple[RunSpec, dict]]) -> list[Path]:
    from swarm_marl.config import AESFlockConfig
    from swarm_marl.core.lattice import build_lattice

    written: list[Path] = []
    labels = [entry.label for entry in suite.algorithms]
    colours = _colours(labels)
    for condition in suite.train:
        for scenario in suite.scenarios:
            chosen: list[tuple[str, dict[str, np.ndarray], RunSpec]] = []
            for label in labels:
                candidates = sorted(
                    (spec for spec, _ in finished if spec.train == condition.name and spec.label == label),
                    key=lambda s: s.seed,
                )
                for spec in candidates:
                    arrays = _traces(root, spec)
                    if f"{scenario.name}/positions" in arrays:
                        chosen.append((label, arrays, spec))
                        break
            if not chosen:
                continue
            steps = max((tuple(a[f"{scenario.name}/snapshot_steps"]) for _, a, _ in chosen), key=len)
            figure, axes = _figure(len(chosen), len(steps), 2.6, 2.6)
            for r, (label, arrays, spec) in enumerate(chosen):
                options = next(s.options for s in spec.scenarios if s.name == scenario.name)
                bonds = build_lattice(AESFlockConfig.from_kwargs(**options).physics).bonds
                own = list(arrays[f"{scenario.name}/snapshot_steps"])
                for c, step in enumerate(steps):
                    axis = axes[r, c]
                    if step in own:
                        index = own.index(step)
                        draw_swarm(
                            axis,
                            arrays[f"{scenario.name}/positions"][index],
                            arrays[f"{scenario.name}/headings"][index],
                            bonds,
                            colours[label],
                        )
                    else:
                        axis.set_axis_off()
                        axis.text(0.5, 0.5, "episode ended", ha="center", va="center", transform=axis.transAxes)
                    if r == 0:
                        axis.set_title(f"t = {step}")
                    if c == 0:
                        axis.set_ylabel(f"{label}\n(seed {spec.seed})", fontsize=8)
            figure.suptitle(
                f"{suite.name}: swarm in evaluation episode 0, trained in {condition.name}, scenario {scenario.name}"
            )
            written.append(_save(figure, root / PLOTS_DIR / f"snapshots_{condition.name}_{scenario.name}.png"))
    return written


def write_plots(root: str | Path, suite: Suite, collected: Any) -> list[Path]:
    """Every plot of the results folder (from :func:`swarm_marl.benchmark.collect.collect`'s output)."""
    root = Path(root)
    written = learning_curve_plots(root, suite, collected.curves, collected.finished)
    written += evaluation_plots(root, suite, collected.finished)
    written += snapshot_plots(root, suite, collected.finished)
    return written
