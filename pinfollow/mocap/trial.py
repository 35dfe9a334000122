"""A motion-capture trial: marker positions over time, in the lab frame, in metres."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import PinfollowError, suggest

#: Metres per unit, by the names files and streams give units (lower case).
UNITS = {
    "m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
    "cm": 1e-2, "centimeter": 1e-2, "centimeters": 1e-2, "centimetre": 1e-2, "centimetres": 1e-2,
    "mm": 1e-3, "millimeter": 1e-3, "millimeters": 1e-3, "millimetre": 1e-3, "millimetres": 1e-3,
}  # fmt: skip


def metres_per(unit: str, where: str) -> float:
    """Metres per ``unit`` (``mm``, ``meters`` ...); :class:`PinfollowError` naming ``where``."""
    text = str(unit).strip()
    if not text:
        raise PinfollowError(f"{where}: no unit is given (expected one of m, cm, mm)")
    try:
        return UNITS[text.lower()]
    except KeyError:
        raise PinfollowError(
            f"{where}: unknown unit {text!r} (expected one of m, cm, mm, or their names)"
        ) from None


@dataclass(frozen=True)
class MarkerTrial:
    """Marker positions over time, as a file or a stream gave them.

    Attributes:
        t: Frame times (N,) [s], increasing.
        labels: The markers' names (L).
        positions: Positions (N × L × 3) [m] in the lab frame; NaN where a marker was not
            seen (C3D residual < 0, empty cells, NaN, or the exact zeros some exporters
            write for a missing marker).
        source: Where it came from (a file, a stream), for messages.
        stream: The XDF stream it came from, when it did.

    Raises:
        PinfollowError: Times not finite or not increasing, infinite positions, shapes
            that do not match.
    """

    t: np.ndarray
    labels: tuple[str, ...]
    positions: np.ndarray
    source: str = "trial"
    stream: str | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float).reshape(-1)
        positions = np.array(self.positions, dtype=float)
        labels = tuple(str(x) for x in self.labels)
        if positions.shape != (t.size, len(labels), 3):
            raise PinfollowError(
                f"{self.source}: positions of shape {positions.shape} for {t.size} frames of "
                f"{len(labels)} markers"
            )
        if t.size == 0:
            raise PinfollowError(f"{self.source}: the trial has no frame")
        if not np.isfinite(t).all():
            k = int(np.flatnonzero(~np.isfinite(t))[0])
            raise PinfollowError(
                f"{self.source}: the time of frame {k} is {t[k]} (times must be finite)"
            )
        back = np.flatnonzero(np.diff(t) <= 0)
        if back.size:
            k = int(back[0]) + 1
            raise PinfollowError(
                f"{self.source}: times must increase; frame {k} (t = {t[k]:g} s) is not after the one before"
            )
        inf = np.argwhere(np.isinf(positions))
        if inf.size:
            k, m, _ = (int(v) for v in inf[0])
            raise PinfollowError(
                f"{self.source}: marker {labels[m]} is infinite in frame {k} (t = {t[k]:g} s); "
                "a marker not seen is NaN, never inf"
            )
        positions[(positions == 0.0).all(axis=2)] = np.nan  # exporter zeros: not seen
        positions.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "labels", labels)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def rate(self) -> float:
        """The median frame rate [Hz] (NaN for one frame)."""
        return float(1.0 / np.median(np.diff(self.t))) if self.t.size > 1 else float("nan")

    def select(self, names: Sequence[str]) -> np.ndarray:
        """The positions of ``names``, in that order (N × M × 3) [m].

        Raises:
            PinfollowError: A name the trial does not have, with the labels it has.
        """
        index = {label: i for i, label in enumerate(self.labels)}
        missing = [n for n in names if n not in index]
        if missing:
            hints = "".join(suggest(n, self.labels) for n in missing[:3])
            raise PinfollowError(
                f"{self.source}: no marker {', '.join(missing)} in the trial.{hints} "
                f"It has {', '.join(self.labels) or 'no marker'}"
            )
        return self.positions[:, [index[n] for n in names]]


def frame_ranges(frames: np.ndarray, t: np.ndarray, limit: int = 3) -> str:
    """``"12-40 (t = 0.06-0.2 s), 90 (t = 0.45 s)"``: runs of frame indices, the first few."""
    frames = np.asarray(frames, dtype=int)
    if frames.size == 0:
        return ""
    breaks = np.flatnonzero(np.diff(frames) > 1)
    starts = np.concatenate([[frames[0]], frames[breaks + 1]])
    stops = np.concatenate([frames[breaks], [frames[-1]]])
    parts = []
    for a, b in zip(starts[:limit], stops[:limit], strict=True):
        if a == b:
            parts.append(f"{a} (t = {t[a]:g} s)")
        else:
            parts.append(f"{a}-{b} (t = {t[a]:g}-{t[b]:g} s)")
    more = len(starts) - limit
    return ", ".join(parts) + (f" and {more} more" if more > 0 else "")


def gaps(seen: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """Runs of frames where a marker was not seen, as ``(t_first, t_last)`` [s]."""
    missing = np.flatnonzero(~np.asarray(seen, dtype=bool))
    if missing.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(missing) > 1)
    starts = np.concatenate([[missing[0]], missing[breaks + 1]])
    stops = np.concatenate([missing[breaks], [missing[-1]]])
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, stops, strict=True)]
