"""Crash-safe file writes, shared by saved policies and benchmark results.

Every write goes to a temporary file in the same folder (".<name>.<random>.tmp"), is flushed and
fsynced, then renamed over its final name with ``os.replace`` (atomic on POSIX), and the folder is
fsynced: a reader sees the old complete file or the new complete one, never half of one.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

TMP_SUFFIX = ".tmp"
#: The temporary names this package creates, and only those: ".<name>.<12 hex digits>.tmp" (files,
#: :func:`temporary_name`) and ".<name>.<pid>.tmp" / ".<name>.old.<pid>.tmp" (folders,
#: :func:`staging_name`). Clean-up removes nothing else, so a stranger's ".editor.tmp" survives.
_OWN_TEMPORARY = re.compile(r"\..+\.(?:[0-9a-f]{12}|(?:old\.)?[0-9]+)" + re.escape(TMP_SUFFIX))


def is_own_temporary(name: str) -> bool:
    """Whether ``name`` (a file or folder name, no path) follows this package's temporary naming."""
    return _OWN_TEMPORARY.fullmatch(name) is not None


def staging_name(path: Path, old: bool = False) -> Path:
    """The temporary folder beside ``path`` that this process builds it in (".<name>.<pid>.tmp"), or
    moves the previous ``path`` aside to before replacing it (``old``: ".<name>.old.<pid>.tmp")."""
    tag = "old." if old else ""
    return path.parent / f".{path.name}.{tag}{os.getpid()}{TMP_SUFFIX}"


def fsync_dir(path: str | Path) -> None:
    """Make a rename inside ``path`` durable (a no-op where the OS cannot open folders)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platform dependent
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - platform dependent
        pass
    finally:
        os.close(fd)


def temporary_name(path: Path) -> Path:
    """Create a fresh, empty temporary file beside ``path`` (".<name>.<random>.tmp") and return its name.

    Created with mode 0o666 less the umask, like any ``open(path, "w")``, so the renamed result
    has ordinary permissions (``tempfile.mkstemp`` would make it private).
    """
    for _ in range(100):
        candidate = path.parent / f".{path.name}.{secrets.token_hex(6)}{TMP_SUFFIX}"
        try:
            os.close(os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue
        return candidate
    raise FileExistsError(f"no free temporary name beside {path}")  # pragma: no cover


@contextlib.contextmanager
def atomic_writer(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file for writing; on a clean exit it replaces ``path`` atomically.

    On an exception the temporary file is removed and ``path`` is left as it was.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode={mode!r} is invalid: expected 'w' or 'wb'")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    try:
        encoding = None if mode == "wb" else "utf-8"
        newline = None if mode == "wb" else ""
        with open(tmp, mode, encoding=encoding, newline=newline) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as error:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(error, OSError) and error.errno is not None and error.filename is None:
            error.filename = str(path)  # a failed write (disk full) names no file by itself
        raise
    fsync_dir(path.parent)


def atomic_write_text(path: str | Path, text: str) -> None:
    with atomic_writer(path, "w") as handle:
        handle.write(text)
