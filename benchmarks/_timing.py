"""What the step-timing scripts (``speed.py``, ``failure_speed.py``) share: the facts of the machine
a table was measured on, and worker processes that alternate between this tree and a baseline tree.

Only the standard library is imported here: a script imports this module after putting its own tree
on ``sys.path``, and its workers, which import a baseline's package, never import it.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path


def git_commit(root: Path) -> str:
    """The short commit of the checkout at ``root`` ("unknown" outside git)."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (else what ``platform`` knows, else "unknown")."""
    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return model


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, as the tables print them."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def alternate_trees(script: Path, worker_args: list[str], root: Path, baseline: Path, rounds: int,
                    forms: Sequence[str]) -> dict[str, dict[str, list[float]]]:
    """Microseconds per step of each of ``forms`` from ``rounds`` workers of each tree, alternating.

    A worker is ``script worker_args`` run with its tree on ``PYTHONPATH`` (the baseline first in
    every round); it prints one line ``RESULT {json}`` holding a figure per form and ``package``, the
    ``__init__.py`` it imported. A worker that failed, or imported another tree's package, raises.
    Returns ``{"baseline" | "this": {form: [one figure per round]}}``.
    """
    samples: dict[str, dict[str, list[float]]] = {side: {form: [] for form in forms} for side in ("baseline", "this")}
    # The baseline's numba cache lives in a temporary folder, removed at the end (nothing is
    # written into the baseline's tree, nor left behind).
    with tempfile.TemporaryDirectory(prefix="speed_numba_") as cache:
        for round_ in range(rounds):
            for side, tree in (("baseline", baseline), ("this", root)):
                env = {**os.environ, "PYTHONPATH": str(tree)}
                if tree != root:
                    env["NUMBA_CACHE_DIR"] = cache
                done = subprocess.run([sys.executable, str(script), *worker_args], env=env, cwd=tree,
                                      capture_output=True, text=True, check=False)
                if done.returncode != 0 or "RESULT " not in done.stdout:
                    raise RuntimeError(f"the {side} worker ({tree}) failed:\n{done.stdout}\n{done.stderr}")
                result = json.loads(done.stdout.split("RESULT ", 1)[1])
                expected = (tree / "swarm_marl" / "__init__.py").resolve()
                if Path(result["package"]).resolve() != expected:
                    raise RuntimeError(f"the {side} worker imported {result['package']}, not {expected}")
                for form in forms:
                    samples[side][form].append(result[form])
                print(f"  round {round_ + 1}/{rounds} {side}: "
                      + ", ".join(f"{form} {result[form]:.1f} us" for form in forms), flush=True)
    return samples
