"""Named models: the bundled ``urdf/`` files and example-robot-data's robots by name.

A config may name its model instead of giving a path: ``sagittal_arm`` or
``bundled:sagittal_arm`` for a file of pinfollow's ``urdf/`` folder, and
``example-robot-data:ur5`` for a robot of the example-robot-data distribution. That
distribution (6.x) ships only files, without a Python loader; its folder is found from the
installed distribution's file list, or from the environment variable
``PINFOLLOW_EXAMPLE_ROBOT_DATA`` (the folder holding ``human_description/``,
``ur_description/``, ...).
"""

from __future__ import annotations

import functools
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import ModelError, suggest
from .bundled import urdf_dir

#: Folder of the models that ship with pinfollow (the data package ``pinfollow.urdf``).
BUNDLED_URDF_DIR = urdf_dir()

#: Environment variable naming example-robot-data's ``robots`` folder.
ENV_EXAMPLE_ROBOT_DATA = "PINFOLLOW_EXAMPLE_ROBOT_DATA"

#: Name of the example-robot-data distribution.
EXAMPLE_ROBOT_DATA_DIST = "example-robot-data"

#: example-robot-data models by name: URDF path relative to the ``robots`` folder.
EXAMPLE_ROBOT_DATA_MODELS: dict[str, str] = {
    "human": "human_description/robots/human.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "talos_left_arm": "talos_data/robots/talos_left_arm.urdf",
    "icub_reduced": "icub_description/robots/icub_reduced.urdf",
}

#: The package name example-robot-data's mesh URIs use (``package://example-robot-data/...``).
EXAMPLE_ROBOT_DATA_PACKAGE = "example-robot-data"


