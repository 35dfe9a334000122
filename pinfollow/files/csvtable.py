"""Numeric CSV tables from files a user names: read safely, errors that never echo the file.

A run's ``trajectory.csv`` (for ``pinfollow view``) and a recording (``leader.recording``)
are CSV files with a header of column names and rows of numbers. The file named may be
anything — a binary file, a text file that is no table, a line of a gigabyte — so
:func:`read_numeric_csv`:

* reads line by line, at most :data:`MAX_LINE_CHARS` characters a line, and refuses a
  file with NUL bytes or bytes that are not UTF-8 (a binary file); a UTF-8 byte-order
  mark at the start (spreadsheets' "CSV UTF-8") is not part of the first column's name;
* converts the rows to a float array chunk by chunk (no list of strings of the whole file);
* can stop at the first row whose value in one column reaches a limit (a recording needs
  only the samples up to the end of the run);
* says what is wrong by line and column number and by the names it expected, never by
  quoting the file (a file that is not a table might hold anything).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import PinfollowError

#: Longest line read [characters]; a trajectory row of a large model is a few kilobytes.
MAX_LINE_CHARS = 1 << 20
#: The byte-order mark some programs (spreadsheets) write at the start of a UTF-8 file.
_BOM = "\ufeff"
#: Rows converted to floats at a time.
_CHUNK_ROWS = 1 << 14


def read_numeric_csv(
    path: str | os.PathLike[str],
    *,
    what: str = "table",
    stop_column: str | None = None,
    stop_at: float = np.inf,
    check_header: Callable[[list[str]], object] | None = None,
    blank: float | None = None,
) -> tuple[list[str], np.ndarray]:
    """Read a CSV file of a header and rows of numbers.

    Args:
        path: The file.
        what: What the file is, for messages (``"recording"``).
        stop_column: A column (``"t"``): reading stops after the first row whose value
            there is at least ``stop_at`` (that row is kept).
        stop_at: See ``stop_column``.
        check_header: Called with the column names as soon as they are read (to refuse a
            file without the columns needed before reading its rows).
        blank: The value of an empty field (a marker not seen in a motion-capture trial
            is ``nan``); ``None``: an empty field is not a number.

    Returns:
        The column names (stripped) and the rows (K × columns), floats (``nan`` and
        ``inf`` as written).

    Raises:
        PinfollowError: The file is missing, not a text file, has a line longer than
            :data:`MAX_LINE_CHARS`, no header, a row of another length than the header, or
            a field that is not a number (by line and column number).
    """
    path = Path(path)
    if not path.is_file():
        raise PinfollowError(
            f"{path}: {what} not found" if not path.exists() else f"{path}: not a file"
        )
    chunks: list[np.ndarray] = []
    rows: list[list[float]] = []
    header: list[str] | None = None
    stop_index: int | None = None
    try:
        fh = path.open("rb")
    except OSError as exc:
        raise PinfollowError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    with fh:
        line_no = 0
        while True:
            raw = fh.readline(MAX_LINE_CHARS + 1)
            if not raw:
                break
            line_no += 1
            if len(raw) > MAX_LINE_CHARS:
                raise PinfollowError(
                    f"{path}: line {line_no} is longer than {MAX_LINE_CHARS} characters; "
                    f"not a {what} written as CSV"
                )
            if b"\0" in raw:
                raise PinfollowError(f"{path}: a binary file (line {line_no}), not a CSV {what}")
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError:
                raise PinfollowError(
                    f"{path}: not a text file (line {line_no} is not UTF-8), not a CSV {what}"
                ) from None
            if line_no == 1 and text.startswith(_BOM):
                text = text[len(_BOM) :]  # spreadsheets write one ("UTF-8 with BOM")
            if not text.strip():
                continue
            try:
                fields = next(csv.reader([text]))
            except csv.Error:
                raise PinfollowError(f"{path}: line {line_no} is not a CSV line") from None
            if header is None:
                header = [f.strip() for f in fields]
                if check_header is not None:
                    check_header(header)
                if stop_column is not None and stop_column in header:
                    stop_index = header.index(stop_column)
                continue
            if len(fields) != len(header):
                raise PinfollowError(
                    f"{path}: line {line_no} has {len(fields)} field"
                    f"{'' if len(fields) == 1 else 's'}, the header {len(header)}; "
                    f"not a {what} table"
                )
            try:
                if blank is None:
                    values = [float(f) for f in fields]
                else:
                    values = [float(f) if f.strip() else blank for f in fields]
            except ValueError:
                bad = next(
                    i
                    for i, f in enumerate(fields)
                    if not _is_number(f) and not (blank is not None and not f.strip())
                )
                raise PinfollowError(
                    f"{path}: line {line_no}, column {bad + 1}: not a number; a {what} holds "
                    "numbers below its header"
                ) from None
            rows.append(values)
            if len(rows) == _CHUNK_ROWS:
                chunks.append(np.array(rows, dtype=float))
                rows = []
            if stop_index is not None and values[stop_index] >= stop_at:
                break
    if header is None:
        raise PinfollowError(f"{path}: empty {what} file (no header)")
    if rows or not chunks:
        chunks.append(np.array(rows, dtype=float).reshape(len(rows), len(header)))
    return header, np.vstack(chunks)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
