"""Crash-safe files: every write goes to a temporary file in the same folder, is flushed and fsynced,
then renamed over its final name with ``os.replace`` (atomic on POSIX), and the folder is fsynced.

So a reader (or a sweep resumed after SIGKILL) sees either the old complete file or the new complete
one, never half of one. Temporary names start with "." and end with ".tmp"; a writer killed before
its rename leaves only such a name behind, which :func:`remove_stale_temporaries` clears.

Also here: the sweep lock (one sweep per results folder at a time) and the provenance of results
(package version, git commit).
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import io
import json
import os
import shutil
import subprocess
import tarfile
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any, Self

import pandas as pd

# The atomic writers live in swarm_marl._atomic (saved policies use them too); re-exported here.
from swarm_marl._atomic import (  # noqa: F401
    TMP_SUFFIX,
    atomic_write_text,
    atomic_writer,
    fsync_dir,
    is_own_temporary,
    staging_name,
    temporary_name,
)


def utc_now() -> str:
    """The time now, UTC, to the second, in ISO 8601 (what run.json and the manifest record)."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def atomic_write_json(path: str | Path, data: Any, sort_keys: bool = True) -> None:
    """Strict JSON (NaN and infinity are refused, so other tools can read it), indented."""
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=sort_keys, allow_nan=False) + "\n")


def atomic_write_csv(path: str | Path, frame: pd.DataFrame) -> None:
    """CSV without the index; floats written with full precision (repr round-trips)."""
    with atomic_writer(path, "w") as handle:
        frame.to_csv(handle, index=False, lineterminator="\n")


def replace_dir(source: str | Path, destination: str | Path) -> None:
    """Move the finished folder ``source`` to ``destination``, replacing what was there.

    Each rename is atomic. If ``destination`` exists it is first renamed aside to a temporary name,
    so a kill between the two renames leaves ``destination`` missing (an unfinished run, redone on
    resume), never a mixture of the old and new contents.
    """
    source, destination = Path(source), Path(destination)
    destination.parent.mkdir(parents=True, exist_ok=True)
    old: Path | None = None
    if destination.exists():
        old = staging_name(destination, old=True)
        if old.exists():
            shutil.rmtree(old)
        os.replace(destination, old)
    os.replace(source, destination)
    fsync_dir(destination.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def fsync_tree(root: str | Path) -> None:
    """fsync every file and folder under ``root`` (before the folder is renamed into place)."""
    for folder, _, files in os.walk(root):
        for name in files:
            fd = os.open(os.path.join(folder, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        fsync_dir(folder)


def remove_stale_temporaries(root: str | Path, subfolders: Iterable[str | Path] = ()) -> list[Path]:
    """Delete the temporary files and folders that killed writers of this package left in ``root``
    and in ``root/<subfolder>`` for each of ``subfolders`` (not below them; symbolic links are never
    followed or removed). Only names of this package's scheme (:func:`swarm_marl._atomic.is_own_temporary`)
    go: anything else, a stranger's ".editor.tmp" included, stays.

    Call only while holding the :class:`SweepLock` of ``root``: then no live writer owns them.
    """
    removed: list[Path] = []
    root = Path(root)
    for folder in (root, *(root / sub for sub in subfolders)):
        if folder.is_symlink() or not folder.is_dir():
            continue
        with os.scandir(folder) as entries:
            for entry in list(entries):
                if not is_own_temporary(entry.name) or entry.is_symlink():
                    continue
                path = Path(entry.path)
                if entry.is_dir(follow_symlinks=False):
                    shutil.rmtree(path, ignore_errors=True)
                else:
                    with contextlib.suppress(FileNotFoundError):
                        path.unlink()
                removed.append(path)
    return removed


class SweepLock:
    """An exclusive ``flock`` on ``<root>/.lock``: one sweep (or report) writes a results folder at a time.

    The OS drops the lock when its process dies, SIGKILL included, so a killed sweep never blocks
    the next one.
    """

    def __init__(self, root: str | Path) -> None:
        self.path = Path(root) / ".lock"
        self._handle: IO[str] | None = None

    def __enter__(self) -> Self:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(self.path, "a+", encoding="utf-8")
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            raise RuntimeError(
                f"another swarm-marl process is writing {self.path.parent} (it holds {self.path})"
            ) from None
        self._handle = handle
        return self

    def __exit__(self, *exc: object) -> None:
        if self._handle is not None:
            fcntl.flock(self._handle.fileno(), fcntl.LOCK_UN)
            self._handle.close()
            self._handle = None


def pack_dir(path: str | Path) -> bytes:
    """The folder's files as an in-memory tar archive (a saved policy, sent back from a worker)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as archive:
        archive.add(str(path), arcname=".")
    return buffer.getvalue()


def unpack_dir(data: bytes, path: str | Path) -> None:
    """Extract an archive made by :func:`pack_dir` into ``path`` (regular files and folders only)."""
    with tarfile.open(fileobj=io.BytesIO(data), mode="r") as archive:
        archive.extractall(str(path), filter="data")


@functools.cache
def git_commit(start: str | None = None) -> str:
    """The commit of the git checkout holding ``start`` (default: this package), with "-dirty" when
    tracked files have uncommitted changes; "unknown" outside a checkout or without git."""
    folder = start or str(Path(__file__).resolve().parent)
    try:
        sha = subprocess.run(
            ["git", "-C", folder, "rev-parse", "HEAD"], capture_output=True, text=True, check=True, timeout=30
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", folder, "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
            timeout=30,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{sha}-dirty" if status else sha


def package_version() -> str:
    from swarm_marl import __version__

    return __version__
