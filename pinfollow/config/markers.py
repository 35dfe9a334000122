"""``markers:`` → the marker set of a model, each marker checked against the model's frames.

The section is read by ``pinfollow ik`` and the live marker source
(:mod:`pinfollow.mocap`); a run ignores it. Its form (``docs/mocap.md``)::

    markers:
      set:
        NAME: {frame: FRAME, at: [x, y, z], weight: w}   # at [m] in FRAME; left out: calibrated
      world: {xyz: [x, y, z], rpy: [r, p, y]}            # the lab frame in the model's world

``weight`` is positive (default 1); ``world`` is a placement as ``model.base_placement``
(default: the identity).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ConfigError, UnknownFrameError
from ..models.placement import parse_placement, placement_to_dict
from .reader import Reader, kind

#: The keys of one marker of ``markers.set``.
MARKER_KEYS = ("frame", "at", "weight")
#: The keys of ``markers``.
SECTION_KEYS = ("set", "world")


@dataclass(frozen=True)
class MarkerEntry:
    """One marker of ``markers.set``, checked.

    Attributes:
        name: The marker's label in trials and streams.
        frame: The model frame it is fixed on.
        at: Its position in that frame [m], or ``None`` (to calibrate).
        weight: Its weight in the inverse kinematics' sum [1].
    """

    name: str
    frame: str
    at: tuple[float, float, float] | None
    weight: float


def finite_triple(value: Any, key: str, unit: str) -> tuple[float, float, float]:
    """Three finite numbers (``at``, ``xyz``), or a :class:`ConfigError` at ``key``."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise ConfigError(f"expected a list of 3 finite numbers {unit}, got {value!r}", key=key)
    items = list(value)
    numeric = all(
        not isinstance(v, bool) and isinstance(v, (int, float, np.floating, np.integer))
        for v in items
    )
    if len(items) != 3 or not numeric or not all(math.isfinite(float(v)) for v in items):
        raise ConfigError(f"expected a list of 3 finite numbers {unit}, got {value!r}", key=key)
    return (float(items[0]), float(items[1]), float(items[2]))


def positive_weight(value: Any, key: str) -> float:
    """A marker's weight: a positive finite number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < math.inf:
        raise ConfigError(f"expected a positive number, got {value!r}", key=key)
    return float(value)


def parse_markers(
    value: Any, *, frames: Sequence[str] | None = None, key: str = "markers"
) -> tuple[list[MarkerEntry], pin.SE3]:
    """Check a ``markers:`` section.

    Args:
        value: The section.
        frames: The model's frame names: each marker's frame must be one (``None``: not
            checked).
        key: The section's dotted key, for messages.

    Returns:
        The markers in the order written, and the lab frame's placement in the world.

    Raises:
        ConfigError: At the key that is wrong (an unknown frame with close matches).
    """
    if not isinstance(value, Mapping):
        raise ConfigError(f"expected a mapping with keys set and world, got {kind(value)}", key=key)
    unknown = [str(k) for k in value if k not in SECTION_KEYS]
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(unknown)}; the section has set and world", key=key
        )
    entries = value.get("set")
    if not isinstance(entries, Mapping) or not entries:
        raise ConfigError(
            f"expected a mapping of marker names to {{frame, at, weight}}, got {kind(entries)}",
            key=f"{key}.set",
        )
    out = []
    for name, entry in entries.items():
        mkey = f"{key}.set.{name}"
        if not isinstance(name, str) or not name.strip():
            raise ConfigError(
                f"a marker name is a non-empty string, got {name!r}", key=f"{key}.set"
            )
        if not isinstance(entry, Mapping):
            raise ConfigError(
                f"expected a mapping with frame, at, weight; got {kind(entry)}", key=mkey
            )
        bad = [str(k) for k in entry if k not in MARKER_KEYS]
        if bad:
            raise ConfigError(
                f"unknown key(s) {', '.join(bad)}; a marker has frame, at and weight", key=mkey
            )
        frame = entry.get("frame")
        if frame is None:
            raise ConfigError("missing: the frame the marker is fixed on", key=f"{mkey}.frame")
        if not isinstance(frame, str):
            raise ConfigError(f"expected a frame name, got {kind(frame)}", key=f"{mkey}.frame")
        if frames is not None and frame not in frames:
            raise ConfigError(str(UnknownFrameError(frame, frames)), key=f"{mkey}.frame")
        at = entry.get("at")
        out.append(
            MarkerEntry(
                name,
                frame,
                None if at is None else finite_triple(at, f"{mkey}.at", "[m]"),
                positive_weight(entry.get("weight", 1.0), f"{mkey}.weight"),
            )
        )
    world = value.get("world")
    if world is not None and isinstance(world, Mapping):
        for sub, unit in (("xyz", "[m]"), ("rpy", "[rad]")):
            if sub in world:
                finite_triple(world[sub], f"{key}.world.{sub}", unit)
    return out, parse_placement(world, f"{key}.world")


def markers_to_mapping(entries: Sequence[MarkerEntry], world: pin.SE3) -> dict[str, Any]:
    """The section of checked markers (the resolved config, ``markers.yaml``)."""
    out: dict[str, Any] = {}
    for m in entries:
        item: dict[str, Any] = {"frame": m.frame}
        if m.at is not None:
            item["at"] = [float(v) for v in m.at]
        if m.weight != 1.0:
            item["weight"] = m.weight
        out[m.name] = item
    return {"set": out, "world": placement_to_dict(world)}


def build_markers(r: Reader, model: pin.Model) -> dict[str, Any] | None:
    """The resolved ``markers`` section, checked against ``model``'s frames; ``None`` if absent.

    Raises:
        ConfigError: Located at the file and the key that is wrong.
    """
    value = r.cfg.get("markers")
    if value is None:
        return None
    frames = [str(f.name) for f in model.frames]
    try:
        entries, world = parse_markers(value, frames=frames)
    except ConfigError as exc:
        if exc.key is not None and exc.key.endswith(".frame"):
            # most often a config made for another model (model.urdf changed): say how out
            exc = ConfigError(
                f"{exc.problem} (a marker set belongs to its model: adapt markers.set to "
                "this one, or drop it with --set markers=null)",
                key=exc.key,
            )
        raise exc.located(file=r.file) from None
    return markers_to_mapping(entries, world)