@dataclass(frozen=True)
class ModelInfo:
    """A model that can be named in a config.

    Attributes:
        spec: What to write as ``model.urdf`` (``bundled:sagittal_arm``).
        source: ``bundled`` or ``example-robot-data``.
        name: The model's short name.
        path: The URDF file, or ``None`` when the file is not installed.
    """

    spec: str
    source: str
    name: str
    path: Path | None


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of example-robot-data.

    The environment variable ``PINFOLLOW_EXAMPLE_ROBOT_DATA`` wins when set; otherwise the
    folder is found from the installed distribution's list of files.

    Raises:
        ModelError: When the variable names no folder, or the distribution is not
            installed or holds no ``robots`` folder.
    """
    override = os.environ.get(ENV_EXAMPLE_ROBOT_DATA)
    if override:
        path = Path(override).expanduser()
        if not path.is_dir():
            raise ModelError(
                f"{ENV_EXAMPLE_ROBOT_DATA}={override}: not a folder (it must name "
                "example-robot-data's robots folder, the one holding ur_description/)"
            )
        return path.resolve()
    return _installed_robots_dir()


#: Where example-robot-data's robots are, relative to an installation prefix.
_ROBOTS_MARKER = ("share", "example-robot-data", "robots")
#: The folder of site-packages in which cmeel wheels (Pinocchio's, example-robot-data's)
#: install their prefix.
_CMEEL_PREFIX = "cmeel.prefix"


@functools.lru_cache(maxsize=1)
def _installed_robots_dir() -> Path:
    """The ``robots`` folder of the installed distribution.

    The wheel puts its data in ``cmeel.prefix/share/example-robot-data/robots`` beside
    the installed packages: that folder is taken when one of ``sys.path`` holds it.
    Otherwise (another layout) the distribution's file list is scanned, once per process
    (tens of thousands of entries: about 25 ms with the import of ``importlib.metadata``,
    which is why neither happens at import nor for the usual layout).
    """
    for entry in sys.path:
        usual = Path(entry or ".", _CMEEL_PREFIX, *_ROBOTS_MARKER)
        if usual.is_dir():
            return usual.resolve()
    import importlib.metadata

    try:
        dist = importlib.metadata.distribution(EXAMPLE_ROBOT_DATA_DIST)
    except importlib.metadata.PackageNotFoundError:
        raise ModelError(
            f"the {EXAMPLE_ROBOT_DATA_DIST} distribution is not installed "
            f"(pip install {EXAMPLE_ROBOT_DATA_DIST}), and {ENV_EXAMPLE_ROBOT_DATA} is not set"
        ) from None
    marker = _ROBOTS_MARKER
    for file in dist.files or ():
        parts = Path(str(file)).parts
        for i in range(len(parts) - len(marker)):
            if parts[i : i + len(marker)] == marker:
                root = Path(str(dist.locate_file(Path(*parts[: i + len(marker)]))))
                if root.is_dir():
                    return root.resolve()
    raise ModelError(
        f"the installed {EXAMPLE_ROBOT_DATA_DIST} distribution holds no "
        f"share/example-robot-data/robots folder; set {ENV_EXAMPLE_ROBOT_DATA} to that folder"
    )


def package_dirs_for(urdf_path: Path) -> list[Path]:
    """Extra package dirs a URDF of example-robot-data needs for its meshes.

    example-robot-data's meshes are named ``package://example-robot-data/robots/...``,
    resolved against the ``share`` folder two levels above ``robots``.
    """
    try:
        robots = example_robot_data_dir()
    except ModelError:
        return []
    try:
        urdf_path.resolve().relative_to(robots)
    except ValueError:
        return []
    share = robots.parent.parent
    return [share] if (share / EXAMPLE_ROBOT_DATA_PACKAGE).is_dir() else []


def resolve_named_model(spec: str) -> Path:
    """Resolve ``SOURCE:NAME`` to a URDF path.

    Sources: ``bundled`` (pinfollow's ``urdf/`` folder) and ``example-robot-data``.

    Raises:
        ModelError: When the source or the name is unknown, or the file is not installed.
    """
    source, _, name = spec.partition(":")
    if source == "bundled":
        path = BUNDLED_URDF_DIR / f"{name}.urdf"
        if path.is_file():
            return path.resolve()
        names = sorted(p.stem for p in BUNDLED_URDF_DIR.glob("*.urdf"))
        raise ModelError(
            f"{spec}: no bundled model {name!r}.{suggest(name, names)} "
            f"Bundled models: {', '.join(names)}"
        )
    if source == EXAMPLE_ROBOT_DATA_DIST:
        if name not in EXAMPLE_ROBOT_DATA_MODELS:
            known = list(EXAMPLE_ROBOT_DATA_MODELS)
            raise ModelError(
                f"{spec}: unknown example-robot-data model {name!r}.{suggest(name, known)} "
                f"Known names: {', '.join(known)}. Other files of the distribution can be "
                "given by path."
            )
        path = example_robot_data_dir() / EXAMPLE_ROBOT_DATA_MODELS[name]
        if not path.is_file():
            raise ModelError(f"{spec}: {path} is not installed")
        return path.resolve()
    raise ModelError(
        f"{spec}: unknown model source {source!r}.{suggest(source, _SOURCES)} "
        f"Known sources: {', '.join(_SOURCES)}"
    )


_SOURCES = ("bundled", EXAMPLE_ROBOT_DATA_DIST)


def list_models() -> list[ModelInfo]:
    """Every model a config can name: the bundled ones, then example-robot-data's.

    An example-robot-data model whose file is not installed is listed with ``path=None``.
    """
    out = [
        ModelInfo(spec=f"bundled:{p.stem}", source="bundled", name=p.stem, path=p.resolve())
        for p in sorted(BUNDLED_URDF_DIR.glob("*.urdf"))
    ]
    try:
        robots: Path | None = example_robot_data_dir()
    except ModelError:
        robots = None
    for name, rel in EXAMPLE_ROBOT_DATA_MODELS.items():
        path = robots / rel if robots is not None else None
        out.append(
            ModelInfo(
                spec=f"{EXAMPLE_ROBOT_DATA_DIST}:{name}",
                source=EXAMPLE_ROBOT_DATA_DIST,
                name=name,
                path=path if path is not None and path.is_file() else None,
            )
        )
    return out


def format_model_list(models: list[ModelInfo]) -> str:
    """A plain-text table of ``models`` for the command line."""
    width = max((len(m.spec) for m in models), default=0)
    lines = [
        f"{m.spec:<{width}}  {m.path if m.path is not None else '(not installed)'}" for m in models
    ]
    return "\n".join(lines)
