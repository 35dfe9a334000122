"""Checks of a URDF's kinematic tree, before Pinocchio reads the file.

Pinocchio (with urdfdom) crashes the whole process on a joint whose child is an ancestor
of its parent (a cycle: a segmentation fault, exit status 139), silently keeps one branch
of a link with two parent joints (a closed loop), and builds a joint with a zero axis that
never moves. :func:`check_urdf_file` reads the file with the entity-free reader of
:mod:`pinfollow.models.urdf_xml` and refuses all three, so Pinocchio only ever sees a tree.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import ModelError
from .urdf_xml import UrdfJoint, UrdfTree, read_urdf_tree

_MOVING_TYPES = ("revolute", "continuous", "prismatic")


def check_urdf_file(path: str | os.PathLike[str]) -> UrdfTree:
    """Read a URDF safely and check its tree (:func:`check_urdf_structure`).

    Returns:
        The tree read.

    Raises:
        ModelError: The file cannot be read safely (:func:`~pinfollow.models.urdf_xml.read_urdf_tree`)
            or its tree is not one.
    """
    tree = read_urdf_tree(path)
    check_urdf_structure(tree)
    return tree


def check_urdf_structure(tree: UrdfTree) -> None:
    """Raise if the joints form a cycle or a closed loop, or a moving joint has a zero axis.

    Raises:
        ModelError: Naming the file, the joint(s) and the problem.
    """
    path = tree.path
    cycle = find_cycle(tree.joints)
    if cycle:
        chain = ", ".join(f"{j.name!r} ({j.parent} -> {j.child})" for j in cycle)
        last = cycle[-1]
        raise ModelError(
            f"{path}: the joints {chain} form a cycle: joint {last.name!r} has as child "
            f"the link {last.child!r}, an ancestor of its parent {last.parent!r}; a URDF "
            "must be a tree"
            if len(cycle) > 1
            else f"{path}: joint {last.name!r} has the link {last.child!r} as its own parent "
            "and child (a cycle); a URDF must be a tree"
        )
    parents_of: dict[str, list[str]] = {}
    for joint in tree.joints:
        if joint.child is not None:
            parents_of.setdefault(joint.child, []).append(joint.name)
    for link, joints in parents_of.items():
        if len(joints) > 1:
            raise ModelError(
                f"{path}: link {link!r} is the child of {len(joints)} joints "
                f"({', '.join(repr(j) for j in joints)}): the joints form a closed loop, "
                "which a URDF tree cannot describe"
            )
    for joint in tree.joints:
        if joint.type in _MOVING_TYPES and joint.axis is not None:
            _check_axis(path, joint)


def find_cycle(joints: list[UrdfJoint]) -> list[UrdfJoint]:
    """The joints of one cycle of the parent → child graph, in order (``[]`` when none).

    Iterative depth-first search (a URDF of any size cannot exhaust the stack).
    """
    out_edges: dict[str, list[UrdfJoint]] = {}
    for joint in joints:
        if joint.parent is not None and joint.child is not None:
            out_edges.setdefault(joint.parent, []).append(joint)
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    for start in out_edges:
        if state.get(start):
            continue
        path: list[UrdfJoint] = []  # joints from start to the current link
        stack: list[tuple[str, int]] = [(start, 0)]
        state[start] = 1
        while stack:
            link, i = stack[-1]
            edges = out_edges.get(link, [])
            if i == len(edges):
                stack.pop()
                state[link] = 2
                if path:
                    path.pop()
                continue
            stack[-1] = (link, i + 1)
            joint = edges[i]
            child = joint.child
            assert child is not None
            if state.get(child) == 1:  # back to a link on the path: a cycle
                links = [s[0] for s in stack]
                first = links.index(child)
                return [*path[first:], joint]
            if not state.get(child):
                state[child] = 1
                path.append(joint)
                stack.append((child, 0))
    return []


def _check_axis(path: Path, joint: UrdfJoint) -> None:
    text = joint.axis or ""
    try:
        xyz = np.array([float(v) for v in text.split()])
    except ValueError:
        raise ModelError(
            f"{path}: joint {joint.name!r} has an axis that is not 3 numbers: {text[:60]!r}"
        ) from None
    if xyz.size != 3:
        raise ModelError(
            f"{path}: joint {joint.name!r} has an axis of {xyz.size} numbers: {text[:60]!r}"
        )
    if not np.linalg.norm(xyz) > 1e-12:
        raise ModelError(
            f"{path}: joint {joint.name!r} ({joint.type}) has a zero axis {text!r}; "
            "a moving joint needs a non-zero axis"
        )
