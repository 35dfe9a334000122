"""Which channels of a ``Mocap`` stream hold which marker's x, y, z, and in what unit.

The LSL motion-capture apps describe each channel under ``<desc><channels><channel>``
(the XDF MoCap meta-data convention): ``label`` (``HIP_X``), ``marker`` (or ``object``,
for a rigid body), ``type`` (``PositionX`` ...) and ``unit`` (``meters``). A channel is a
marker's coordinate when

1. it names its ``marker`` (or ``object``) and its ``type`` is ``PositionX``, ``PositionY``
   or ``PositionZ``; or else
2. its ``label`` is ``NAME_X``, ``NAME_Y`` or ``NAME_Z`` (also ``NAME.x`` ..., any case).

Other channels (a rigid body's quaternion and error, a frame counter) are left out, and so
is a marker that lacks one of its three coordinates. Each coordinate's unit comes from
its channel's ``unit``; a marker's channel without one is an error.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import PinfollowError
from .trial import metres_per

_LABEL = re.compile(r"^(?P<name>.+?)[_.](?P<axis>[xyzXYZ])$")
_TYPE = {"positionx": 0, "positiony": 1, "positionz": 2}


@dataclass(frozen=True)
class MarkerChannels:
    """The channels of each marker of a stream.

    Attributes:
        names: The markers found (L), in the order of their first channel.
        index: Channel of each coordinate (L × 3).
        scale: Metres per unit of each coordinate (L × 3).
    """

    names: tuple[str, ...]
    index: np.ndarray
    scale: np.ndarray

    def positions(self, samples: np.ndarray) -> np.ndarray:
        """Samples (N × C) as marker positions (N × L × 3) [m]."""
        samples = np.asarray(samples, dtype=float)
        return samples[:, self.index] * self.scale


def marker_channels(
    channels: Sequence[Mapping[str, str]], where: str, count: int | None = None
) -> MarkerChannels:
    """Find each marker's x, y, z channels and units (module docstring).

    Args:
        channels: One mapping per channel of the stream: ``label``, ``marker``,
            ``object``, ``type``, ``unit`` (each optional); empty when the stream
            describes none.
        where: The stream, for messages.
        count: The stream's channel count (default: ``len(channels)``).

    Raises:
        PinfollowError: No marker's coordinates found; a coordinate given twice; a
            marker's channel without a unit, or with one that is not a length.
    """
    found: dict[str, dict[int, tuple[int, str]]] = {}
    for c, ch in enumerate(channels):
        name, axis = _identify(ch)
        if name is None or axis is None:
            continue
        axes = found.setdefault(name, {})
        if axis in axes:
            raise PinfollowError(
                f"{where}: marker {name}'s {'xyz'[axis]} is in channels {axes[axis][0]} and {c}"
            )
        axes[axis] = (c, str(ch.get("unit") or ""))
    complete = {n: a for n, a in found.items() if len(a) == 3}
    if not complete:
        labels = [str(ch.get("label") or "") for ch in channels]
        raise PinfollowError(
            f"{where}: no marker positions found among its {count or len(channels)} channels "
            f"({', '.join(labels[:12]) or 'no labels'}); a marker's channels are labelled "
            "NAME_X, NAME_Y, NAME_Z or carry marker and type PositionX/Y/Z metadata"
        )
    names = tuple(complete)
    index = np.zeros((len(names), 3), dtype=np.intp)
    scale = np.zeros((len(names), 3))
    for i, name in enumerate(names):
        for axis in range(3):
            c, unit = complete[name][axis]
            index[i, axis] = c
            scale[i, axis] = metres_per(unit, f"{where}: channel {c} ({name} {'xyz'[axis]})")
    return MarkerChannels(names, index, scale)


def _identify(ch: Mapping[str, str]) -> tuple[str | None, int | None]:
    """``(marker, axis)`` of a channel, or ``(None, None)`` when it is no marker coordinate."""
    owner = str(ch.get("marker") or ch.get("object") or "").strip()
    kind = str(ch.get("type") or "").strip().lower()
    if owner and kind in _TYPE:
        return owner, _TYPE[kind]
    match = _LABEL.match(str(ch.get("label") or "").strip())
    if match and (not kind or kind in _TYPE):
        return match.group("name"), "xyz".index(match.group("axis").lower())
    return None, None
