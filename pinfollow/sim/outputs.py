"""The files of a run, named once, and a run folder written and read as one unit.

Every command that writes a run — ``run``, ``serve``, ``device``, the runs of ``sweep`` and
``experiment`` (``OUT/runs/<name>/``), ``rerun``, and ``fit``'s results folder — writes it
through :class:`RunWriter`, and every reader (``view``, ``fit``'s recordings, ``rerun``)
opens it through :func:`open_run`. So there is one rule (``docs/outputs.md``):

* the files go into a staging folder beside ``OUT``, marked ``INCOMPLETE`` from its first
  moment (:class:`pinfollow.files.runfolder.RunFolder`), and the folder is renamed to
  ``OUT`` once complete: a reader sees the previous run or the new one, never a mix;
* a run that fails halfway keeps what it wrote, marked ``failed: <why>``, in place of ``OUT``;
  a file that cannot be written (a full or read-only disk) leaves ``OUT`` as it was;
* a killed process leaves ``OUT`` as it was and its staging folder, still marked;
* an existing ``OUT`` is replaced only when it holds nothing but files a run writes
  (:data:`RUN_FOLDER_FILES`): never a folder of the user's own files;
* every JSON file is strict (``null`` for NaN and infinities,
  :mod:`pinfollow.files.strictjson`), every file is written whole or not at all
  (:mod:`pinfollow.files.atomic`).

Example::

    from pinfollow.sim import outputs

    outputs.check_out(out)                          # before any work: OutputError if unusable
    with outputs.RunWriter(out, outputs.RUN) as run:  # the staging folder, marked
        run.write_config(config_text)
        run.write_trajectory(traj)
        run.write_metrics(traj.metrics())
    record = outputs.open_run(out)                  # IncompleteRunError unless one complete run
    traj, metrics = record.trajectory(), record.metrics()

Layer: the simulation's outputs; imports :mod:`pinfollow.files` and the simulation's
trajectory (and its plot, only when one is drawn).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from ..errors import OutputError, PinfollowError
from ..files import strictjson
from ..files.atomic import write_json, write_text
from ..files.runfolder import (
    INCOMPLETE,
    RunFolder,
    check_complete,
    check_writable_folder,
    unfinished_beside,
)

if TYPE_CHECKING:  # the trajectory (NumPy, Pinocchio) is imported where one is read
    from .trajectory import Trajectory

#: The resolved config (every default filled in, paths absolute): loads to the same scenario.
CONFIG = "config.yaml"
#: One row per step (``docs/outputs.md``: the columns).
TRAJECTORY = "trajectory.csv"
#: The metrics (``docs/metrics.md``), strict JSON.
METRICS = "metrics.json"
#: Joint angles, velocities and the task error (``pinfollow run`` without ``--no-plot``).
PLOT = "trajectory.png"
#: Rate, latency and counts of a bridge session (``docs/bridge.md``).
TIMING = "timing.json"
#: The overrides of one run of a sweep or an experiment.
OVERRIDES = "overrides.json"
#: What the bridge's streamed ``trajectory.csv`` is called inside the staging folder until
#: it is complete; folders of older versions of serve and device may hold it.
TRAJECTORY_PARTIAL = TRAJECTORY + ".partial"

#: The folder of a sweep's (or an experiment's) runs inside its ``--out``.
RUNS = "runs"
#: A sweep's table of runs and metrics.
RESULTS = "results.csv"
#: A sweep's plot.
SWEEP_PLOT = "sweep.png"
#: An experiment's tables and its box plots (fig. 5).
EXPERIMENT_METRICS = "metrics.csv"
PERCENT_OF_HC = "percent_of_hc.csv"
FIG5 = "fig5.png"

#: A fit's runnable personal config, its report and its plots.
PERSONAL = "personal.yaml"
REPORT = "report.json"
FIT_TRAJECTORIES = "fit_trajectories.png"
TRADEOFF = "tradeoff.png"


@dataclass(frozen=True)
class RunKind:
    """What one command writes into a run folder.

    Attributes:
        command: The command (for messages).
        files: The files it may write, in the order it writes them.
    """

    command: str
    files: tuple[str, ...]


#: ``pinfollow run`` (and ``rerun``).
RUN = RunKind("run", (CONFIG, TRAJECTORY, METRICS, PLOT))
#: ``pinfollow serve``.
SERVE = RunKind("serve", (TRAJECTORY, METRICS, TIMING, CONFIG))
#: ``pinfollow device``.
DEVICE = RunKind("device", (TRAJECTORY, METRICS, TIMING, CONFIG))
#: One run of a sweep or an experiment (``OUT/runs/<name>/``); ``trajectory.csv`` only with
#: ``--keep-trajectories``.
BATCH_RUN = RunKind("sweep", (TRAJECTORY, OVERRIDES, CONFIG, METRICS))
#: ``pinfollow fit``'s results folder.
FIT = RunKind("fit", (PERSONAL, REPORT, FIT_TRAJECTORIES, TRADEOFF))

#: Every file a run folder may hold, whichever command wrote it: a folder holding only
#: these (and the marker) may be replaced by any run; anything else in it is refused.
RUN_FOLDER_FILES: tuple[str, ...] = (*dict.fromkeys((*RUN.files, *SERVE.files, *BATCH_RUN.files)),)
#: What an existing folder may hold to be replaced by a run (with the bridge's partial
#: log of older versions).
REPLACEABLE = (*RUN_FOLDER_FILES, TRAJECTORY_PARTIAL)


def check_out(out: str | os.PathLike[str], key: str = "--out", kind: RunKind | None = None) -> Path:
    """Check, before any work, that a run folder can be written at ``out``.

    Raises:
        OutputError: ``out`` is a file, a pipe or a device, lies under a file, cannot be
            examined or written, or holds files that no run writes (naming ``key``).
    """
    replaces = FIT.files if kind is FIT else REPLACEABLE
    return check_writable_folder(out, key, replaces)


class RunWriter:
    """One run folder, written through a staging folder (:class:`~pinfollow.files.runfolder.RunFolder`).

    Use it as a context manager: the block ending normally commits the folder (``OUT``
    then holds exactly the files written); an :class:`~pinfollow.errors.OutputError`
    (a full or read-only disk) discards it (``OUT`` as it was); any other exception keeps
    what was written, marked ``failed: <the exception>``, in place of ``OUT``, and goes
    on. Or call :meth:`open`, then :meth:`commit`, :meth:`fail` or :meth:`discard`.
    Errors of the files name the folder by ``key`` (``--out OUT: trajectory.csv cannot be
    written: No space left on device``).

    Args:
        out: The folder.
        kind: What is written (:data:`RUN`, :data:`SERVE`, ...): only its files may be.
        key: What named the folder (``--out``), for messages.
        sweep: Remove staging folders of ``out`` left by dead processes when opening.
    """

    def __init__(
        self,
        out: str | os.PathLike[str],
        kind: RunKind,
        *,
        key: str = "--out",
        sweep: bool = True,
    ) -> None:
        self.kind = kind
        self.key = key
        replaces = FIT.files if kind is FIT else REPLACEABLE
        self.folder = RunFolder(out, key=key, replaces=replaces, sweep=sweep)

    @property
    def path(self) -> Path:
        """The final folder."""
        return self.folder.path

    def open(self) -> RunWriter:
        """Make the staging folder (see :meth:`RunFolder.open`)."""
        try:
            self.folder.open()
        except OutputError as exc:
            raise self._named(exc) from None
        return self

    def file(self, name: str) -> Path:
        """Where the file ``name`` of this kind of run is written (inside the staging folder)."""
        if name not in self.kind.files:
            raise PinfollowError(
                f"{self.path}: {self.kind.command} does not write {name!r} "
                f"(its files: {', '.join(self.kind.files)})"
            )
        return self.folder.file(name)

    def written(self) -> list[str]:
        """The files written so far."""
        return self.folder.written()

    # -- the files ----------------------------------------------------------------------

    def write_text(self, name: str, text: str) -> Path:
        """Write a text file of the run."""
        path = self.file(name)
        return self._guarded(lambda: write_text(path, text), path)

    def write_json(self, name: str, data: Any) -> Path:
        """Write a strict JSON file of the run (NaN and infinities as ``null``)."""
        path = self.file(name)
        return self._guarded(lambda: write_json(path, data), path)

    def write_config(self, text: str) -> Path:
        """``config.yaml``: the resolved config's YAML text."""
        return self.write_text(CONFIG, text)

    def write_trajectory(self, traj: Trajectory) -> Path:
        """``trajectory.csv`` of a whole trajectory."""
        path = self.file(TRAJECTORY)
        return self._guarded(lambda: traj.write_csv(path), path)

    def write_metrics(self, metrics: Mapping[str, Any]) -> Path:
        """``metrics.json``."""
        return self.write_json(METRICS, dict(metrics))

    def write_timing(self, timing: Mapping[str, Any]) -> Path:
        """``timing.json`` (a bridge session)."""
        return self.write_json(TIMING, dict(timing))

    def write_overrides(self, overrides: Mapping[str, Any]) -> Path:
        """``overrides.json`` (a run of a sweep or an experiment)."""
        return self.write_json(OVERRIDES, dict(overrides))

    def write_plot(
        self,
        traj: Trajectory,
        *,
        leader: Sequence[str] = (),
        follower: Sequence[str] = (),
        title: str | None = None,
    ) -> Path:
        """``trajectory.png`` (matplotlib is imported only here)."""
        from .plotting import plot_trajectory

        path = self.file(PLOT)
        return self._guarded(
            lambda: plot_trajectory(traj, path, leader=leader, follower=follower, title=title),
            path,
        )

    def write_failed(self, partial: Trajectory) -> None:
        """The files of a run that stopped halfway: the steps done and where it stopped.

        ``trajectory.csv`` gets the steps recorded before the failure, ``metrics.json`` the
        metrics of those steps (when there are at least two) with ``status: "failed"``,
        ``stopped_at_step``, ``stopped_at_time`` [s] and ``error`` (``partial.info``).
        """
        self.write_trajectory(partial)
        metrics: dict[str, Any] = partial.metrics() if len(partial) >= 2 else {}
        for key in ("status", "stopped_at_step", "stopped_at_time", "error"):
            metrics[key] = partial.info[key]
        self.write_metrics(metrics)

    # -- the end ------------------------------------------------------------------------

    def commit(self) -> Path:
        """Complete: the folder is put in place of ``OUT``."""
        try:
            return self.folder.commit()
        except OutputError as exc:
            raise self._named(exc) from None

    def finish(
        self, writes: Sequence[Callable[[], object]], failure: BaseException | None = None
    ) -> Path | None:
        """Write the last files of a run whose rows are already on disk, then end the folder.

        For a command that streams its rows into the staging folder as it goes (serve,
        device): every write is tried, even after one failed. With no ``failure`` and every
        file written the folder is committed; otherwise what was written is kept, marked
        ``failed: <why>``, in place of ``OUT`` — such a session cannot be run again, so its
        rows are never thrown away (unlike :meth:`__exit__`, which drops a folder whose
        file could not be written and keeps the previous run).

        Returns:
            The folder, or ``None`` when nothing could be kept.

        Raises:
            OutputError: A file could not be written (after the rest was kept, marked).
        """
        problem: OutputError | None = None
        for write in writes:
            try:
                write()
            except OutputError as exc:
                problem = problem or self._named(exc)
        if failure is None and problem is None:
            return self.commit()
        why = failure if failure is not None else problem
        kept = self.fail(f"{type(why).__name__}: {why}")
        if failure is None and problem is not None:
            raise problem
        return kept

    def fail(self, reason: str) -> Path | None:
        """Failed: what was written stays, marked ``failed: reason``, in place of ``OUT``."""
        return self.folder.fail(reason)

    def discard(self) -> None:
        """Drop the staging folder; ``OUT`` stays as it was."""
        self.folder.discard()

    def __enter__(self) -> RunWriter:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.folder.staging is None:
            return
        if exc is None:
            self.commit()
        elif isinstance(exc, OutputError):
            self.discard()  # the disk refused a file: nothing is kept, the old run stays
            named = self._named(exc)
            if named is not exc:
                raise named from None
        else:
            self.fail(f"{type(exc).__name__}: {exc}")

    # -- parts --------------------------------------------------------------------------

    def _named(self, exc: OutputError) -> OutputError:
        """An error of a file in the staging folder, named by ``--out`` and the file's name."""
        if exc.key is not None or exc.path == self.path:
            return exc
        return OutputError(f"{exc.path.name} {exc.problem}", self.path, self.key)

    def _guarded(self, write: Callable[[], object], path: Path) -> Path:
        """Run ``write`` (which writes ``path``); its OutputError named by ``--out``."""
        try:
            write()
        except OutputError as exc:
            raise self._named(exc) from None
        return path


