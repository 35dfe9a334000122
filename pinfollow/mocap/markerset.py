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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..config.markers import (
    MarkerEntry,
    finite_triple,
    markers_to_mapping,
    parse_markers,
    positive_weight,
)
from ..errors import ConfigError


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
            object.__setattr__(self, "at", finite_triple(self.at, f"{key}.at", "[m]"))
        object.__setattr__(self, "weight", positive_weight(self.weight, f"{key}.weight"))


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
        entries = [MarkerEntry(m.name, m.frame, m.at, m.weight) for m in self.markers]
        return markers_to_mapping(entries, self.world)

    @classmethod
    def from_mapping(
        cls,
        value: Any,
        *,
        model: pin.Model | None = None,
        key: str = "markers",
        file: str | None = None,
    ) -> MarkerSet:
        """Read a ``markers:`` section: ``{set: {NAME: {frame, at, weight}}, world}``.

        Checked as a config's section is (:func:`pinfollow.config.markers.parse_markers`).

        Args:
            value: The section.
            model: When given, every marker's frame must be one of its frames.
            key: The section's dotted key, for messages.
            file: The file it came from, for messages.

        Raises:
            ConfigError: Naming the file and the key of what is wrong.
        """
        frames = None if model is None else [str(f.name) for f in model.frames]
        try:
            entries, world = parse_markers(value, frames=frames, key=key)
        except ConfigError as exc:
            raise exc.located(file=file) from None
        return cls(tuple(Marker(e.name, e.frame, e.at, e.weight) for e in entries), world)

    @classmethod
    def from_config(cls, config: Mapping[str, Any], *, file: str | None = None) -> MarkerSet:
        """The marker set of a resolved config (``Scenario.config``), already checked.

        Raises:
            ConfigError: The config has no ``markers`` section.
        """
        if not config.get("markers"):
            raise ConfigError(
                "missing section: the marker set (markers.set: marker → frame, at; docs/mocap.md)",
                key="markers",
                file=file,
            )
        return cls.from_mapping(config["markers"], file=file)
