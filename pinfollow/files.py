"""Files a user reads are written whole or not at all.

Every output of pinfollow (trajectory.csv, metrics.json, results.csv, plots, HTML pages)
goes through :func:`atomic_open`: the data is written to a temporary file in the target's
folder, flushed to disk and renamed over the target (``os.replace``, atomic on POSIX).
A reader never sees half a file, a failure on the way (a full disk, an exception, Ctrl-C)
leaves the previous file as it was and no temporary file behind, and the new file gets
the permissions the user's umask gives (``mkstemp`` alone would make it ``0600``).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any


def _umask() -> int:
    """The process's umask, read without changing it where the system allows."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # no other way: set and restore at once
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_open(
    path: str | os.PathLike[str],
    mode: str = "w",
    *,
    newline: str | None = None,
    encoding: str | None = "utf-8",
) -> Iterator[IO[Any]]:
    """Open a file for writing that appears at ``path`` only once it is complete.

    Args:
        path: The file to write; its folder is created if needed.
        mode: ``"w"`` (text) or ``"wb"`` (bytes).
        newline: As for :func:`open` (``""`` for the csv module).
        encoding: Text encoding (ignored in binary mode).

    Yields:
        The open temporary file.

    Raises:
        OSError: The folder cannot be created or written (read-only, full disk); nothing
            is left behind.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes only ('w' or 'wb'), got mode {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        binary = mode == "wb"
        with os.fdopen(
            fd, mode, newline=None if binary else newline, encoding=None if binary else encoding
        ) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically (:func:`atomic_open`)."""
    with atomic_open(path) as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_open`)."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as indented JSON (key order kept) to ``path`` atomically."""
    return write_text(path, json.dumps(data, indent=2, default=str) + "\n")