@dataclass(frozen=True)
class RunRecord:
    """A complete run folder, opened for reading (:func:`open_run`).

    Attributes:
        folder: The folder.
    """

    folder: Path

    def path(self, name: str) -> Path:
        """The file ``name`` of the run."""
        return self.folder / name

    @property
    def config_path(self) -> Path:
        """``config.yaml``."""
        return self.folder / CONFIG

    @property
    def trajectory_path(self) -> Path:
        """``trajectory.csv``."""
        return self.folder / TRAJECTORY

    def has(self, name: str) -> bool:
        """Whether the run holds the file ``name``."""
        return (self.folder / name).is_file()

    def trajectory(self) -> Trajectory:
        """The run's trajectory (:meth:`Trajectory.read_csv`).

        Raises:
            PinfollowError: The file is not a trajectory, or it holds no rows (a serve or
                device session during which no measurement was logged).
        """
        from .trajectory import Trajectory

        traj = Trajectory.read_csv(self.trajectory_path)
        if len(traj) == 0:
            raise PinfollowError(
                f"{self.trajectory_path}: holds no rows, only the header: the session "
                "logged no measurement (did a device connect?); nothing to replay"
            )
        return traj

    def metrics(self) -> dict[str, Any]:
        """``metrics.json``, ``null`` read as NaN (:func:`read_metrics`)."""
        return read_metrics(self.folder / METRICS)

    def unfinished_beside(self) -> list[tuple[Path, int]]:
        """Staging folders of a newer run into this folder, killed or still being written."""
        return unfinished_beside(self.folder)


