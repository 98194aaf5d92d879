"""Apply the results-size rule (results/README.md) to results folders written before it.

    python benchmarks/compact_results.py                      # every suite folder under results/
    python benchmarks/compact_results.py results/paper        # one folder
    python benchmarks/compact_results.py --dry-run            # count what would change

For each finished run under ``<folder>/runs/`` it keeps, in ``traces.npz``, the per-step means over
the evaluation episodes and the snapshots (what the plots draw) and drops the per-episode traces;
the new digest goes into ``run.json``, so the run stays finished with the same fingerprint, and
``swarm-marl report`` rebuilds the same tables and plots (:func:`swarm_marl.benchmark.store.compact_run`).
Damaged runs are reported and left as they are. Holds each folder's sweep lock, so it never races
a sweep writing there.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from swarm_marl.benchmark.io import SweepLock
from swarm_marl.benchmark.rows import compact_traces
from swarm_marl.benchmark.store import RUN_DIR_NAME, RUN_FILE, TRACES_FILE, DamagedRunError, compact_run, read_run


def _folders(paths: list[str]) -> list[Path]:
    if paths:
        return [Path(p) for p in paths]
    return sorted(p.parent for p in Path("results").glob("*/manifest.json"))


def _size(folder: Path) -> int:
    return sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="*", help="suite results folders (default: results/*/ with a manifest.json)")
    parser.add_argument("--dry-run", action="store_true", help="count the runs that would change; write nothing")
    args = parser.parse_args(argv)
    import numpy as np

    status = 0
    for folder in _folders(args.folders):
        before = _size(folder)
        changed = unchanged = damaged = 0
        with SweepLock(folder):
            for file in sorted(folder.glob(f"runs/*/*/*/{RUN_FILE}")):
                run_dir = file.parent
                if not RUN_DIR_NAME.fullmatch(run_dir.name):
                    continue
                try:
                    if args.dry_run:
                        read_run(run_dir)
                        with np.load(run_dir / TRACES_FILE, allow_pickle=False) as data:
                            compact = compact_traces({key: data[key] for key in data.files}).keys() == set(data.files)
                        changed, unchanged = changed + (not compact), unchanged + compact
                    elif compact_run(run_dir):
                        changed += 1
                    else:
                        unchanged += 1
                except DamagedRunError as error:
                    print(f"left as it is (damaged): {error}", file=sys.stderr)
                    damaged += 1
                    status = 1
        after = _size(folder)
        verb = "would compact" if args.dry_run else "compacted"
        print(
            f"{folder}: {verb} {changed} runs, {unchanged} already compact, {damaged} damaged; "
            f"{before / 1e6:.1f} MB -> {after / 1e6:.1f} MB"
        )
    return status


if __name__ == "__main__":
    sys.exit(main())
