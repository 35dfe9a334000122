"""The kinematic tree of a URDF, read before Pinocchio sees the file, with a parser that expands nothing.

Pinocchio's URDF parser crashes the process (a segmentation fault) on some files a user can
write by mistake — a joint whose child is an ancestor of its parent — so every URDF is
read here first, and :mod:`pinfollow.models.urdf_check` refuses what Pinocchio cannot take.
Since this reader sees every file first, it must itself be safe against hostile XML:

* it uses expat directly (the C parser of the standard library), streaming, and keeps
  only the names, parents, children, axes and limits of the joints and the mesh file
  names of the visuals;
* a document type declaration (``<!DOCTYPE ...>``) is refused, so no entity can be
  declared: no entity expansion (billion laughs) and no external entity (a file or URL
  read into the model) can happen; a reference to an undeclared entity is an XML error;
* files larger than :data:`MAX_URDF_BYTES`, elements nested deeper than
  :data:`MAX_DEPTH` and more than :data:`MAX_ELEMENTS` elements are refused.

Each refusal is a :class:`~pinfollow.errors.ModelError` naming the file and the reason.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.parsers import expat

from ..errors import ModelError

#: Largest URDF read [bytes]. The largest URDFs of example-robot-data are about 400 kB.
MAX_URDF_BYTES = 32 * 1024 * 1024
#: Deepest nesting of elements (a URDF needs about 6: robot/link/visual/geometry/mesh).
MAX_DEPTH = 100
#: Most elements of a URDF.
MAX_ELEMENTS = 1_000_000
_CHUNK = 1 << 16


@dataclass(frozen=True)
class UrdfJoint:
    """A ``<joint>`` of a URDF, as written.

    Attributes:
        name: The joint's name.
        type: ``revolute``, ``continuous``, ``prismatic``, ``fixed``, ... (as written).
        parent: The parent link's name (``None`` when the joint has no ``<parent>``).
        child: The child link's name (``None`` when the joint has no ``<child>``).
        axis: The ``xyz`` text of ``<axis>`` (``None`` when absent).
        velocity: The ``velocity`` text of ``<limit>`` (``None`` when absent).
        line: Line of the ``<joint>`` tag in the file.
        origin: The ``xyz`` and ``rpy`` texts of ``<origin>`` (``None`` when absent).
    """

    name: str
    type: str
    parent: str | None
    child: str | None
    axis: str | None
    velocity: str | None
    line: int
    origin: tuple[str | None, str | None] | None = None


@dataclass(frozen=True)
class UrdfMesh:
    """A ``<mesh filename="...">`` of a link's ``<visual>``.

    Attributes:
        link: The link it belongs to.
        filename: The file name as written (``package://...``, relative or absolute).
        line: Line of the ``<mesh>`` tag.
    """

    link: str
    filename: str
    line: int


@dataclass
class UrdfTree:
    """What :func:`read_urdf_tree` keeps of a URDF.

    Attributes:
        path: The file.
        links: Link names, in file order.
        joints: The joints, in file order.
        visual_meshes: Mesh files of the links' visuals.
    """

    path: Path
    links: list[str] = field(default_factory=list)
    joints: list[UrdfJoint] = field(default_factory=list)
    visual_meshes: list[UrdfMesh] = field(default_factory=list)


class _Refused(Exception):
    """Raised inside an expat handler to stop the parse."""


def read_urdf_tree(path: str | os.PathLike[str]) -> UrdfTree:
    """Read the links, joints and visual meshes of a URDF, expanding nothing.

    Only elements directly below ``<robot>`` are links and joints (as in urdfdom);
    ``<gazebo>``, ``<transmission>`` and other extensions are read over and ignored.

    Raises:
        ModelError: The file is missing or unreadable, larger than
            :data:`MAX_URDF_BYTES`, not well-formed XML, has a document type declaration
            (entities), nests elements deeper than :data:`MAX_DEPTH` or has more than
            :data:`MAX_ELEMENTS` elements.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the URDF: {exc.strerror or exc}") from None
    if size > MAX_URDF_BYTES:
        raise ModelError(
            f"{path}: {size} bytes; a URDF of more than {MAX_URDF_BYTES // (1024 * 1024)} MiB "
            "is not read"
        )
    tree = UrdfTree(path=path)
    parser = expat.ParserCreate()
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    stack: list[str] = []
    count = 0
    joint: dict[str, Any] | None = None
    link: str | None = None
    in_visual = False

    def refuse_doctype(*_: object) -> None:
        raise _Refused(
            "has a document type declaration (<!DOCTYPE ...>); URDFs with DTDs or entity "
            "declarations are refused (entities are never expanded)"
        )

    def refuse_entity(*_: object) -> int:
        raise _Refused("declares an entity; entities are never expanded")

    def start(tag: str, attrs: dict[str, str]) -> None:
        nonlocal count, joint, link, in_visual
        count += 1
        if count > MAX_ELEMENTS:
            raise _Refused(f"has more than {MAX_ELEMENTS} elements")
        if len(stack) >= MAX_DEPTH:
            raise _Refused(f"nests elements more than {MAX_DEPTH} deep")
        depth = len(stack)
        stack.append(tag)
        line = parser.CurrentLineNumber
        if depth == 1 and tag == "link":
            link = attrs.get("name", "")
            tree.links.append(link)
        elif depth == 1 and tag == "joint":
            joint = {
                "name": attrs.get("name", ""),
                "type": attrs.get("type", ""),
                "parent": None,
                "child": None,
                "axis": None,
                "velocity": None,
                "line": line,
                "origin": None,
            }
        elif depth == 2 and joint is not None:
            if tag == "parent":
                joint["parent"] = attrs.get("link")
            elif tag == "child":
                joint["child"] = attrs.get("link")
            elif tag == "axis":
                joint["axis"] = attrs.get("xyz", "1 0 0")
            elif tag == "limit":
                joint["velocity"] = attrs.get("velocity")
            elif tag == "origin":
                joint["origin"] = (attrs.get("xyz"), attrs.get("rpy"))
        elif depth == 2 and link is not None and tag == "visual":
            in_visual = True
        elif in_visual and link is not None and tag == "mesh" and "filename" in attrs:
            tree.visual_meshes.append(UrdfMesh(link, attrs["filename"], line))

    def end(tag: str) -> None:
        nonlocal joint, link, in_visual
        stack.pop()
        depth = len(stack)
        if depth == 1 and tag == "joint" and joint is not None:
            tree.joints.append(UrdfJoint(**joint))
            joint = None
        elif depth == 1 and tag == "link":
            link = None
        elif depth == 2 and tag == "visual":
            in_visual = False

    parser.StartDoctypeDeclHandler = refuse_doctype
    parser.EntityDeclHandler = refuse_entity
    parser.UnparsedEntityDeclHandler = refuse_entity
    parser.ExternalEntityRefHandler = refuse_entity
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        with path.open("rb") as fh:
            while chunk := fh.read(_CHUNK):
                parser.Parse(chunk, False)
            parser.Parse(b"", True)
    except _Refused as exc:
        raise ModelError(
            f"{path}: {exc} (line {parser.CurrentLineNumber}); the file is not read further"
        ) from None
    except expat.ExpatError as exc:
        raise ModelError(
            f"{path}: not well-formed XML: {expat.ErrorString(exc.code)} "
            f"(line {exc.lineno}, column {exc.offset + 1})"
        ) from None
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the URDF: {exc.strerror or exc}") from None
    return tree
