"""What ships inside the package: the bundled configs and URDF models, found by name.

Both live in data packages, ``pinfollow.configs`` and ``pinfollow.urdf`` (the repository's
``configs/`` and ``urdf/`` folders), read through :mod:`importlib.resources`: the same files
in a checkout, an editable install and an installed wheel, wherever the command runs. A
bundled config names its model by a path relative to itself (``../urdf/sagittal_arm.urdf``)
or by name, and reads its data (``recording_example.csv``) from its own folder, so it runs
from the wheel unchanged.
"""

from __future__ import annotations

import importlib.resources
import os
from pathlib import Path

from ..errors import ConfigError, PinfollowError, suggest

#: The config ``pinfollow run`` runs when none is given.
DEFAULT_CONFIG_NAME = "human_prosthetic_elbow"


def _folder(package: str) -> Path:
    """The folder of a data package on disk.

    Raises:
        PinfollowError: The package is not a folder of files (a zipped installation: the
            configs' relative paths need real files).
    """
    root = importlib.resources.files(package)
    if not isinstance(root, Path) or not root.is_dir():
        raise PinfollowError(
            f"{package}: the bundled files are not a folder on disk ({root}); install "
            "pinfollow with pip (unzipped)"
        )
    return root


def configs_dir() -> Path:
    """The folder of the bundled configs."""
    return _folder("pinfollow.configs")


def urdf_dir() -> Path:
    """The folder of the bundled URDF models."""
    return _folder("pinfollow.urdf")


def config_names() -> list[str]:
    """The bundled configs' names (file names without ``.yaml``), sorted."""
    return sorted(p.stem for p in configs_dir().glob("*.yaml"))


def default_config() -> Path:
    """The file of the default config (:data:`DEFAULT_CONFIG_NAME`)."""
    return configs_dir() / f"{DEFAULT_CONFIG_NAME}.yaml"


def resolve_config(config: str | os.PathLike[str]) -> Path:
    """A config argument → its file: a path that exists, else a bundled config's name.

    ``paper_3link`` and ``paper_3link.yaml`` name the bundled config when no such file is
    in the working folder; a path with a folder part (``configs/paper_3link.yaml``) is
    only ever a path.

    Raises:
        ConfigError: Neither a file nor a bundled config: the bundled names are listed,
            with the closest one.
    """
    path = Path(config)
    if path.exists():
        return path
    text = os.fspath(config)
    stem = path.name[: -len(".yaml")] if path.name.endswith(".yaml") else path.name
    names = config_names()
    if stem in names:
        if text == path.name:
            return configs_dir() / f"{stem}.yaml"
        raise ConfigError(
            f"config file not found; a bundled config has that name: give it as {stem!r}, "
            "without a folder",
            file=text,
        )
    raise ConfigError(
        f"config file not found, and no bundled config of that name.{suggest(stem, names)} "
        f"Bundled configs: {', '.join(names)} ('pinfollow configs' describes them)",
        file=text,
    )
