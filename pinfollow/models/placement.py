"""Rigid placements from config values, and moving a model's base in the world.

A placement is written ``{xyz: [x, y, z], rpy: [roll, pitch, yaw]}`` (metres, radians; the
URDF convention: ``R = Rz(yaw) Ry(pitch) Rx(roll)``). Both keys are optional.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from .urdf_check import MAX_OFFSET_M

_PLACEMENT_KEYS = ("xyz", "rpy")


def _triple(value: Any, key: str) -> np.ndarray:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ConfigError(f"expected a list of 3 numbers, got {value!r}", key=key)
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"expected a list of 3 finite numbers, got {value!r}", key=key)
        out.append(float(v))
    return np.array(out)


def parse_placement(value: Any, key: str = "placement") -> pin.SE3:
    """Read a placement ``{xyz: [3 numbers] [m], rpy: [3 numbers] [rad]}``.

    Args:
        value: The config value: a mapping with optional ``xyz`` and ``rpy``, or ``None``
            for the identity.
        key: Dotted config key of ``value``, for error messages.

    Returns:
        The placement as a Pinocchio ``SE3``.

    Raises:
        ConfigError: When ``value`` is not such a mapping, or ``xyz`` lies beyond
            :data:`~pinfollow.models.urdf_check.MAX_OFFSET_M` (as a URDF's joint origins).
    """
    if value is None:
        return pin.SE3.Identity()
    if not isinstance(value, Mapping):
        raise ConfigError(
            f"expected a mapping with keys xyz [m] and rpy [rad], got {value!r}", key=key
        )
    unknown = [k for k in value if k not in _PLACEMENT_KEYS]
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(map(str, unknown))}; a placement has xyz and rpy", key=key
        )
    xyz = _triple(value["xyz"], f"{key}.xyz") if "xyz" in value else np.zeros(3)
    if float(np.max(np.abs(xyz))) > MAX_OFFSET_M:
        raise ConfigError(
            f"expected offsets within {MAX_OFFSET_M:g} m, got {value['xyz']!r}: every position "
            "computed from it would overflow or lose all its digits",
            key=f"{key}.xyz",
        )
    rpy = _triple(value["rpy"], f"{key}.rpy") if "rpy" in value else np.zeros(3)
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def placement_to_dict(placement: pin.SE3) -> dict[str, list[float]]:
    """The inverse of :func:`parse_placement`: ``{xyz, rpy}`` as plain lists."""
    return {
        "xyz": [float(v) for v in placement.translation],
        "rpy": [float(v) for v in pin.rpy.matrixToRpy(placement.rotation)],
    }


def place_base(
    model: pin.Model, world_M_root: pin.SE3, visual: pin.GeometryModel | None = None
) -> None:
    """Move everything fixed to the world by ``world_M_root``, in place.

    The model's root links (the frames and joints whose parent is the universe) are
    re-expressed in a new world frame: what was at pose ``M`` is now at
    ``world_M_root * M``. Use it to stand a Y-up model in a Z-up world (``rpy = [pi/2, 0,
    0]``) or to put a robot's base somewhere in the scene. The universe frame itself
    stays the world.

    Args:
        model: The model to change.
        world_M_root: Pose of the model's old world frame in the new one.
        visual: The visual model, changed alike when given.
    """
    for jid in range(1, model.njoints):
        if model.parents[jid] == 0:
            model.jointPlacements[jid] = world_M_root * model.jointPlacements[jid]
    for fid in range(1, model.nframes):
        frame = model.frames[fid]
        if frame.parentJoint == 0:
            frame.placement = world_M_root * frame.placement
            model.frames[fid] = frame
    model.inertias[0] = world_M_root.act(model.inertias[0])
    if visual is not None:
        for gid, obj in enumerate(visual.geometryObjects):
            if obj.parentJoint == 0:
                obj.placement = world_M_root * obj.placement
                visual.geometryObjects[gid] = obj