def open_run(
    folder: str | os.PathLike[str], need: Sequence[str] = (CONFIG, TRAJECTORY, METRICS)
) -> RunRecord:
    """Open a folder that holds one complete run, for reading.

    Args:
        folder: The run folder.
        need: The files the reader needs.

    Raises:
        PinfollowError: ``folder`` is not a folder, or lacks a file of ``need`` (the
            message says which command writes it).
        IncompleteRunError: The folder holds a failed, killed or unfinished run, or is a
            staging folder (:func:`pinfollow.files.runfolder.check_complete`).
    """
    folder = Path(folder)
    try:
        is_folder = folder.is_dir()
    except OSError as exc:
        raise PinfollowError(f"{folder}: cannot be read: {exc.strerror or exc}") from None
    if not is_folder:
        what = "not found" if not os.path.lexists(folder) else "not a folder"
        raise PinfollowError(f"{folder}: {what} (expected a run folder written by pinfollow)")
    check_complete(folder)
    missing = [name for name in need if not (folder / name).is_file()]
    if missing:
        raise PinfollowError(f"{folder}: missing {', '.join(missing)}{_hint(folder, missing)}")
    return RunRecord(folder)


def _hint(folder: Path, missing: Sequence[str]) -> str:
    if (folder / OVERRIDES).is_file() and TRAJECTORY in missing:
        return (
            "; a run of a sweep or an experiment keeps its trajectory.csv only with "
            f"--keep-trajectories: `pinfollow rerun {folder} --out NEW` rebuilds it"
        )
    if (folder / OVERRIDES).is_file() and CONFIG in missing:
        return "; a run of a sweep or an experiment of an older version (no config.yaml)"
    return " (expected a run folder written by 'pinfollow run', 'serve' or 'device')"


def read_metrics(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A ``metrics.json``: a flat mapping, ``null`` read as NaN.

    Raises:
        PinfollowError: The file cannot be read, is not JSON, or is not a mapping.
    """
    path = Path(path)
    try:
        data = strictjson.read(path)
    except OSError as exc:
        raise PinfollowError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise PinfollowError(f"{path}: not a metrics file ({exc})") from None
    if not isinstance(data, dict):
        raise PinfollowError(f"{path}: not a metrics file (expected a JSON object)")
    return strictjson.numbers_of(data)


__all__ = [
    "BATCH_RUN",
    "CONFIG",
    "DEVICE",
    "FIT",
    "INCOMPLETE",
    "METRICS",
    "OVERRIDES",
    "PLOT",
    "REPLACEABLE",
    "RUN",
    "RUN_FOLDER_FILES",
    "SERVE",
    "TIMING",
    "TRAJECTORY",
    "RunKind",
    "check_complete",
    "RunRecord",
    "RunWriter",
    "check_out",
    "open_run",
    "read_metrics",
]
