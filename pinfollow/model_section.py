"""The ``model:`` section of a config, from plain values to a loaded :class:`Robot`.

Keys::

    model:
      urdf: example-robot-data:human    # a path (relative to the config) or a model name
      package_dirs: []                  # folders for package:// meshes
      free_flyer: false                 # a free-flyer root joint (nq = 7, nv = 6)
      base_placement: {xyz: [0, 0, 1.05], rpy: [1.5708, 0, 0]}   # the URDF's root in the world
      attach:                           # devices fixed to frames (pinfollow.attach)
        - {urdf: ..., parent_frame: ..., placement: {xyz: ..., rpy: ...}, prefix: ...}
      locked: {joint: value}            # joints removed, held at a value (after attaching)
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

from .attach import parse_attachments
from .errors import ConfigError, suggest
from .placement import parse_placement
from .robot import Robot, load_robot

#: Keys of the ``model`` section.
MODEL_KEYS = ("urdf", "package_dirs", "free_flyer", "base_placement", "attach", "locked")


def _locked(value: Any, key: str) -> dict[str, float | list[float]]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"expected a mapping joint name -> value, got {value!r}", key=key)
    out: dict[str, float | list[float]] = {}
    for name, v in value.items():
        where = f"{key}.{name}"
        vals = v if isinstance(v, Sequence) and not isinstance(v, str) else [v]
        for item in vals:
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                raise ConfigError(f"expected a number or a list of numbers, got {v!r}", key=where)
            if not math.isfinite(item):
                raise ConfigError(f"expected a finite number, got {v!r}", key=where)
        out[str(name)] = [float(x) for x in v] if vals is v else float(v)
    return out


def parse_model_section(section: Any, key: str = "model") -> dict[str, Any]:
    """Check a ``model`` section and turn it into :func:`load_robot` keyword arguments.

    Args:
        section: The section as read from YAML (a mapping).
        key: Its dotted key, for error messages.

    Returns:
        ``{"urdf", "package_dirs", "free_flyer", "base_placement", "attach", "locked"}``
        ready for ``load_robot(**kwargs, base_dir=..., with_visuals=...)``.

    Raises:
        ConfigError: Naming the dotted key and what was expected.
    """
    if not isinstance(section, Mapping):
        raise ConfigError(f"expected a mapping with at least 'urdf', got {section!r}", key=key)
    for k in section:
        if k not in MODEL_KEYS:
            raise ConfigError(
                f"unknown key.{suggest(str(k), MODEL_KEYS)} Valid keys: {', '.join(MODEL_KEYS)}",
                key=f"{key}.{k}",
            )
    urdf = section.get("urdf")
    if not isinstance(urdf, str) or not urdf:
        raise ConfigError(
            f"expected a URDF path or a model name (see `pinfollow models`), got {urdf!r}",
            key=f"{key}.urdf",
        )
    dirs = section.get("package_dirs") or []
    if isinstance(dirs, str) or not isinstance(dirs, Sequence):
        raise ConfigError(f"expected a list of folders, got {dirs!r}", key=f"{key}.package_dirs")
    free_flyer = section.get("free_flyer", False)
    if not isinstance(free_flyer, bool):
        raise ConfigError(f"expected true or false, got {free_flyer!r}", key=f"{key}.free_flyer")
    base = section.get("base_placement")
    return {
        "urdf": urdf,
        "package_dirs": [str(d) for d in dirs],
        "free_flyer": free_flyer,
        "base_placement": None
        if base is None
        else parse_placement(base, key=f"{key}.base_placement"),
        "attach": parse_attachments(section.get("attach"), key=f"{key}.attach"),
        "locked": _locked(section.get("locked"), f"{key}.locked"),
    }


def load_model_section(
    section: Any,
    *,
    base_dir: str | os.PathLike[str] | None = None,
    with_visuals: bool = False,
    key: str = "model",
) -> Robot:
    """Load the robot a ``model`` section describes.

    Args:
        section: The section as read from YAML.
        base_dir: The config file's folder (relative paths are taken from it).
        with_visuals: Also build the visual model (meshes must be found).
        key: Dotted key of the section, for error messages.

    Raises:
        ConfigError: The section is malformed.
        ModelError: A model cannot be read or composed (see :func:`load_robot`).
        UnknownJointError: A locked joint is not in the model.
        UnknownFrameError: An attachment's parent frame is not in the model.
    """
    kwargs = parse_model_section(section, key=key)
    return load_robot(**kwargs, base_dir=base_dir, with_visuals=with_visuals)
