"""Checks of a URDF that Pinocchio's parser lets through silently.

Pinocchio (with urdfdom) rejects malformed XML, unknown joint types and files without a
single root, but it accepts a joint with a zero axis (it builds a joint that never moves)
and a link with two parent joints (a closed loop, of which it silently keeps one branch).
These checks run on files Pinocchio already accepted.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .errors import ModelError

_MOVING_TYPES = ("revolute", "continuous", "prismatic")


def check_urdf_structure(path: Path) -> None:
    """Raise if ``path`` has a zero joint axis or a link with several parent joints.

    Raises:
        ModelError: Naming the file, the joint(s) and the problem.
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path}: not well-formed XML: {exc}") from exc
    parents_of: dict[str, list[str]] = {}
    for joint in root.findall("joint"):
        name = joint.get("name", "?")
        kind = joint.get("type", "")
        child = joint.find("child")
        if child is not None:
            parents_of.setdefault(child.get("link", "?"), []).append(name)
        axis = joint.find("axis")
        if kind in _MOVING_TYPES and axis is not None:
            text = axis.get("xyz", "1 0 0")
            try:
                xyz = np.array([float(v) for v in text.split()])
            except ValueError:
                raise ModelError(
                    f"{path}: joint {name!r} has an axis that is not 3 numbers: {text!r}"
                ) from None
            if xyz.size != 3:
                raise ModelError(
                    f"{path}: joint {name!r} has an axis of {xyz.size} numbers: {text!r}"
                )
            if not np.linalg.norm(xyz) > 1e-12:
                raise ModelError(
                    f"{path}: joint {name!r} ({kind}) has a zero axis {text!r}; "
                    "a moving joint needs a non-zero axis"
                )
    for link, joints in parents_of.items():
        if len(joints) > 1:
            raise ModelError(
                f"{path}: link {link!r} is the child of {len(joints)} joints "
                f"({', '.join(repr(j) for j in joints)}): the joints form a closed loop, "
                "which a URDF tree cannot describe"
            )
