"""Reading trials: C3D (ezc3d), XDF (pyxdf) and CSV files, as :class:`MarkerTrial`.

* ``.c3d``: the points of ``POINT:LABELS`` (and ``LABELS2`` ...), scaled by
  ``POINT:UNITS``, at ``POINT:RATE`` from the header's first frame; a point with a
  residual below 0 is not seen (ezc3d reads it as NaN).
* ``.xdf``: the stream of type ``Mocap`` (:mod:`pinfollow.mocap.channels` finds each
  marker's channels and units), its time stamps as pyxdf gives them (clock offsets
  applied, jitter removed).
* ``.csv``: a header ``t, NAME.x, NAME.y, NAME.z, ...`` and one row per frame; ``t`` [s],
  positions [m]; an empty cell or ``nan`` is a marker not seen. Other columns are left out.

Everywhere the exact zeros some exporters write for a missing marker count as not seen.
Errors are :class:`~pinfollow.errors.PinfollowError` naming the file and what is wrong.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PinfollowError
from ..files.csvtable import read_numeric_csv
from .channels import marker_channels
from .trial import MarkerTrial, metres_per

#: The suffixes :func:`read_trial` reads.
SUFFIXES = (".c3d", ".xdf", ".csv")
INSTALL = "pip install 'pinfollow[mocap]'"


def optional(module: str, what: str) -> Any:
    """Import ``module`` (ezc3d, pyxdf), or say which extra to install."""
    try:
        return __import__(module)
    except ImportError as exc:
        raise PinfollowError(f"{what} needs {module} ({exc}); install it with: {INSTALL}") from None


def read_trial(path: str | os.PathLike[str], *, stream: str | None = None) -> MarkerTrial:
    """Read a ``.c3d``, ``.xdf`` or ``.csv`` trial (chosen by the suffix).

    Args:
        path: The file.
        stream: For an XDF file: the name of the ``Mocap`` stream to read, when it has
            several.

    Raises:
        PinfollowError: An unknown suffix, a missing file, or what the reader refuses.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise PinfollowError(
            f"{path}: a trial is a {', '.join(SUFFIXES)} file; got the suffix {path.suffix!r}"
        )
    if not path.is_file():
        raise PinfollowError(f"{path}: no such file")
    if suffix == ".c3d":
        return read_c3d(path)
    if suffix == ".xdf":
        return read_xdf(path, stream=stream)
    return read_csv(path)


# -- C3D --------------------------------------------------------------------------------------


def _c3d_labels(point: dict[str, Any]) -> list[str]:
    labels = list(point.get("LABELS", {}).get("value", []))
    k = 2
    while f"LABELS{k}" in point:  # more than 255 points
        labels += list(point[f"LABELS{k}"]["value"])
        k += 1
    return [str(x).strip() for x in labels]


def read_c3d(path: str | os.PathLike[str]) -> MarkerTrial:
    """Read a C3D file's points (module docstring)."""
    path = Path(path)
    ezc3d = optional("ezc3d", "reading a .c3d file")
    with open(path, "rb") as f:
        head = f.read(2)
    if len(head) < 2 or head[1] != 0x50:  # byte 2 of every C3D file is 0x50
        raise PinfollowError(f"{path}: not a C3D file (its header is not a C3D header)")
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as exc:  # noqa: BLE001 (ezc3d raises RuntimeError, IOError, ...)
        raise PinfollowError(f"{path}: not a readable C3D file ({exc})") from None
    point = c3d["parameters"].get("POINT", {})
    labels = _c3d_labels(point)
    units = [str(u).strip() for u in point.get("UNITS", {}).get("value", [])]
    if not units or not units[0]:
        raise PinfollowError(
            f"{path}: POINT:UNITS is missing or empty, so the positions have no unit "
            "(expected mm, cm or m)"
        )
    scale = metres_per(units[0], f"{path}: POINT:UNITS")
    rate = c3d["header"]["points"]["frame_rate"]
    if not (isinstance(rate, (int, float)) and rate > 0 and math.isfinite(rate)):
        raise PinfollowError(f"{path}: the point rate is {rate!r} (expected a positive rate [Hz])")
    points = np.asarray(c3d["data"]["points"], dtype=float)  # 4 × L × N
    if points.shape[1] != len(labels):
        raise PinfollowError(f"{path}: {points.shape[1]} points for {len(labels)} labels")
    positions = np.transpose(points[:3], (2, 1, 0)) * scale  # N × L × 3
    residuals = c3d["data"]["meta_points"].get("residuals")
    if residuals is not None and np.size(residuals):
        invalid = np.asarray(residuals)[0].T < 0  # N × L
        positions[invalid] = np.nan
    first = int(c3d["header"]["points"]["first_frame"])
    t = (first + np.arange(positions.shape[0])) / float(rate)
    return MarkerTrial(t, tuple(labels), positions, source=str(path))


