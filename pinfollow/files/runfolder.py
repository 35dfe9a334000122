"""A run folder written as one unit: it always holds one run, and says when it is incomplete.

A run's files (``config.yaml``, ``trajectory.csv``, ``metrics.json``, plots) are written
into a *staging folder* next to the target, ``.<name>.staging-<pid>@<host>-<random>`` in
the same parent, which holds a marker file :data:`INCOMPLETE` from the moment it is made:

* **success** (:meth:`RunFolder.commit`): the marker is removed and the staging folder
  renamed to ``NAME`` (a previous ``NAME`` is first renamed aside, then removed). A reader
  sees the old run or the new one, never a mix;
* **failure** (:meth:`RunFolder.fail`, or an exception leaving the ``with`` block): what
  was written stays, the marker says why (``failed: MeasurementError: ...``), and the
  folder is renamed to ``NAME`` — the partial run replaces the old one, marked;
* **a file that cannot be written** (an :class:`~pinfollow.errors.OutputError`: a full
  or read-only disk) leaving the ``with`` block: the staging folder is removed
  (:meth:`RunFolder.discard`) and ``NAME`` stays as it was;
* **a killed process** (SIGKILL, power loss) leaves ``NAME`` as it was and a staging
  folder whose marker still says "being written"; the next :class:`RunFolder` for the same
  ``NAME`` removes staging folders whose process (on this machine) is gone.

:func:`check_complete` is what readers call (``pinfollow view``): it refuses a folder with
the marker, a staging folder, and a ``metrics.json`` whose ``status`` is ``"failed"``.

Example::

    from pinfollow.files.runfolder import RunFolder

    with RunFolder("runs/paper") as folder:          # staging folder made
        write_text(folder.file("config.yaml"), text)  # files go into it
        traj.write_csv(folder.file("trajectory.csv"))
    # here runs/paper holds exactly these files; on an exception it holds what was
    # written, marked incomplete, and the exception goes on
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import stat
import tempfile
import time
from collections.abc import Collection
from pathlib import Path
from types import TracebackType

from ..errors import IncompleteRunError, OutputError, PinfollowError
from .atomic import umask
from .pids import pid_alive

#: Marker file of a folder that does not hold a complete run (its text says why).
INCOMPLETE = "INCOMPLETE"
#: Infix of a staging folder's name (``.<name>.staging-<pid>@<host>-<random>``).
STAGING = ".staging-"
#: Infix of a replaced folder's name while it is being removed.
REPLACED = ".replaced-"
#: Most characters of the marker's text read back.
_MARKER_CHARS = 2000


def _owner_tag() -> str:
    """``PID@HOST`` of this process, as written in staging folders' names."""
    host = "".join(c if c.isalnum() else "_" for c in socket.gethostname()) or "host"
    return f"{os.getpid()}@{host}"


def _owner_pid(name: str, infix: str) -> int | None:
    """The ``<pid>`` of ``.<name><infix><pid>@<host>-<random>`` if ``<host>`` is this machine."""
    _, _, rest = name.partition(infix)
    pid, at, tail = rest.partition("@")
    host, dash, _ = tail.rpartition("-")
    if not (at and dash and pid.isdigit()):
        return None
    return int(pid) if f"{pid}@{host}" == f"{pid}@{_owner_tag().split('@', 1)[1]}" else None


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def check_writable_folder(
    path: str | os.PathLike[str], key: str = "--out", replaces: Collection[str] | None = None
) -> Path:
    """Check that a run folder can be made at ``path``, before anything runs.

    Args:
        path: The folder.
        key: What named it (``--out``), for messages.
        replaces: When given, the names of the files a previous folder of this kind holds:
            an existing folder holding anything else is refused (a run replaces its folder
            whole, so nothing else may be in it). ``None``: no check of the contents.

    Raises:
        OutputError: ``path`` is a file (or a pipe, a device), lies under a file, cannot
            be examined (``/proc/1/cwd``), its parent cannot be written, or it holds files
            that are not a run's (naming ``key``, the path and why).
    """
    path = Path(path)
    kind = _kind_of(path, key)
    if kind not in (None, "folder"):
        raise OutputError(f"is {kind}, not a folder", path, key)
    if kind == "folder" and replaces is not None:
        foreign = _foreign_entries(path, replaces, key)
        if foreign:
            shown = ", ".join(foreign[:5]) + (
                f", ... ({len(foreign) - 5} more)" if len(foreign) > 5 else ""
            )
            raise OutputError(
                f"holds {shown}, which no run writes; a run replaces its folder whole, so "
                "name a new folder or one that holds a run",
                path,
                key,
            )
    target = Path(os.path.realpath(path)) if kind == "folder" else Path(os.path.abspath(path))
    for parent in target.parents:
        parent_kind = _kind_of(parent, key, shown=path)
        if parent_kind is None:
            continue
        if parent_kind != "folder":
            raise OutputError(f"{parent} is a file, so no folder can be made under it", path, key)
        if not os.access(parent, os.W_OK | os.X_OK) or _read_only_mount(parent):
            raise OutputError(f"the folder {parent} cannot be written", path, key)
        break
    return path


