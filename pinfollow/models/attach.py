"""Attachments: devices (a prosthesis, a supernumerary arm) mounted on a frame of a model.

An attachment is a second URDF fixed to a frame of the main model at a placement, its
names prefixed so that two copies of a device can coexist. Composition uses
``pin.appendModel`` (and ``pin.appendGeometryModel`` for the visual models); joint indices
shift in the process, so anything indexed must be computed by name afterwards.

In a config::

    model:
      attach:
        - urdf: urdf/transhumeral_prosthesis.urdf
          parent_frame: right_upperarm
          placement: {xyz: [0, -0.1, 0], rpy: [0, 0, 0]}
          prefix: prosthesis_
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pinocchio as pin

from ..errors import ConfigError, ModelError, UnknownFrameError
from .placement import parse_placement

_ATTACH_KEYS = ("urdf", "parent_frame", "placement", "prefix", "package_dirs")


@dataclass(frozen=True)
class Attachment:
    """A device URDF fixed to a frame of the main model.

    Attributes:
        urdf: Path of the device's URDF (relative to the config's folder) or a model name.
        parent_frame: Frame of the main model the device is fixed to.
        placement: Pose of the device's root link in ``parent_frame`` [m, rad].
        prefix: Prepended to every joint, frame and geometry name of the device.
        package_dirs: Extra folders for the device's ``package://`` meshes.
    """

    urdf: str
    parent_frame: str
    placement: pin.SE3 = field(default_factory=pin.SE3.Identity)
    prefix: str = ""
    package_dirs: tuple[str, ...] = ()


def parse_attachments(value: Any, key: str = "model.attach") -> list[Attachment]:
    """Read the ``model.attach`` list of a config.

    Args:
        value: A list of mappings with keys ``urdf`` and ``parent_frame`` (required),
            ``placement`` (``{xyz, rpy}``), ``prefix`` and ``package_dirs`` (optional);
            ``None`` for no attachment.
        key: Dotted key of ``value``, for error messages.

    Raises:
        ConfigError: When an entry is malformed.
    """
    if value is None:
        return []
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)):
        raise ConfigError(f"expected a list of attachments, got {value!r}", key=key)
    out = []
    for i, entry in enumerate(value):
        where = f"{key}[{i}]"
        if not isinstance(entry, Mapping):
            raise ConfigError(
                f"expected a mapping with urdf, parent_frame, placement, prefix; got {entry!r}",
                key=where,
            )
        unknown = [k for k in entry if k not in _ATTACH_KEYS]
        if unknown:
            raise ConfigError(
                f"unknown key(s) {', '.join(map(str, unknown))}; valid: {', '.join(_ATTACH_KEYS)}",
                key=where,
            )
        for required in ("urdf", "parent_frame"):
            if not isinstance(entry.get(required), str) or not entry[required]:
                raise ConfigError(
                    f"expected a non-empty string, got {entry.get(required)!r}",
                    key=f"{where}.{required}",
                )
        prefix = entry.get("prefix", "")
        if not isinstance(prefix, str):
            raise ConfigError(f"expected a string, got {prefix!r}", key=f"{where}.prefix")
        dirs = entry.get("package_dirs", [])
        if isinstance(dirs, str) or not isinstance(dirs, Sequence):
            raise ConfigError(
                f"expected a list of folders, got {dirs!r}", key=f"{where}.package_dirs"
            )
        out.append(
            Attachment(
                urdf=entry["urdf"],
                parent_frame=entry["parent_frame"],
                placement=parse_placement(entry.get("placement"), key=f"{where}.placement"),
                prefix=prefix,
                package_dirs=tuple(str(d) for d in dirs),
            )
        )
    return out


def prefix_names(model: pin.Model, prefix: str, visual: pin.GeometryModel | None = None) -> None:
    """Prepend ``prefix`` to every joint, frame and geometry name, in place.

    The universe joint and frame keep their names (``appendModel`` skips them).
    """
    if not prefix:
        return
    for jid in range(1, model.njoints):
        model.names[jid] = prefix + model.names[jid]
    for fid in range(1, model.nframes):
        frame = model.frames[fid]
        frame.name = prefix + frame.name
        model.frames[fid] = frame
    if visual is not None:
        for gid, obj in enumerate(visual.geometryObjects):
            obj.name = prefix + obj.name
            visual.geometryObjects[gid] = obj


def _names(model: pin.Model) -> set[str]:
    return {str(n) for n in model.names[1:]} | {str(f.name) for f in model.frames[1:]}


def append_device(
    model: pin.Model,
    visual: pin.GeometryModel | None,
    device: pin.Model,
    device_visual: pin.GeometryModel | None,
    attachment: Attachment,
    device_path: Path,
) -> tuple[pin.Model, pin.GeometryModel | None]:
    """Fix a loaded device model to the main model.

    Args:
        model: The main model.
        visual: Its visual model, or ``None``.
        device: The device model, names already prefixed.
        device_visual: The device's visual model (required when ``visual`` is given).
        attachment: Where and how the device is fixed.
        device_path: The device's URDF, for error messages.

    Returns:
        The composed model and visual model.

    Raises:
        UnknownFrameError: The parent frame is not in the main model.
        ModelError: A joint or frame name of the device is already in the main model.
    """
    if not model.existFrame(attachment.parent_frame):
        raise UnknownFrameError(attachment.parent_frame, [str(f.name) for f in model.frames])
    clash = sorted(_names(model) & _names(device))
    if clash:
        shown = ", ".join(clash[:8]) + (f", ... ({len(clash) - 8} more)" if len(clash) > 8 else "")
        raise ModelError(
            f"{device_path}: attaching it (prefix {attachment.prefix!r}) would duplicate the "
            f"names {shown}. Give the attachment a different prefix."
        )
    fid = int(model.getFrameId(attachment.parent_frame))
    if visual is None:
        return pin.appendModel(model, device, fid, attachment.placement), None
    if device_visual is None:
        raise ModelError(f"{device_path}: the device has no visual model to append")
    composed, composed_visual = pin.appendModel(
        model, device, visual, device_visual, fid, attachment.placement
    )
    return composed, composed_visual


def resolve_device_dirs(
    attachment: Attachment, base_dir: str | os.PathLike[str] | None
) -> list[str]:
    """The attachment's package dirs, relative ones taken from ``base_dir``."""
    out = []
    for d in attachment.package_dirs:
        path = Path(d).expanduser()
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        out.append(str(path))
    return out
