"""What ``pinfollow ik`` writes: the angles (a ``leader.recording``), ``ik.json``, the plot.

* ``trajectory.csv``: ``t`` [s] (from 0 at the trial's first frame) and ``q.<joint>`` of
  every joint (``q.<joint>.<i>`` for a joint of several coordinates), the layout a run's
  ``trajectory.csv`` has and ``leader.recording`` replays;
* ``ik.json``: the figures of :func:`summary`;
* ``residual.png``: each marker's error and the RMS over time, held frames shaded.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..files.atomic import atomic_open
from ..sim.trajectory import coordinate_names
from .conversion import Conversion
from .ik import IKFlag, rms_of
from .trial import gaps


def write_angles(
    path: str | os.PathLike[str], model: pin.Model, t: np.ndarray, q: np.ndarray
) -> Path:
    """Write ``t`` and ``q.<joint>`` columns as CSV (whole or not at all), numbers by repr."""
    path = Path(path)
    with atomic_open(path, newline="") as fh:
        csv.writer(fh).writerow(["t", *coordinate_names(model, "q", tangent=False)])
        table = np.column_stack([t, q]).tolist()
        fh.writelines(",".join(map(repr, row)) + "\r\n" for row in table)
    return path


def _number(value: float) -> float | None:
    """A float for JSON: ``None`` for NaN (a marker never used)."""
    return None if value != value else float(value)


def _runs(mask: np.ndarray, t: np.ndarray) -> list[list[float]]:
    return [[a, b] for a, b in gaps(~mask, t)]


def summary(conv: Conversion, model: pin.Model) -> dict[str, Any]:
    """The figures of ``ik.json``.

    Keys: ``trial``, ``stream``, ``frames``, ``rate_hz``, ``duration_s``,
    ``time_offset_s`` (the trial's first time stamp), ``markers`` (the names),
    ``rms_m`` (over every marker error used), ``rms_per_marker_m``, ``max_error_m``,
    ``seen_fraction`` (per marker), ``flagged`` (frames per flag), ``flagged_spans`` (per
    flag, the spans ``[t_first, t_last]`` [s] of the frames it flags), ``held`` (the spans of
    frames with held joints, ``[t_first, t_last]`` [s]), ``held_frames`` (per joint, the
    frames it was held in), ``gaps`` (per marker, the spans it was not seen),
    ``posture`` (the starting posture by joint), ``static`` (spread and residual per
    marker [m], calibrated markers; ``null`` without one) and ``solver``.
    """
    res = conv.result
    used = ~np.isnan(res.errors) & ~res.held_whole[:, None]
    names = list(res.markers)
    per_marker = {
        n: _number(rms_of(np.where(used[:, m], res.errors[:, m], np.nan)))
        for m, n in enumerate(names)
    }
    errors_used = res.errors[used]
    flags = {
        f.name.lower(): int(np.count_nonzero(res.flags & int(f)))
        for f in IKFlag
        if f.name is not None
    }
    posture = {}
    held_frames = {}
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        coords = res.held[:, joint.idx_v : joint.idx_v + joint.nv].any(axis=1)
        held_frames[str(model.names[jid])] = int(np.count_nonzero(coords))
        values = conv.posture[joint.idx_q : joint.idx_q + joint.nq]
        posture[str(model.names[jid])] = float(values[0]) if joint.nq == 1 else values.tolist()
    static = None
    if conv.static is not None:
        static = {
            "frames": conv.static.frames,
            "spread_m": conv.static.spread,
            "residual_m": conv.static.residual,
            "calibrated": list(conv.static.calibrated),
        }
    return {
        "trial": conv.trial.source,
        "stream": conv.trial.stream,
        "frames": len(res),
        "rate_hz": conv.trial.rate,
        "duration_s": float(res.t[-1] - res.t[0]),
        "time_offset_s": conv.time_offset,
        "markers": names,
        "rms_m": rms_of(errors_used) if errors_used.size else None,
        "rms_per_marker_m": per_marker,
        "max_error_m": float(errors_used.max()) if errors_used.size else None,
        "seen_fraction": {
            n: float((~np.isnan(res.errors[:, m])).mean()) for m, n in enumerate(names)
        },
        "flagged": flags,
        "flagged_spans": {
            f.name.lower(): _runs((res.flags & int(f)) != 0, res.t)
            for f in IKFlag
            if f.name is not None
        },
        "held": _runs(np.asarray(res.held.any(axis=1)), res.t),
        "held_frames": held_frames,
        "gaps": {n: _runs(np.isnan(res.errors[:, m]), res.t) for m, n in enumerate(names)},
        "posture": posture,
        "static": static,
        "solver": {
            "compiled": conv.compiled,
            "iterations_mean": float(res.iterations.mean()),
            "iterations_max": int(res.iterations.max()),
        },
    }


#: Frames a plot draws at most: a longer trial is drawn as the largest error of each bin
#: of consecutive frames (a 10-minute trial at 200 Hz in 2000 bins of 60 frames).
PLOT_POINTS = 2000


def binned_max(
    t: np.ndarray, values: np.ndarray, bins: int = PLOT_POINTS
) -> tuple[np.ndarray, np.ndarray]:
    """``(t, values)`` in ``bins`` bins of consecutive frames, each bin's largest value.

    Each bin gives its first time and its largest finite value per column (NaN when it has
    none); ``(t, values)`` come back unchanged when there are no more frames than bins.

    Args:
        t: Frame times (N,) [s].
        values: Values per frame (N × K).
        bins: How many bins at most.
    """
    n = len(t)
    if n <= bins:
        return t, values
    edges = np.linspace(0, n, bins + 1).astype(int)
    filled = np.where(np.isnan(values), -np.inf, values)
    peaks = np.maximum.reduceat(filled, edges[:-1], axis=0)
    return t[edges[:-1]], np.where(np.isneginf(peaks), np.nan, peaks)


def plot_residuals(conv: Conversion, path: str | os.PathLike[str], title: str = "") -> Path:
    """Each marker's error [mm] over time, the RMS in black, frames with held joints shaded.

    A trial of more than :data:`PLOT_POINTS` frames is drawn by :func:`binned_max`: each
    point is the largest error of its bin, so no peak is lost to the thinning.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    res = conv.result
    t, values = binned_max(res.t, np.column_stack([res.errors, res.rms]))
    per_bin = len(res.t) > len(t)
    fig, ax = plt.subplots(figsize=(10, 4.5), constrained_layout=True)
    for m, name in enumerate(res.markers):
        ax.plot(t, 1e3 * values[:, m], lw=0.8, alpha=0.8, label=name)
    ax.plot(t, 1e3 * values[:, -1], color="k", lw=1.5, label="RMS")
    for a, b in _runs(np.asarray(res.held.any(axis=1)), res.t):
        ax.axvspan(a, b, color="tab:red", alpha=0.15, lw=0)
    ax.set_xlabel("t [s]")
    label = "marker error ‖x_m(q) − x̂_m‖ [mm]"
    if per_bin:
        label += f"\n(largest of each {len(res.t) / len(t):.3g} frames)"
    ax.set_ylabel(label)
    ax.set_title(title or "marker errors (shaded: frames with held joints)")
    ax.legend(loc="upper right", fontsize=7, ncol=min(6, len(res.markers) + 1))
    ax.set_ylim(bottom=0)
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, dpi=110, format="png")
    plt.close(fig)
    return path
