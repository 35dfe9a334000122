"""Files a user reads are written whole or not at all.

Every output of pinfollow (trajectory.csv, metrics.json, results.csv, plots, HTML pages)
goes through :func:`atomic_open`: the data is written to a temporary file in the target's
folder, flushed to disk and renamed over the target (``os.replace``, atomic on POSIX).
A reader never sees half a file, a failure on the way (a full disk, an exception, Ctrl-C)
leaves the previous file as it was and no temporary file behind, and the new file gets
the permissions the user's umask gives (``mkstemp`` alone would make it ``0600``). A file
that cannot be written raises :class:`~pinfollow.errors.OutputError` (an ``OSError`` and a
``PinfollowError``: the command line exits with status 2) naming the file and the reason.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from ..errors import OutputError
from . import strictjson


def umask() -> int:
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
        OutputError: ``path`` is a folder, or the file cannot be written (its folder is
            read-only or lies under a file, the disk is full): a ``PinfollowError`` and an
            ``OSError`` naming the file and the reason; nothing is left behind.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes only ('w' or 'wb'), got mode {mode!r}")
    path = Path(path)
    if path.is_dir():
        raise OutputError("is a folder, expected a file to write", path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise _output_error(path, exc) from None
    try:
        binary = mode == "wb"
        with os.fdopen(
            fd, mode, newline=None if binary else newline, encoding=None if binary else encoding
        ) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~umask())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise _output_error(path, exc) from None
        raise


def _output_error(path: Path, exc: OSError) -> OutputError:
    """An OSError of writing ``path`` as an :class:`OutputError` saying why."""
    if isinstance(exc, (NotADirectoryError, FileExistsError)):
        problem = "a folder on its way is a file"
    else:
        problem = exc.strerror or str(exc)
    return OutputError(f"cannot be written: {problem}", path)


def check_writable_file(path: str | os.PathLike[str], key: str | None = None) -> Path:
    """Check, before any work, that a file can be written at ``path``.

    Raises:
        OutputError: ``path`` is a folder, lies under a file, or the nearest existing
            folder on its way cannot be written (naming ``key``, the path and why).
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError("is a folder, expected a file to write", path, key)
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(
                    f"{parent} is a file, so nothing can be written under it", path, key
                )
            if not os.access(parent, os.W_OK | os.X_OK):
                raise OutputError(f"the folder {parent} cannot be written", path, key)
            break
    return path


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
    """Write ``data`` as indented strict JSON (key order kept) to ``path`` atomically.

    NaN and infinite numbers are written ``null`` (:mod:`pinfollow.files.strictjson`): every
    JSON parser reads the file.

    Raises:
        TypeError: ``data`` holds a value JSON has no form for (nothing is written).
        OutputError: The file cannot be written.
    """
    return write_text(path, strictjson.dumps(data) + "\n")
