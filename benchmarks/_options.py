"""The options every script under ``benchmarks/`` shares: ``--out DIR`` and ``--smoke``.

``--smoke`` runs every code path of a script on a tiny budget, in seconds, so that the tests
(``tests/test_benchmark_scripts_smoke.py``) can hold each script to the tables it writes; its
figures mean nothing. A smoke run writes only under ``--out``, so it needs one: the default output
folders are committed results.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path


def add_output_options(parser: argparse.ArgumentParser, out: str, smoke: str) -> None:
    """``--out`` (``out``: what the default is, in words) and ``--smoke`` (``smoke``: what it runs)."""
    parser.add_argument("--out", type=Path, default=None, help=f"output folder (default: {out})")
    parser.add_argument("--smoke", action="store_true", help=f"{smoke}; a check of the script, needs --out")


def parse_output_options(parser: argparse.ArgumentParser, argv: Sequence[str] | None,
                         default: Path | None = None) -> argparse.Namespace:
    """Parsed arguments; ``args.out`` is ``default`` where not given (None: the script decides)."""
    args = parser.parse_args(argv)
    if args.smoke and args.out is None:
        parser.error("--smoke writes only under --out DIR (the default folders hold committed results)")
    if args.out is None:
        args.out = default
    return args
