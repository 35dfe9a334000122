"""Streaming run logs: trajectory.csv in chunks from a writer thread, final files in one place.

The control loop hands each row to :class:`TrajectoryLog.append`, which formats it
(``repr`` of each value, the shortest text that reads back to the same float) after the
tick's answer has gone out; every ``chunk_rows`` rows the text goes through a bounded
queue to a writer thread that appends it to ``DIR/trajectory.csv.partial`` and flushes,
so a killed process leaves every chunk written so far. The writer holds the interpreter
lock only to pick up a chunk (the write itself releases it), so it never keeps the loop
waiting. :func:`finalize_run` renames the file to ``trajectory.csv`` and writes
``metrics.json``, ``timing.json`` and ``config.yaml`` through :mod:`pinfollow.files.atomic`
(each file whole or not at all); it is the one place where a run folder is completed.
"""

from __future__ import annotations

import os
import queue
import threading
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..files.atomic import write_json, write_text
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
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: TextIO = self.partial.open("w", encoding="utf-8", newline="")
        self._fh.write(",".join(self.columns) + "\n")
        self._fh.flush()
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
            raise OSError(f"{self.partial}: writing the log failed: {self._error}") from self._error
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
            try:
                self._fh.write(text)
                self._fh.flush()
            except BaseException as exc:  # reported to the loop at its next hand-over
                self._error = exc
                return

    def close(self) -> Path:
        """Write what is left, stop the writer and rename the file into place."""
        if self._closed:
            return self.path
        self._closed = True
        self._hand_over()
        self._queue.put(None)
        self._thread.join()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        if self._error is not None:
            raise OSError(f"{self.partial}: writing the log failed: {self._error}")
        os.replace(self.partial, self.path)
        return self.path


def finalize_run(
    out: Path,
    log: TrajectoryLog,
    metrics: dict[str, Any],
    timing: dict[str, Any],
    config_text: str,
) -> list[Path]:
    """Complete a run folder: trajectory.csv, metrics.json, timing.json, config.yaml.

    Returns:
        The files written.
    """
    written = [log.close()]
    written.append(write_json(out / "metrics.json", metrics))
    written.append(write_json(out / "timing.json", timing))
    written.append(write_text(out / "config.yaml", config_text))
    return written
