"""Checks of a URDF's kinematic tree, before Pinocchio reads the file.

Pinocchio (with urdfdom) crashes the whole process on a joint whose child is an ancestor
of its parent (a cycle: a segmentation fault, exit status 139), silently keeps one branch
of a link with two parent joints (a closed loop), and builds a joint with a zero axis that
never moves. :func:`check_urdf_file` reads the file with the entity-free reader of
:mod:`pinfollow.models.urdf_xml` and refuses all three, so Pinocchio only ever sees a tree.
It also refuses, with what is wrong, what urdfdom reports in words that mislead: a joint
naming a link the file does not declare, more than one root link (a second tree, or an
isolated link that no joint holds), and a joint origin that is not finite or lies more than
:data:`MAX_OFFSET_M` from its parent (``xyz="1e300 0 0"`` is read, and every position
computed from it overflows to ``inf`` or NaN at the first step).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import ModelError, listing, shown, suggest
from .urdf_xml import UrdfJoint, UrdfTree, read_urdf_tree

_MOVING_TYPES = ("revolute", "continuous", "prismatic")
#: Largest offset of a joint from its parent link [m]: no robot's link is a kilometre long.
MAX_OFFSET_M = 1000.0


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
        chain = ", ".join(
            f"{shown(j.name)} ({shown(j.parent, quoted=False)} -> {shown(j.child, quoted=False)})"
            for j in cycle
        )
        last = cycle[-1]
        raise ModelError(
            f"{path}: the joints {chain} form a cycle: joint {shown(last.name)} has as child "
            f"the link {shown(last.child)}, an ancestor of its parent {shown(last.parent)}; a URDF "
            "must be a tree"
            if len(cycle) > 1
            else f"{path}: joint {shown(last.name)} has the link {shown(last.child)} as its own parent "
            "and child (a cycle); a URDF must be a tree"
        )
    parents_of: dict[str, list[str]] = {}
    for joint in tree.joints:
        if joint.child is not None:
            parents_of.setdefault(joint.child, []).append(joint.name)
    for link, joints in parents_of.items():
        if len(joints) > 1:
            raise ModelError(
                f"{path}: link {shown(link)} is the child of {len(joints)} joints "
                f"({', '.join(shown(j) for j in joints)}): the joints form a closed loop, "
                "which a URDF tree cannot describe"
            )
    _check_links(tree)
    for joint in tree.joints:
        if joint.type in _MOVING_TYPES and joint.axis is not None:
            _check_axis(path, joint)
        if joint.origin is not None:
            _check_origin(path, joint)


def _check_links(tree: UrdfTree) -> None:
    """Every link a joint names is declared, and exactly one link is no joint's child."""
    path = tree.path
    declared = set(tree.links)
    for joint in tree.joints:
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link is not None and link not in declared:
                raise ModelError(
                    f"{path}: joint {shown(joint.name)} (line {joint.line}) names the {role} "
                    f"link {shown(link)}, which the URDF does not declare."
                    f"{suggest(link, tree.links)} Links: {listing(tree.links)}"
                )
    children = {j.child for j in tree.joints if j.child is not None}
    roots = [link for link in tree.links if link not in children]
    if len(roots) > 1:
        linked = {j.parent for j in tree.joints} | children
        isolated = [link for link in roots if link not in linked]
        detail = (
            f"; {listing(isolated)} {'is' if len(isolated) == 1 else 'are'} in no joint at all"
            if isolated
            else ""
        )
        raise ModelError(
            f"{path}: {len(roots)} root links ({listing(roots)}), links that are no joint's "
            f"child{detail}. A URDF is one tree with one root: fix each other root to the "
            'tree with a joint (type="fixed" if it does not move), or remove it'
        )


def _numbers(path: Path, joint: UrdfJoint, what: str, text: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        values = np.array([])
    if values.size != 3:
        raise ModelError(
            f"{path}: joint {shown(joint.name)} (line {joint.line}): origin {what}="
            f"{shown(text)} is not 3 numbers"
        )
    return values


def _check_origin(path: Path, joint: UrdfJoint) -> None:
    """A joint's origin: 3 finite numbers each, within :data:`MAX_OFFSET_M` of the parent."""
    assert joint.origin is not None
    xyz_text, rpy_text = joint.origin
    for what, text in (("xyz", xyz_text), ("rpy", rpy_text)):
        if text is None:
            continue
        values = _numbers(path, joint, what, text)
        if not np.all(np.isfinite(values)):
            raise ModelError(
                f"{path}: joint {shown(joint.name)} (line {joint.line}): origin {what}="
                f"{shown(text)} is not finite; every kinematic quantity would be NaN"
            )
        if what == "xyz" and float(np.max(np.abs(values))) > MAX_OFFSET_M:
            raise ModelError(
                f"{path}: joint {shown(joint.name)} (line {joint.line}) lies "
                f"{float(np.max(np.abs(values))):.3g} m from its parent link (origin "
                f"xyz={shown(text)}); offsets beyond {MAX_OFFSET_M:g} m are no robot's"
            )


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
            f"{path}: joint {shown(joint.name)} has an axis that is not 3 numbers: {text[:60]!r}"
        ) from None
    if xyz.size != 3:
        raise ModelError(
            f"{path}: joint {shown(joint.name)} has an axis of {xyz.size} numbers: {text[:60]!r}"
        )
    if not np.linalg.norm(xyz) > 1e-12:
        raise ModelError(
            f"{path}: joint {shown(joint.name)} ({joint.type}) has a zero axis {shown(text)}; "
            "a moving joint needs a non-zero axis"
        )
