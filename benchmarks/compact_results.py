"""Apply the results-size rule (results/README.md) to results folders written before it.

    python benchmarks/compact_results.py                      # every suite folder under results/
    python benchmarks/compact_results.py results/paper        # one folder
    python benchmarks/compact_results.py --dry-run            # count what would change
    python benchmarks/compact_results.py --smoke --out DIR    # a copy of the smallest committed folder, in DIR

For each finished run under ``<folder>/runs/`` it keeps, in ``traces.npz``, the per-step means over
the evaluation episodes and the snapshots (what the plots draw) and drops the per-episode traces;
the new digest goes into ``run.json``, so the run stays finished with the same fingerprint, and
``swarm-marl report`` rebuilds the same tables and plots (:func:`swarm_marl.benchmark.store.compact_run`).
Damaged runs are reported and left as they are. Holds each folder's sweep lock, so it never races
a sweep writing there. ``--out DIR`` also writes the counts to ``DIR/compact_results.csv``.

``--smoke`` copies the smallest committed suite folder (its ``manifest.json`` and ``runs/``) into
``--out`` and applies the rule to the copy, counting first (``--dry-run``) and then for real, so
that nothing under ``results/`` is written.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
from pathlib import Path

from swarm_marl.benchmark.io import SweepLock
from swarm_marl.benchmark.rows import compact_traces
from swarm_marl.benchmark.store import RUN_DIR_NAME, RUN_FILE, TRACES_FILE, DamagedRunError, compact_run, read_run

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # for benchmarks._options, run from anywhere
from benchmarks._options import add_output_options, parse_output_options

ROOT = Path(__file__).resolve().parent.parent
FIELDS = ("folder", "dry_run", "changed", "unchanged", "damaged", "bytes_before", "bytes_after")


def _folders(paths: list[str]) -> list[Path]:
    if paths:
        return [Path(p) for p in paths]
    return sorted(p.parent for p in Path("results").glob("*/manifest.json"))


def _smoke_copy(out: Path) -> Path:
    """The smallest committed suite folder's manifest and runs, copied to ``out/<name>``."""
    source = min((p.parent for p in (ROOT / "results").glob("*/manifest.json")), key=_size)
    copy = out / source.name
    if copy.exists():
        shutil.rmtree(copy)
    copy.mkdir(parents=True)
    shutil.copy2(source / "manifest.json", copy / "manifest.json")
    shutil.copytree(source / "runs", copy / "runs")
    return copy


def _size(folder: Path) -> int:
    return sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="*", help="suite results folders (default: results/*/ with a manifest.json)")
    parser.add_argument("--dry-run", action="store_true", help="count the runs that would change; write nothing")
    add_output_options(parser, "none; with one, the counts go to OUT/compact_results.csv too",
                       "compact a copy of the smallest committed folder under --out (dry run, then for real)")
    args = parse_output_options(parser, argv)
    if args.smoke and args.folders:
        parser.error("--smoke works on a copy under --out DIR and takes no folders")
    if args.smoke:
        copy = _smoke_copy(args.out)
        passes = [(copy, True), (copy, False)]
    else:
        passes = [(folder, args.dry_run) for folder in _folders(args.folders)]
    status, rows = 0, []
    for folder, dry_run in passes:
        row = compact_folder(folder, dry_run)
        status = max(status, int(row["damaged"] > 0))
        rows.append(row)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        with open(args.out / "compact_results.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=FIELDS)
            writer.writeheader()
            writer.writerows(rows)
    return status


def compact_folder(folder: Path, dry_run: bool) -> dict[str, object]:
    """Compact (or with ``dry_run`` count) every finished run of one suite folder; its row of counts."""
    import numpy as np

    before = _size(folder)
    changed = unchanged = damaged = 0
    with SweepLock(folder):
        for file in sorted(folder.glob(f"runs/*/*/*/{RUN_FILE}")):
            run_dir = file.parent
            if not RUN_DIR_NAME.fullmatch(run_dir.name):
                continue
            try:
                if dry_run:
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
    after = _size(folder)
    verb = "would compact" if dry_run else "compacted"
    print(
        f"{folder}: {verb} {changed} runs, {unchanged} already compact, {damaged} damaged; "
        f"{before / 1e6:.1f} MB -> {after / 1e6:.1f} MB"
    )
    return {"folder": str(folder), "dry_run": dry_run, "changed": changed, "unchanged": unchanged,
            "damaged": damaged, "bytes_before": before, "bytes_after": after}


if __name__ == "__main__":
    sys.exit(main())
