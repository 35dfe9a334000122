"""Writing trials as C3D (ezc3d), XDF (:mod:`pinfollow.mocap.xdf`) and CSV files.

What :mod:`pinfollow.mocap.readers` reads back: a trial written and read again gives the
same times and positions (to the file's precision: C3D and XDF store float32).
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import PinfollowError
from ..files.atomic import write_bytes, write_text
from .readers import optional
from .trial import MarkerTrial, metres_per
from .xdf import XdfStream, write_xdf

#: The most frames ezc3d writes in a C3D file (the header's 16-bit frame numbers): it cuts
#: a longer trial there without a word, so :func:`write_c3d` refuses one.
C3D_MAX_FRAMES = 65535


def write_c3d(
    path: str | os.PathLike[str],
    trial: MarkerTrial,
    *,
    unit: str = "mm",
    zeros: np.ndarray | None = None,
) -> None:
    """Write a trial as a C3D file (points only).

    A marker not seen (NaN) is written as a point with residual −1, as Vicon and Motive
    write one; ``zeros`` (N × L, bool) writes chosen points as exact zeros with a valid
    residual instead, as some exporters do.

    Args:
        path: The file.
        trial: Times must be evenly spaced (a C3D file has one rate).
        unit: ``POINT:UNITS`` (``mm``, ``m``; an empty string writes no unit).
        zeros: Points to write as exporter zeros.
    """
    ezc3d = optional("ezc3d", "writing a .c3d file")
    if len(trial) > 1 and not np.allclose(np.diff(trial.t), np.diff(trial.t)[0], rtol=1e-6):
        raise PinfollowError(f"{path}: a C3D file needs evenly spaced frames")
    if len(trial) > C3D_MAX_FRAMES:
        raise PinfollowError(
            f"{path}: {len(trial)} frames do not fit a C3D file written by ezc3d (its header "
            f"counts frames in 16 bits: {C3D_MAX_FRAMES} at most); write an .xdf or .csv file"
        )
    scale = metres_per(unit, "unit") if unit else 1.0
    rate = trial.rate if len(trial) > 1 else 100.0
    c3d = ezc3d.c3d()
    point = c3d["parameters"]["POINT"]
    point["RATE"]["value"] = [float(rate)]
    point["LABELS"]["value"] = list(trial.labels)
    point["UNITS"]["value"] = [unit] if unit else []
    n, L = len(trial), len(trial.labels)
    pts = np.ones((4, L, n))
    xyz = np.transpose(np.asarray(trial.positions), (2, 1, 0)) / scale  # 3 × L × N
    missing = np.asarray(np.isnan(xyz).any(axis=0))  # L × N
    residuals = np.zeros((1, L, n))
    residuals[0][missing] = -1.0
    xyz = np.where(missing[None], 0.0, xyz)
    if zeros is not None:
        z = np.asarray(zeros, dtype=bool).T
        xyz[:, z] = 0.0
        residuals[0][z] = 0.0
    pts[:3] = xyz
    c3d["data"]["points"] = pts
    c3d["data"]["meta_points"]["residuals"] = residuals
    first = int(round(trial.t[0] * rate))
    if first:
        c3d["header"]["points"]["first_frame"] = first
    with tempfile.TemporaryDirectory() as folder:  # ezc3d writes a path; the file goes whole
        tmp = Path(folder) / "trial.c3d"
        c3d.write(str(tmp))
        write_bytes(path, tmp.read_bytes())


def mocap_channels(labels: Sequence[str], unit: str = "meters") -> list[dict[str, str]]:
    """Channel descriptions of a Mocap stream: ``NAME_X``, ``NAME_Y``, ``NAME_Z`` per marker.

    Each with ``marker``, ``type`` (``PositionX`` ...) and ``unit``: the XDF MoCap
    convention the LSL motion-capture apps follow.
    """
    return [
        {"label": f"{name}_{axis}", "marker": name, "type": f"Position{axis}", "unit": unit}
        for name in labels
        for axis in "XYZ"
    ]


def mocap_stream(
    trial: MarkerTrial,
    *,
    name: str = "Mocap",
    unit: str = "meters",
    describe: bool = True,
    zeros: np.ndarray | None = None,
) -> XdfStream:
    """A trial as an XDF stream of type ``Mocap`` (float32, three channels per marker).

    Args:
        trial: The trial (positions NaN where not seen, written as NaN).
        name: The stream's name.
        unit: Channel unit (``meters``, ``millimeters``).
        describe: Write the channel descriptions (labels, marker, type, unit).
        zeros: Samples (N × L, bool) to write as exporter zeros.
    """
    scale = metres_per(unit, "unit")
    values = np.asarray(trial.positions, dtype=float) / scale
    stamps = np.asarray(trial.t, dtype=float)
    if zeros is not None:
        values = values.copy()
        values[np.asarray(zeros, dtype=bool)] = 0.0
    return XdfStream(
        name=name,
        type="Mocap",
        samples=values.reshape(len(trial), -1),
        time_stamps=stamps,
        nominal_srate=trial.rate if len(trial) > 1 else 0.0,
        channels=mocap_channels(trial.labels, unit) if describe else (),
        source_id=f"{name}-synthetic",
        clock_offsets=[(float(stamps[0]), 0.0), (float(stamps[-1]), 0.0)],  # one machine
    )


def write_xdf_trial(
    path: str | os.PathLike[str],
    trial: MarkerTrial,
    *,
    name: str = "Mocap",
    unit: str = "meters",
    others: Sequence[XdfStream] = (),
    zeros: np.ndarray | None = None,
) -> None:
    """Write a trial as an XDF file with one ``Mocap`` stream (and ``others`` after it)."""
    write_xdf(path, [mocap_stream(trial, name=name, unit=unit, zeros=zeros), *others])


def write_csv(path: str | os.PathLike[str], trial: MarkerTrial) -> None:
    """Write a trial as CSV: ``t, NAME.x, NAME.y, NAME.z, ...`` [s, m]; not seen: empty."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["t"] + [f"{n}.{a}" for n in trial.labels for a in "xyz"])
    flat = np.asarray(trial.positions).reshape(len(trial), -1)
    for t, row in zip(trial.t, flat, strict=True):
        w.writerow([repr(float(t))] + ["" if np.isnan(v) else repr(float(v)) for v in row])
    write_text(path, buf.getvalue())