def _kind_of(path: Path, key: str | None, shown: Path | None = None) -> str | None:
    """``None`` (nothing there), ``"folder"``, or what else the path is (``"a file"`` ...).

    Raises:
        OutputError: The path cannot be examined (permission denied on the way, a loop of
            symbolic links, a name too long).
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        if os.path.islink(path):
            return "a symbolic link to nothing"
        return None
    except NotADirectoryError:
        return None  # a file on the way: reported for that parent
    except OSError as exc:
        raise OutputError(
            f"cannot be examined: {exc.strerror or exc}", shown or path, key
        ) from None
    if stat.S_ISDIR(mode):
        return "folder"
    if stat.S_ISREG(mode):
        return "a file"
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


def _read_only_mount(path: Path) -> bool:
    """Whether ``path`` lies on a file system mounted read-only (root passes ``os.access``)."""
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        return False


def _foreign_entries(path: Path, replaces: Collection[str], key: str | None) -> list[str]:
    """Entries of ``path`` that are not files of a run (sub-folders end with ``/``).

    Raises:
        OutputError: The folder cannot be listed (it is not ours to replace).
    """
    allowed = {*replaces, INCOMPLETE}
    out = []
    try:
        entries = sorted(path.iterdir())
    except OSError as exc:
        raise OutputError(f"cannot be listed: {exc.strerror or exc}", path, key) from None
    for entry in entries:
        if entry.is_dir() and not entry.is_symlink():
            out.append(entry.name + "/")
        elif entry.name not in allowed and not (
            entry.name.startswith(".") and entry.name.endswith(".tmp")
        ):
            out.append(entry.name)
    return out


class RunFolder:
    """The output folder of one run, written into a staging folder and renamed into place.

    Use it as a context manager (``commit`` on success, ``discard`` on an
    :class:`~pinfollow.errors.OutputError`, ``fail`` on any other exception), or call
    :meth:`open`, then :meth:`commit`, :meth:`fail` or :meth:`discard` yourself.

    Args:
        path: The folder the run ends up in (its parents are made). A symbolic link to a
            folder is followed: the folder it names is replaced, the link kept.
        key: What named the folder (``--out``), for error messages.
        replaces: The names of the files a previous folder of this kind holds. An
            existing folder at ``path`` is replaced whole, so it may hold only these (and
            the marker); anything else — the user's own files, a sub-folder, ``--out .``
            — is refused before anything is written.
        sweep: Remove staging folders of ``path`` left by dead processes when opening
            (a batch of many run folders in one parent sweeps once, with
            :func:`sweep_stale_in`, instead of once per folder).

    Attributes:
        path: The final folder, as given.
        staging: The folder files are written to until the run is committed or failed
            (``None`` before :meth:`open` and after the end).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        key: str = "--out",
        replaces: Collection[str] = (),
        sweep: bool = True,
    ) -> None:
        self.path = Path(path)
        self.key = key
        self.replaces = tuple(replaces)
        self.sweep = sweep
        self.staging: Path | None = None
        # where the rename happens: absolute, a symbolic link followed
        self._target = Path(
            os.path.realpath(self.path) if self.path.is_symlink() else os.path.abspath(self.path)
        )

    # -- the life of a run folder -------------------------------------------------------

    def open(self) -> RunFolder:
        """Make the staging folder (with its marker) and sweep stale ones of dead processes.

        Raises:
            OutputError: The folder cannot be made (``path`` is a file or lies under one,
                a read-only or full disk).
        """
        if self.staging is not None:
            return self
        check_writable_folder(self.path, self.key, self.replaces)
        parent = self._target.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            if self.sweep:
                sweep_stale(self._target)
            staging = Path(
                tempfile.mkdtemp(prefix=f".{self._target.name}{STAGING}{_owner_tag()}-", dir=parent)
            )
        except OSError as exc:
            raise OutputError(
                f"cannot make the folder: {exc.strerror or exc}", self.path, self.key
            ) from None
        try:
            os.chmod(staging, 0o777 & ~umask())  # mkdtemp makes it 0700
            (staging / INCOMPLETE).write_text(
                f"being written by process {os.getpid()} since "
                f"{time.strftime('%Y-%m-%d %H:%M:%S')}; if that process has ended, it was "
                "killed before the run was complete\n"
            )
        except OSError as exc:
            shutil.rmtree(staging, ignore_errors=True)
            raise OutputError(
                f"cannot write into {parent}: {exc.strerror or exc}", self.path, self.key
            ) from None
        self.staging = staging
        return self

    def file(self, name: str) -> Path:
        """The path to write the file ``name`` of the run to (inside the staging folder)."""
        if self.staging is None:
            raise PinfollowError(f"{self.path}: the run folder is not open")
        if Path(name).name != name or name in ("", ".", "..", INCOMPLETE):
            raise PinfollowError(f"{self.path}: not a file name of a run: {name!r}")
        return self.staging / name

    def written(self) -> list[str]:
        """Names of the files written so far (without the marker)."""
        if self.staging is None:
            return []
        return sorted(p.name for p in self.staging.iterdir() if p.name != INCOMPLETE)

    def commit(self) -> Path:
        """The run is complete: remove the marker and put the folder in place.

        Returns:
            The final folder.

        Raises:
            OutputError: The rename failed (the staging folder is left, marked).
        """
        staging = self._open_staging()
        (staging / INCOMPLETE).unlink()
        _fsync_dir(staging)
        self._move_into_place(staging)
        return self.path

    def fail(self, reason: str) -> Path | None:
        """The run failed: keep what was written, marked incomplete with ``reason``.

        When nothing was written, the staging folder is removed and ``path`` left as it
        was.

        Returns:
            The final (incomplete) folder, or ``None`` when nothing was kept.
        """
        staging = self._open_staging()
        if not self.written():
            self.discard()
            return None
        with contextlib.suppress(OSError):  # a full disk: the first marker text stays
            (staging / INCOMPLETE).write_text(f"failed: {reason[:_MARKER_CHARS]}\n")
        try:
            self._move_into_place(staging)
        except OutputError:
            return None
        return self.path

    def discard(self) -> None:
        """Remove the staging folder and all it holds; ``path`` stays as it was."""
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None

    def __enter__(self) -> RunFolder:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.staging is None:
            return
        if exc is None:
            self.commit()
        elif isinstance(exc, OutputError):
            self.discard()  # the disk refused a file: nothing is kept, the old run stays
        else:
            self.fail(f"{type(exc).__name__}: {exc}")

    # -- parts --------------------------------------------------------------------------

    def _open_staging(self) -> Path:
        if self.staging is None:
            raise PinfollowError(f"{self.path}: the run folder is not open")
        return self.staging

    def _move_into_place(self, staging: Path) -> None:
        """Rename ``staging`` to ``path``; a previous folder there is renamed aside, then removed."""
        target = self._target
        aside = None
        try:
            if target.exists() or target.is_symlink():
                if not target.is_dir() or target.is_symlink():
                    raise OutputError("is not a folder; it is left as it is", self.path, self.key)
                aside = Path(
                    tempfile.mkdtemp(
                        prefix=f".{target.name}{REPLACED}{_owner_tag()}-", dir=target.parent
                    )
                )
                os.replace(target, aside / target.name)
            os.replace(staging, target)
        except OSError as exc:
            if aside is not None and not target.exists():
                with contextlib.suppress(OSError):
                    os.replace(aside / target.name, target)  # put the old run back
            if aside is not None:
                shutil.rmtree(aside, ignore_errors=True)
            raise OutputError(
                f"cannot put the run in place: {exc.strerror or exc} (its files are in {staging})",
                self.path,
                self.key,
            ) from None
        self.staging = None
        _fsync_dir(target.parent)
        if aside is not None:
            shutil.rmtree(aside, ignore_errors=True)


