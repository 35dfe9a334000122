"""A marker set: where each marker sits on the model, and where the capture volume sits.

Each marker is fixed on a frame of the model at a position ``at`` in that frame [m] and
carries a weight ``w_m`` in the inverse kinematics' sum (:mod:`pinfollow.mocap.ik`). A
marker whose ``at`` is not known yet is calibrated from a static trial
(:mod:`pinfollow.mocap.calibration`). ``world`` places the capture volume's frame (the lab
frame the files and streams are written in) in the model's world:
``x_world = R x_lab + p``; Motive's Y-up lab stands in a Z-up world with ``rpy = [π/2, 0, 0]``.

In a config (``markers:``; the file format is in ``docs/mocap.md``)::

    markers:
      set:
        HIP: {frame: trunk, at: [0.05, -0.1, 0.05]}
        WRIST: {frame: forearm, at: [0.0, -0.04, 0.24], weight: 2.0}
        ELBOW: {frame: upper_arm}          # at left out: calibrated from --static
      world: {xyz: [0, 0, 0], rpy: [1.5707963267948966, 0, 0]}
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ConfigError

#: The keys of one marker of ``markers.set``.
MARKER_KEYS = ("frame", "at", "weight")
#: The keys of ``markers.world`` (a placement, as ``model.base_placement``).
PLACEMENT_KEYS = ("xyz", "rpy")


def _finite_triple(value: Any, key: str, unit: str) -> tuple[float, float, float]:
    """Three finite numbers, or :class:`ConfigError` naming ``key``."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise ConfigError(f"expected a list of 3 numbers {unit}, got {value!r}", key=key)
    items = list(value)
    ok = len(items) == 3 and all(
        not isinstance(v, bool) and isinstance(v, (int, float, np.floating, np.integer))
        for v in items
    )
    if not ok or not all(math.isfinite(float(v)) for v in items):
        raise ConfigError(f"expected a list of 3 finite numbers {unit}, got {value!r}", key=key)
    return (float(items[0]), float(items[1]), float(items[2]))


