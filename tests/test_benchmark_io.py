"""Crash-safe writes: a failure at any point leaves the old file whole and no stray temporary."""

from __future__ import annotations

import json
import multiprocessing
import os
import stat
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from swarm_marl.benchmark import io


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_atomic_write_replaces_the_whole_file_with_ordinary_permissions(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "table.csv"
    io.atomic_write_csv(target, pd.DataFrame({"a": [1, 2], "b": [0.1, np.nan]}))
    io.atomic_write_csv(target, pd.DataFrame({"a": [3], "b": [0.5]}))
    assert pd.read_csv(target).to_dict("list") == {"a": [3], "b": [0.5]}
    assert _entries(target.parent) == ["table.csv"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask


def test_a_writer_failing_mid_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "summary.md"
    io.atomic_write_text(target, "old complete content\n")
    with pytest.raises(RuntimeError, match="disk on fire"), io.atomic_writer(target) as handle:
        handle.write("new half")
        raise RuntimeError("disk on fire")
    assert target.read_text() == "old complete content\n"
    assert _entries(tmp_path) == ["summary.md"]


def test_a_failing_rename_leaves_the_old_file_and_no_temporary(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "raw.json"
    io.atomic_write_json(target, {"rows": 1})

    def broken_replace(source: str, destination: str) -> None:
        raise OSError("rename failed")

    monkeypatch.setattr(io.os, "replace", broken_replace)
    with pytest.raises(OSError, match="rename failed"):
        io.atomic_write_json(target, {"rows": 2})
    monkeypatch.undo()
    assert json.loads(target.read_text()) == {"rows": 1}
    assert _entries(tmp_path) == ["raw.json"]


def test_strict_json_refuses_nan(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        io.atomic_write_json(tmp_path / "x.json", {"value": float("nan")})
    assert _entries(tmp_path) == []


def _write_forever(path: str) -> None:
    big = "x" * 1_000_000
    while True:
        with io.atomic_writer(path) as handle:
            for _ in range(20):
                handle.write(big)


def test_a_process_killed_while_writing_never_leaves_a_partial_file(tmp_path: Path) -> None:
    target = tmp_path / "big.txt"
    io.atomic_write_text(target, "x" * 20_000_000)
    context = multiprocessing.get_context("spawn")
    for delay in (0.3, 0.7):
        process = context.Process(target=_write_forever, args=(str(target),))
        process.start()
        process.join(timeout=delay + 1.5)  # spawn start-up, then some writes
        process.kill()
        process.join()
        assert target.stat().st_size == 20_000_000
    removed = io.remove_stale_temporaries(tmp_path)
    assert all(p.name.startswith(".big.txt.") and p.name.endswith(".tmp") for p in removed)
    assert _entries(tmp_path) == ["big.txt"]


def test_replace_dir_swaps_a_whole_folder(tmp_path: Path) -> None:
    for version in ("one", "two"):
        staging = tmp_path / f".run.{version}.tmp"
        staging.mkdir()
        (staging / "run.json").write_text(version)
        io.replace_dir(staging, tmp_path / "run")
    assert (tmp_path / "run" / "run.json").read_text() == "two"
    assert _entries(tmp_path) == ["run"]


def test_the_sweep_lock_is_exclusive_and_released(tmp_path: Path) -> None:
    with io.SweepLock(tmp_path), pytest.raises(RuntimeError, match="another swarm-marl process"), io.SweepLock(tmp_path):
        pass
    with io.SweepLock(tmp_path):
        pass


def test_pack_and_unpack_round_trip_a_folder(tmp_path: Path) -> None:
    (tmp_path / "policy" / "nested").mkdir(parents=True)
    (tmp_path / "policy" / "policy.json").write_text("{}")
    (tmp_path / "policy" / "nested" / "w.bin").write_bytes(b"\x00\x01")
    io.unpack_dir(io.pack_dir(tmp_path / "policy"), tmp_path / "copy")
    assert (tmp_path / "copy" / "policy.json").read_text() == "{}"
    assert (tmp_path / "copy" / "nested" / "w.bin").read_bytes() == b"\x00\x01"


def test_git_commit_names_this_checkout_or_says_unknown() -> None:
    commit = io.git_commit()
    assert commit == "unknown" or len(commit.removesuffix("-dirty")) == 40