# -- XDF --------------------------------------------------------------------------------------


def _text(node: Any) -> str:
    """The text of a value of pyxdf's XML dicts (each value a list of one string)."""
    if isinstance(node, list):
        node = node[0] if node else ""
    return "" if node is None else str(node)


def xdf_channels(info: dict[str, Any]) -> list[dict[str, str]]:
    """The channel descriptions of a stream header as pyxdf read it."""
    desc = info.get("desc") or [None]
    desc = desc[0] if isinstance(desc, list) else desc
    if not isinstance(desc, dict):
        return []
    channels = (desc.get("channels") or [None])[0]
    if not isinstance(channels, dict):
        return []
    out = []
    for ch in channels.get("channel") or []:
        if isinstance(ch, dict):
            out.append({k: _text(v) for k, v in ch.items()})
    return out


def read_xdf(path: str | os.PathLike[str], *, stream: str | None = None) -> MarkerTrial:
    """Read the ``Mocap`` stream of an XDF file (module docstring)."""
    path = Path(path)
    with open(path, "rb") as f:
        if f.read(4) != b"XDF:":
            raise PinfollowError(f"{path}: not an XDF file (it does not start with 'XDF:')")
    pyxdf = optional("pyxdf", "reading an .xdf file")
    try:
        streams, _ = pyxdf.load_xdf(str(path))
    except Exception as exc:  # noqa: BLE001 (pyxdf raises what its parsing meets)
        raise PinfollowError(
            f"{path}: not a readable XDF file ({type(exc).__name__}: {exc})"
        ) from None
    described = [(_text(s["info"].get("name")), _text(s["info"].get("type"))) for s in streams]
    mocap = [s for s in streams if _text(s["info"].get("type")).lower() == "mocap"]
    listing = ", ".join(f"{n} (type {t})" for n, t in described) or "none"
    if stream is not None:
        mocap = [s for s in mocap if _text(s["info"].get("name")) == stream]
        if not mocap:
            raise PinfollowError(
                f"{path}: no Mocap stream named {stream!r}; its streams: {listing}"
            )
    if not mocap:
        raise PinfollowError(f"{path}: no stream of type Mocap; its streams: {listing}")
    if len(mocap) > 1:
        names = ", ".join(_text(s["info"].get("name")) for s in mocap)
        raise PinfollowError(
            f"{path}: {len(mocap)} Mocap streams ({names}): name the one to read (--stream NAME)"
        )
    s = mocap[0]
    name = _text(s["info"].get("name"))
    where = f"{path}: stream {name}"
    count = int(_text(s["info"].get("channel_count")) or 0)
    found = marker_channels(xdf_channels(s["info"]), where, count)
    samples = np.asarray(s["time_series"], dtype=float)
    stamps = np.asarray(s["time_stamps"], dtype=float)
    if samples.ndim != 2 or samples.shape[0] == 0:
        raise PinfollowError(f"{where}: no samples")
    return MarkerTrial(stamps, found.names, found.positions(samples), source=str(path), stream=name)


# -- CSV --------------------------------------------------------------------------------------


def csv_columns(header: list[str]) -> dict[str, dict[int, int]]:
    """Marker → {axis: column} of the ``NAME.x``, ``NAME.y``, ``NAME.z`` columns of a header."""
    columns: dict[str, dict[int, int]] = {}
    for c, h in enumerate(header):
        name, dot, axis = h.rpartition(".")
        if dot and name and axis.lower() in ("x", "y", "z"):
            columns.setdefault(name, {})["xyz".index(axis.lower())] = c
    return columns


def read_csv(path: str | os.PathLike[str]) -> MarkerTrial:
    """Read a CSV trial: ``t, NAME.x, NAME.y, NAME.z, ...`` [s, m] (module docstring).

    Read with :func:`pinfollow.files.csvtable.read_numeric_csv`: errors say the line and
    column, never the file's content.
    """
    path = Path(path)
    layout = "a trial CSV has a header t, NAME.x, NAME.y, NAME.z, ..."

    def check(header: list[str]) -> None:
        if "t" not in header:
            raise PinfollowError(f"{path}: no column t; {layout}")
        if not any(len(axes) == 3 for axes in csv_columns(header).values()):
            raise PinfollowError(f"{path}: no marker columns NAME.x, NAME.y, NAME.z; {layout}")

    header, data = read_numeric_csv(path, what="trial", check_header=check, blank=math.nan)
    if data.shape[0] == 0:
        raise PinfollowError(f"{path}: a header and no frame")
    columns = csv_columns(header)
    labels = [n for n, axes in columns.items() if len(axes) == 3]
    picked = [columns[n][a] for n in labels for a in range(3)]
    positions = data[:, picked].reshape(data.shape[0], len(labels), 3)
    return MarkerTrial(data[:, header.index("t")], tuple(labels), positions, source=str(path))