def sweep_stale(path: str | os.PathLike[str]) -> list[Path]:
    """Remove the staging and replaced folders of ``path`` left by processes that are gone.

    Returns:
        The folders removed.
    """
    path = Path(path)
    if not path.parent.is_dir():
        return []
    return _sweep(path.parent, path.name)


def sweep_stale_in(parent: str | os.PathLike[str]) -> list[Path]:
    """Remove every staging and replaced folder in ``parent`` left by processes that are gone."""
    parent = Path(parent)
    return _sweep(parent, None) if parent.is_dir() else []


def _sweep(parent: Path, name: str | None) -> list[Path]:
    removed: list[Path] = []
    try:
        entries = list(parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        owner = _stale_owner(entry, name)
        if owner is not None and not pid_alive(owner):
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


def _stale_owner(entry: Path, name: str | None) -> int | None:
    """The pid of the process that made ``entry``, a staging or replaced folder (of ``name``)."""
    if not entry.name.startswith(".") or not entry.is_dir() or entry.is_symlink():
        return None
    for infix in (STAGING, REPLACED):
        of, found, _ = entry.name[1:].partition(infix)
        if found and (name is None or of == name):
            return _owner_pid(entry.name[1 + len(of) :], infix)
    return None


def unfinished_beside(path: str | os.PathLike[str]) -> list[tuple[Path, int]]:
    """Staging folders of ``path`` made on this machine: ``(folder, pid)``, newest first.

    A reader shows them beside the run it reads: a newer run into the same folder that
    was killed (its process is gone) or is still being written.
    """
    path = Path(os.path.abspath(path))
    out: list[tuple[Path, float, int]] = []
    prefix = f".{path.name}{STAGING}"
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return []
    for entry in entries:
        if entry.name.startswith(prefix) and entry.is_dir() and not entry.is_symlink():
            pid = _owner_pid(entry.name[len(path.name) + 1 :], STAGING)
            if pid is not None:
                with contextlib.suppress(OSError):
                    out.append((entry, entry.stat().st_mtime, pid))
    out.sort(key=lambda item: -item[1])
    return [(p, pid) for p, _, pid in out]


def incomplete_reason(path: str | os.PathLike[str]) -> str | None:
    """Why the folder at ``path`` does not hold a complete run, or ``None`` when it does.

    A folder is incomplete when it holds the :data:`INCOMPLETE` marker, when its name is a
    staging folder's, or when its ``metrics.json`` has ``status: "failed"`` (a partial run).
    """
    path = Path(path)
    marker = path / INCOMPLETE
    if marker.is_file():
        try:
            with marker.open(encoding="utf-8", errors="replace") as fh:
                text = fh.read(_MARKER_CHARS).strip()
        except OSError:
            text = ""
        return text or "marked incomplete"
    if STAGING in path.name and path.name.startswith("."):
        return "a staging folder of a run that never finished"
    metrics = path / "metrics.json"
    if metrics.is_file():
        try:
            with metrics.open(encoding="utf-8") as fh:
                data = json.loads(fh.read(1 << 20))
        except (OSError, ValueError):
            return None  # unreadable metrics are the reader's problem, not a marker
        if isinstance(data, dict) and data.get("status") == "failed":
            return f"failed: {str(data.get('error', 'no reason recorded'))[:_MARKER_CHARS]}"
    return None


def check_complete(path: str | os.PathLike[str]) -> Path:
    """Refuse a folder that does not hold a complete run (:func:`incomplete_reason`).

    Raises:
        IncompleteRunError: Naming the folder and why; the files of a failed run (its
            partial ``trajectory.csv`` and ``metrics.json``) stay for inspection.
    """
    path = Path(path)
    reason = incomplete_reason(path)
    if reason is not None:
        raise IncompleteRunError(
            f"{path}: not a complete run ({reason}); only complete runs are shown. The "
            "files it holds are the steps done before it stopped."
        )
    return path
