"""Where a URDF's mesh files may come from: only inside the model's own folders.

A visual mesh is read when the visual model is built, and the viewer's HTML export embeds
it whole. A URDF names its meshes by ``package://NAME/...``, a path relative to the
package dirs (Pinocchio searches the URDF's folder first) or an absolute path, and any of
them can climb out (``package://../../x``, ``../../../etc/x.obj``, a symbolic link). So
every mesh must resolve — after following symbolic links — inside one of these *mesh
roots*:

* the model's own folder: the nearest of the URDF's folder and its four parents that
  holds a ``package.xml`` (a ROS package, such as example-robot-data's share folder),
  else the URDF's folder — or its parent when that folder is named ``urdf`` or
  ``robots`` (``NAME/urdf/robot.urdf`` with ``NAME/meshes/``);
* for ``package://NAME/...``: the package ``NAME`` found in a search folder, when the
  URDF itself lies inside it (a package's meshes, found next to its ``urdf/``);
* the folders of ``model.package_dirs`` and of an attachment's ``package_dirs``, and
  those of the ``ROS_PACKAGE_PATH`` environment variable (folders the user named);
* example-robot-data's folder (``share/example-robot-data``), when it is installed.

A mesh outside them, or one that is not a regular file (a device, a pipe), is refused
with a :class:`~pinfollow.errors.ModelError` naming the URDF, the link, the mesh and
where it led, before Pinocchio opens it (:func:`check_mesh_files`) and again on the
paths Pinocchio resolved (:func:`check_geometry_paths`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import ModelError
from .urdf_xml import UrdfTree

#: Parents of the URDF's folder searched for a ``package.xml``.
PACKAGE_LEVELS = 4
#: Names of a URDF's folder whose parent is the model's folder.
LAYOUT_FOLDERS = ("urdf", "robots")
#: Environment variable whose folders (``:``-separated) also hold packages.
ROS_PACKAGE_PATH = "ROS_PACKAGE_PATH"


def model_folder(urdf_path: Path) -> Path:
    """The model's own folder (real path).

    The nearest of the URDF's folder and its :data:`PACKAGE_LEVELS` parents that holds a
    ``package.xml``; else the URDF's folder, or its parent when that folder is named
    ``urdf`` or ``robots`` (the ``NAME/urdf/robot.urdf`` + ``NAME/meshes/`` layout).
    """
    folder = Path(os.path.realpath(urdf_path)).parent
    for candidate in [folder, *list(folder.parents)[:PACKAGE_LEVELS]]:
        if (candidate / "package.xml").is_file():
            return candidate
    if folder.name in LAYOUT_FOLDERS and folder.parent != folder:
        return folder.parent
    return folder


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

    roots = [model_folder(urdf_path), *configured, *env_package_dirs()]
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
        if scheme not in ("package", "model"):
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
        own = Path(os.path.realpath(package))
        if _inside(Path(os.path.realpath(urdf_path)), [own]):
            allowed.append(own)
    if not _inside(real, allowed):
        raise ModelError(
            f"{urdf_path}: link {link!r}: mesh {filename!r} leads to {real}, outside the "
            f"model's folders ({', '.join(str(r) for r in allowed)}); meshes are read only "
            "from there. Add its folder to model.package_dirs if you trust it."
        )
    if not real.is_file():
        raise ModelError(
            f"{urdf_path}: link {link!r}: mesh {filename!r} leads to {real}, which is not "
            "a regular file"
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
