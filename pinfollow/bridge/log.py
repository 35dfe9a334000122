"""Streaming run logs: a trajectory written in chunks from a writer thread, in bounded memory.

The control loop hands each row to :class:`TrajectoryLog.append`, which formats it
(``repr`` of each value, the shortest text that reads back to the same float) after the
tick's answer has gone out; every ``chunk_rows`` rows the text goes through a bounded
queue to a writer thread that appends it to ``<path>.partial`` and flushes, so a killed
process leaves every chunk written so far. The writer holds the interpreter lock only to
pick up a chunk (the write itself releases it), so it never keeps the loop waiting.
:meth:`TrajectoryLog.close` renames the file to its name. Serve and the device log into
the staging folder of their run folder (:class:`pinfollow.sim.outputs.RunWriter`), which
names the files and completes the folder.
"""

from __future__ import annotations

import contextlib
import os
import queue
import threading
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..errors import OutputError
from ..sim.outputs import RunWriter
from .timing import background_thread

#: Rows per chunk handed to the writer thread.
CHUNK_ROWS = 1024
#: Chunks that may wait for the writer (bounds the memory: at 40 columns, about 20 MB).
QUEUE_CHUNKS = 32
PARTIAL_SUFFIX = ".partial"


class TrajectoryLog:
    """``trajectory.csv`` written while the run goes on, in bounded memory.

    Args:
        path: The final CSV path; rows go to ``path + ".partial"`` until :meth:`close`.
        columns: Column names, in order.
        chunk_rows: Rows per chunk.

    Attributes:
        rows: Rows appended so far.
    """

    def __init__(
        self, path: str | os.PathLike[str], columns: list[str], chunk_rows: int = CHUNK_ROWS
    ):
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + PARTIAL_SUFFIX)
        self.columns = list(columns)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh: TextIO = self.partial.open("w", encoding="utf-8", newline="")
            self._fh.write(",".join(self.columns) + "\n")
            self._fh.flush()
        except OSError as exc:
            raise OutputError(f"cannot be written: {exc.strerror or exc}", self.path) from None
        self._chunk_rows = int(chunk_rows)
        self._lines: list[str] = []
        self.rows = 0
        self._queue: queue.Queue[str | None] = queue.Queue(maxsize=QUEUE_CHUNKS)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._write, name="pinfollow-log", daemon=True)
        self._thread.start()
        self._closed = False

    def append(self, row: np.ndarray) -> None:
        """Add one row (C values, in :attr:`columns` order)."""
        self._lines.append(",".join(map(repr, row.tolist())))
        self.rows += 1
        if len(self._lines) == self._chunk_rows:
            self._hand_over()

    def _hand_over(self) -> None:
        if self._error is not None:
            self._lines = []  # nothing more can be written: the memory stays bounded
            raise self._output_error() from self._error
        if self._lines:
            self._lines.append("")  # the last line's newline
            self._queue.put("\n".join(self._lines))
            self._lines = []

    def _write(self) -> None:
        background_thread()
        while True:
            text = self._queue.get()
            if text is None:
                return
            if self._error is not None:
                continue  # keep draining: the loop must never wait on a full queue
            try:
                self._fh.write(text)
                self._fh.flush()
            except BaseException as exc:  # reported to the loop at its next hand-over
                self._error = exc

    def close(self) -> Path:
        """Write what is left, stop the writer and rename the file into place."""
        if self._closed:
            return self.path
        self._closed = True
        if self._error is None and self._lines:
            self._lines.append("")
            self._queue.put("\n".join(self._lines))
        self._lines = []
        self._queue.put(None)
        self._thread.join()
        try:
            if self._error is None:
                self._fh.flush()
                os.fsync(self._fh.fileno())
        except OSError as exc:
            self._error = exc
        finally:
            try:
                self._fh.close()
            except OSError as exc:
                self._error = self._error or exc
        if self._error is not None:
            raise self._output_error()
        try:
            os.replace(self.partial, self.path)
        except OSError as exc:
            raise OutputError(f"cannot be written: {exc.strerror or exc}", self.path) from None
        return self.path

    def _output_error(self) -> OutputError:
        """The writer's error as an :class:`OutputError` naming the file (the rows so far stay)."""
        err = self._error
        why = (err.strerror or str(err)) if isinstance(err, OSError) else f"{err!r}"
        return OutputError(f"cannot be written: {why}", self.path)


def finish_session(
    writer: RunWriter,
    log: TrajectoryLog,
    metrics: dict[str, Any],
    timing: dict[str, Any],
    config_text: str,
    failure: BaseException | None = None,
) -> Path | None:
    """Complete a session's run folder: trajectory.csv, metrics.json, timing.json, config.yaml.

    The rows were streamed into the staging folder as the session went (a killed process
    leaves them there, marked). See :meth:`pinfollow.sim.outputs.RunWriter.finish`: a
    session that ended normally is put in place of ``--out``; one that ended by
    ``failure``, or whose files could not all be written, keeps what was written, marked;
    one that failed before any row was logged (the device never connected) leaves
    ``--out`` as it was.
    """
    if failure is not None and log.rows == 0:
        with contextlib.suppress(OutputError):
            log.close()
        writer.discard()
        return None
    return writer.finish(
        [
            log.close,
            lambda: writer.write_metrics(metrics),
            lambda: writer.write_timing(timing),
            lambda: writer.write_config(config_text),
        ],
        failure,
    )