@dataclass(frozen=True)
class Marker:
    """One marker, fixed on a frame of the model.

    Attributes:
        name: Its label in trial files and streams (``HIP``, ``RELB``).
        frame: The model frame it is fixed on.
        at: Its position in that frame [m], or ``None`` while it is to be calibrated.
        weight: Its weight ``w_m`` in ``Σ w_m ‖x_m(q) − x̂_m‖²`` [1], positive.
    """

    name: str
    frame: str
    at: tuple[float, float, float] | None = None
    weight: float = 1.0

    def __post_init__(self) -> None:
        key = f"markers.set.{self.name}"
        if not isinstance(self.name, str) or not self.name.strip():
            raise ConfigError(f"a marker name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.frame, str) or not self.frame:
            raise ConfigError(f"expected a frame name, got {self.frame!r}", key=f"{key}.frame")
        if self.at is not None:
            object.__setattr__(self, "at", _finite_triple(self.at, f"{key}.at", "[m]"))
        w = self.weight
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (0 < w < math.inf):
            raise ConfigError(f"expected a positive number, got {w!r}", key=f"{key}.weight")
        object.__setattr__(self, "weight", float(w))


@dataclass(frozen=True)
class MarkerSet:
    """The markers of a model and the placement of the capture volume in its world.

    Attributes:
        markers: The markers, in the order the solver reports them.
        world: Placement of the lab frame (the files' and streams' frame) in the model's
            world: a lab point ``x`` is ``world.rotation @ x + world.translation`` there.
    """

    markers: tuple[Marker, ...]
    world: pin.SE3 = field(default_factory=pin.SE3.Identity)

    def __post_init__(self) -> None:
        markers = tuple(self.markers)
        if not markers or not all(isinstance(m, Marker) for m in markers):
            raise ConfigError("expected at least one marker", key="markers.set")
        seen: set[str] = set()
        for m in markers:
            if m.name in seen:
                raise ConfigError(f"marker {m.name!r} is named twice", key="markers.set")
            seen.add(m.name)
        object.__setattr__(self, "markers", markers)
        if not isinstance(self.world, pin.SE3):
            raise ConfigError(f"expected a placement, got {self.world!r}", key="markers.world")
        R = np.asarray(self.world.rotation)
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ConfigError("the rotation is not a rotation matrix", key="markers.world")

    @property
    def names(self) -> tuple[str, ...]:
        """The marker names, in order."""
        return tuple(m.name for m in self.markers)

    @property
    def uncalibrated(self) -> tuple[str, ...]:
        """The markers whose ``at`` is left out (to calibrate from a static trial)."""
        return tuple(m.name for m in self.markers if m.at is None)

    @property
    def weights(self) -> np.ndarray:
        """The weights ``w_m`` (M,) [1]."""
        return np.array([m.weight for m in self.markers])

    def __len__(self) -> int:
        return len(self.markers)

    def marker(self, name: str) -> Marker:
        """The marker called ``name``; :class:`ConfigError` with the valid names if none."""
        for m in self.markers:
            if m.name == name:
                return m
        raise ConfigError(
            f"no marker {name!r} in the set; it has {', '.join(self.names)}", key="markers.set"
        )

    def with_offsets(self, offsets: Mapping[str, Sequence[float]]) -> MarkerSet:
        """A copy with the given markers' ``at`` set [m] (calibrated offsets)."""
        for name in offsets:
            self.marker(name)
        markers = tuple(
            Marker(m.name, m.frame, tuple(offsets[m.name]), m.weight)  # type: ignore[arg-type]
            if m.name in offsets
            else m
            for m in self.markers
        )
        return MarkerSet(markers, self.world)

    def lab_to_world(self, points: np.ndarray) -> np.ndarray:
        """Lab-frame points (..., 3) [m] in the model's world; NaN stays NaN."""
        points = np.asarray(points, dtype=float)
        return points @ np.asarray(self.world.rotation).T + np.asarray(self.world.translation)

    def to_mapping(self) -> dict[str, Any]:
        """The set as the ``markers:`` section of a config (``markers.yaml``)."""
        out: dict[str, Any] = {}
        for m in self.markers:
            entry: dict[str, Any] = {"frame": m.frame}
            if m.at is not None:
                entry["at"] = [float(v) for v in m.at]
            if m.weight != 1.0:
                entry["weight"] = m.weight
            out[m.name] = entry
        world = {
            "xyz": [float(v) for v in self.world.translation],
            "rpy": [float(v) for v in pin.rpy.matrixToRpy(self.world.rotation)],
        }
        return {"set": out, "world": world}

    @classmethod
    def from_mapping(
        cls, value: Any, *, key: str = "markers", file: str | None = None
    ) -> MarkerSet:
        """Read the ``markers:`` section of a config: ``{set: {NAME: {frame, at, weight}}, world}``.

        Args:
            value: The section.
            key: Its dotted key, for messages.
            file: The file it came from, for messages.

        Raises:
            ConfigError: Naming the file and the key of what is wrong.
        """
        try:
            return cls._parse(value, key)
        except ConfigError as exc:
            raise exc.located(file=file) from None

    @classmethod
    def _parse(cls, value: Any, key: str) -> MarkerSet:
        if not isinstance(value, Mapping):
            raise ConfigError(f"expected a mapping with keys set and world, got {value!r}", key=key)
        unknown = [str(k) for k in value if k not in ("set", "world")]
        if unknown:
            raise ConfigError(
                f"unknown key(s) {', '.join(unknown)}; the section has set and world", key=key
            )
        entries = value.get("set")
        if not isinstance(entries, Mapping) or not entries:
            raise ConfigError(
                f"expected a mapping of marker names to {{frame, at, weight}}, got {entries!r}",
                key=f"{key}.set",
            )
        markers = []
        for name, entry in entries.items():
            mkey = f"{key}.set.{name}"
            if not isinstance(name, str):
                raise ConfigError(f"a marker name must be a string, got {name!r}", key=f"{key}.set")
            if not isinstance(entry, Mapping):
                raise ConfigError(
                    f"expected a mapping with frame, at, weight; got {entry!r}", key=mkey
                )
            bad = [str(k) for k in entry if k not in MARKER_KEYS]
            if bad:
                raise ConfigError(
                    f"unknown key(s) {', '.join(bad)}; a marker has frame, at and weight", key=mkey
                )
            if "frame" not in entry:
                raise ConfigError("missing: the frame the marker is fixed on", key=f"{mkey}.frame")
            try:
                markers.append(
                    Marker(name, entry["frame"], entry.get("at"), entry.get("weight", 1.0))
                )
            except ConfigError as exc:
                where = (exc.key or mkey).replace("markers.", f"{key}.", 1)
                raise ConfigError(exc.problem, key=where) from None
        return cls(tuple(markers), parse_world(value.get("world"), f"{key}.world"))


def parse_world(value: Any, key: str = "markers.world") -> pin.SE3:
    """``{xyz: [3 numbers] [m], rpy: [3 numbers] [rad]}`` (both optional) as a placement.

    ``rpy`` is the URDF convention, ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
    """
    if value is None:
        return pin.SE3.Identity()
    if not isinstance(value, Mapping):
        raise ConfigError(
            f"expected a mapping with keys xyz [m] and rpy [rad], got {value!r}", key=key
        )
    unknown = [str(k) for k in value if k not in PLACEMENT_KEYS]
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(unknown)}; a placement has xyz and rpy", key=key
        )
    xyz = _finite_triple(value.get("xyz", (0, 0, 0)), f"{key}.xyz", "[m]")
    rpy = _finite_triple(value.get("rpy", (0, 0, 0)), f"{key}.rpy", "[rad]")
    return pin.SE3(pin.rpy.rpyToMatrix(np.array(rpy)), np.array(xyz))
