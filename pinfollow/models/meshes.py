"""Where a URDF's mesh files may come from: only inside the model's own folders.

A visual mesh is read when the visual model is built, and the viewer's HTML export embeds
it whole. A URDF names its meshes by ``package://NAME/...``, a path relative to the
package dirs (Pinocchio searches the URDF's folder first) or an absolute path, and any of
them can climb out (``package://../../x``, ``../../../etc/x.obj``, a symbolic link). So
every mesh must resolve — after following symbolic links — inside one of these *mesh
roots*:

* the model's own folder: the nearest of the URDF's folder and its four parents that
  holds a ``package.xml`` (a ROS package, such as example-robot-data's share folder),
  else the URDF's folder; when that folder is named ``urdf`` or ``robots``
  (``NAME/urdf/robot.urdf`` with ``NAME/meshes/``), also the ``meshes`` folder beside
  it — not the whole parent, which may be any folder the model was unpacked into;
* for ``package://NAME/...``: the ROS package ``NAME`` (a folder of that name holding a
  ``package.xml``, itself no symbolic link) found in a search folder, when the URDF
  itself lies inside it;
* the folders of ``model.package_dirs`` and of an attachment's ``package_dirs``, and
  those of the ``ROS_PACKAGE_PATH`` environment variable (folders the user named);
* example-robot-data's folder (``share/example-robot-data``), when it is installed.

The ``NAME`` of ``package://NAME/...`` (and ``model://NAME/...``) must be a package name
(:func:`check_package_name`): ASCII letters, digits, ``_``, ``-`` and ``.``, not starting
with a dot. ``..``, an empty name, a separator, a backslash, ``%``-escapes and non-ASCII
lookalikes of a dot are refused before anything is looked up (Pinocchio would take
``package://../x`` as the folder above a search folder).

A Collada mesh (``.dae``) names texture images that Pinocchio's viewer embeds in the page
from wherever they lead (:func:`texture_names`): each must resolve inside the same folders
as the mesh and be a regular file.

A mesh outside them, or one that is not a regular file (a device, a pipe), is refused
with a :class:`~pinfollow.errors.ModelError` naming the URDF, the link, the mesh and
where it led, before Pinocchio opens it (:func:`check_mesh_files`) and again on the
paths Pinocchio resolved (:func:`check_geometry_paths`).
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from xml.parsers import expat

from ..errors import ModelError, shown
from .urdf_xml import UrdfTree

#: Parents of the URDF's folder searched for a ``package.xml``.
PACKAGE_LEVELS = 4
#: Names of a URDF's folder whose parent is the model's folder.
LAYOUT_FOLDERS = ("urdf", "robots")
#: The folder beside a :data:`LAYOUT_FOLDERS` folder that holds the model's meshes.
MESH_FOLDER = "meshes"
#: Environment variable whose folders (``:``-separated) also hold packages.
ROS_PACKAGE_PATH = "ROS_PACKAGE_PATH"
#: Mesh formats whose files name other files the viewer embeds (Collada's textures).
TEXTURED_SUFFIXES = (".dae",)
#: URI schemes whose first path part names a package (Pinocchio resolves both alike).
PACKAGE_SCHEMES = ("package", "model")
#: A package name: ASCII letters, digits, ``_``, ``-`` and ``.``, not starting with a dot.
_PACKAGE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")


def model_folders(urdf_path: Path) -> list[Path]:
    """The model's own folders (real paths).

    The nearest of the URDF's folder and its :data:`PACKAGE_LEVELS` parents that holds a
    ``package.xml``; else the URDF's folder, and when that folder is named ``urdf`` or
    ``robots`` also :data:`MESH_FOLDER` beside it (the ``NAME/urdf/robot.urdf`` +
    ``NAME/meshes/`` layout; the parent itself may be any folder the model was put in).
    """
    folder = Path(os.path.realpath(urdf_path)).parent
    for candidate in [folder, *list(folder.parents)[:PACKAGE_LEVELS]]:
        if (candidate / "package.xml").is_file():
            return [candidate]
    if folder.name in LAYOUT_FOLDERS and folder.parent != folder:
        beside = folder.parent / MESH_FOLDER
        if beside.is_dir():
            return [folder, Path(os.path.realpath(beside))]
    return [folder]


def package_name(filename: str) -> str | None:
    """The package a ``package://NAME/...`` (or ``model://``) mesh name names, else ``None``.

    Leading slashes are skipped, as Pinocchio's concatenation does
    (``package:///NAME/x`` is ``NAME``).
    """
    scheme, sep, rest = filename.partition("://")
    if not sep or scheme not in PACKAGE_SCHEMES:
        return None
    return rest.lstrip("/").split("/", 1)[0]


def check_package_name(urdf_path: Path, link: str, filename: str) -> None:
    """Refuse a ``package://`` mesh whose package is not a name (``..``, empty, a path).

    Raises:
        ModelError: Naming the URDF, the link, the mesh and the package it names.
    """
    name = package_name(filename)
    if name is None or _PACKAGE_NAME.fullmatch(name):
        return
    what = "an empty name" if not name else f"{shown(name)}, which is not a package name"
    raise ModelError(
        f"{urdf_path}: link {shown(link)}: mesh {shown(filename)} names as its package "
        f"{what} (letters, digits, '_', '-' and '.', not starting with '.'): a package is "
        "a folder found by its name in the package dirs, never a path out of one"
    )


def env_package_dirs() -> list[Path]:
    """The folders of ``ROS_PACKAGE_PATH`` (Pinocchio searches them too)."""
    text = os.environ.get(ROS_PACKAGE_PATH, "")
    return [Path(p) for p in text.split(os.pathsep) if p]


def mesh_roots(urdf_path: Path, configured: Sequence[Path]) -> list[Path]:
    """The folders meshes of ``urdf_path`` may resolve into (real paths).

    Args:
        urdf_path: The URDF.
        configured: Folders the user named (``model.package_dirs``, an attachment's).
    """
    from .catalog import EXAMPLE_ROBOT_DATA_PACKAGE, example_robot_data_dir

    roots = [*model_folders(urdf_path), *configured, *env_package_dirs()]
    try:
        share = example_robot_data_dir().parent.parent / EXAMPLE_ROBOT_DATA_PACKAGE
    except ModelError:
        pass
    else:
        roots.append(share)
    out: list[Path] = []
    for root in roots:
        real = Path(os.path.realpath(root))
        if real not in out:
            out.append(real)
    return out


def resolve_mesh(filename: str, search_dirs: Sequence[Path]) -> tuple[Path | None, Path | None]:
    """The file a mesh name leads to, found as Pinocchio finds it.

    ``package://`` (and ``model://``) names and relative paths: the first search folder
    ``d`` for which ``d/REST`` exists; ``file://`` and absolute paths: the path itself.

    Returns:
        The file (``None`` when not found, or for a scheme Pinocchio refuses) and, for
        ``package://NAME/...``, the package folder ``d/NAME`` it was found in.
    """
    scheme, sep, rest = filename.partition("://")
    if sep:
        if scheme == "file":
            return Path(rest), None
        if scheme not in PACKAGE_SCHEMES:
            return None, None
        name = rest.lstrip("/").split("/", 1)[0]
        for d in search_dirs:
            candidate = Path(f"{d}/{rest}")
            if candidate.exists():
                return candidate, Path(f"{d}/{name}")
        return None, None
    path = Path(filename)
    if path.is_absolute():
        return path, None
    for d in search_dirs:
        candidate = Path(f"{d}/{filename}")
        if candidate.exists():
            return candidate, None
    return None, None


def _inside(path: Path, roots: Sequence[Path]) -> bool:
    return any(path == root or root in path.parents for root in roots)


def own_package(urdf_path: Path, package: Path) -> Path | None:
    """The real path of ``package`` when it is the URDF's own ROS package, else ``None``.

    It is when the folder holds a ``package.xml``, is not itself a symbolic link (a link
    named like a package could lead anywhere, ``/`` included) and the URDF's real path lies
    inside it.
    """
    if package.is_symlink() or not (package / "package.xml").is_file():
        return None
    own = Path(os.path.realpath(package))
    return own if _inside(Path(os.path.realpath(urdf_path)), [own]) else None


def check_mesh_path(
    urdf_path: Path,
    link: str,
    filename: str,
    found: Path,
    package: Path | None,
    roots: Sequence[Path],
) -> None:
    """Refuse a mesh file outside the mesh roots or not a regular file.

    Args:
        urdf_path: The URDF (named in the error).
        link: The link whose visual it is.
        filename: The mesh name as the URDF writes it.
        found: The file it resolved to.
        package: For ``package://NAME/...``, the package folder it was found in.
        roots: :func:`mesh_roots` of the URDF.

    Raises:
        ModelError: Naming the URDF, the link, the mesh, the real path and the roots.
    """
    real = Path(os.path.realpath(found))
    allowed = list(roots)
    if package is not None:
        own = own_package(urdf_path, package)
        if own is not None:
            allowed.append(own)
    if not _inside(real, allowed):
        raise ModelError(
            f"{urdf_path}: link {shown(link)}: mesh {shown(filename)} leads to {real}, "
            f"outside the model's folders ({', '.join(str(r) for r in allowed)}); meshes are "
            "read only from there. Add its folder to model.package_dirs if you trust it."
        )
    if not real.is_file():
        raise ModelError(
            f"{urdf_path}: link {shown(link)}: mesh {shown(filename)} leads to {real}, which "
            "is not a regular file"
        )
    if real.suffix.lower() in TEXTURED_SUFFIXES:
        where = f"{urdf_path}: link {shown(link)}: mesh {shown(filename)}"
        for name in texture_names(real, where):
            _check_texture(where, real.parent, name, allowed)


def texture_names(dae: Path, where: str) -> list[str]:
    """The texture files a Collada mesh names, as written (``init_from`` in ``library_images``).

    Pinocchio's ``MeshcatVisualizer`` embeds each in its page (base64), from wherever the
    name leads:
    relative to the ``.dae``'s folder, or absolute. Read with expat, expanding nothing.

    Raises:
        ModelError: The file is not well-formed XML or has a document type declaration.
    """
    names: list[str] = []
    stack: list[str] = []
    text: list[str] | None = None

    def local(tag: str) -> str:
        return tag.rsplit(":", 1)[-1]

    def start(tag: str, _attrs: dict[str, str]) -> None:
        nonlocal text
        stack.append(local(tag))
        if stack[-1] == "init_from" and "library_images" in stack:
            text = []

    def end(tag: str) -> None:
        nonlocal text
        if stack.pop() == "init_from" and text is not None:
            if "".join(text):
                names.append("".join(text))
            text = None

    def chars(data: str) -> None:
        if text is not None:
            text.append(data)

    def refuse(*_: object) -> None:
        raise _RefusedMesh("has a document type declaration; entities are never expanded")

    parser = expat.ParserCreate()
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    parser.StartDoctypeDeclHandler = refuse
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    try:
        with dae.open("rb") as fh:
            while chunk := fh.read(1 << 16):
                parser.Parse(chunk, False)
            parser.Parse(b"", True)
    except _RefusedMesh as exc:
        raise ModelError(f"{where} leads to {dae}, which {exc}") from None
    except expat.ExpatError as exc:
        raise ModelError(
            f"{where} leads to {dae}, which is not well-formed XML: "
            f"{expat.ErrorString(exc.code)} (line {exc.lineno})"
        ) from None
    return names


class _RefusedMesh(Exception):
    """Raised inside an expat handler to stop reading a mesh file."""


def _check_texture(where: str, folder: Path, name: str, allowed: Sequence[Path]) -> None:
    """A texture a mesh names must lie inside ``allowed`` and be a regular file."""
    path = Path(name)
    if not path.is_absolute():
        path = folder / path
    if not os.path.lexists(path):
        return  # missing: the viewer reports it, and embeds nothing
    real = Path(os.path.realpath(path))
    if not _inside(real, allowed):
        raise ModelError(
            f"{where}: texture {shown(name)} leads to {real}, outside the model's folders "
            f"({', '.join(str(r) for r in allowed)}); textures are read only from there"
        )
    if not real.is_file():
        raise ModelError(
            f"{where}: texture {shown(name)} leads to {real}, which is not a regular file"
        )


def check_mesh_files(
    tree: UrdfTree, search_dirs: Sequence[Path], roots: Sequence[Path]
) -> set[Path]:
    """Check every visual mesh of a URDF before Pinocchio reads it (:func:`check_mesh_path`).

    Meshes that are not found are left to Pinocchio, which reports them missing.

    Returns:
        The real paths of the mesh files found (all allowed).
    """
    dirs = [*search_dirs, *env_package_dirs()]
    approved: set[Path] = set()
    for mesh in tree.visual_meshes:
        check_package_name(tree.path, mesh.link, mesh.filename)
        found, package = resolve_mesh(mesh.filename, dirs)
        if found is not None:
            check_mesh_path(tree.path, mesh.link, mesh.filename, found, package, roots)
            approved.add(Path(os.path.realpath(found)))
    return approved


def check_geometry_paths(
    urdf_path: Path, visual: Any, roots: Sequence[Path], approved: set[Path]
) -> None:
    """Check the mesh files of a built visual model (the paths Pinocchio resolved).

    Args:
        urdf_path: The URDF the visual model was built from.
        visual: Its ``pin.GeometryModel``.
        roots: :func:`mesh_roots` of the URDF.
        approved: What :func:`check_mesh_files` returned for it.

    Raises:
        ModelError: A geometry's mesh file is neither approved nor inside the roots.
    """
    for geom in visual.geometryObjects:
        path = str(geom.meshPath)
        if not path or not os.path.exists(path):
            continue  # a primitive (its meshPath is a label such as BOX)
        real = Path(os.path.realpath(path))
        if real in approved:
            continue
        check_mesh_path(urdf_path, str(geom.name), path, Path(path), None, roots)
