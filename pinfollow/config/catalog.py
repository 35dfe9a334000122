"""The bundled configs with their descriptions: what ``pinfollow configs`` lists and prints."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError, suggest
from ..models.bundled import (
    DEFAULT_CONFIG_NAME,
    config_names,
    configs_dir,
    resolve_config,
    urdf_dir,
)
from .yaml_io import read_yaml


@dataclass(frozen=True)
class BundledConfig:
    """A config that ships with pinfollow, runnable by its name.

    Attributes:
        name: What to give ``pinfollow run`` / ``check`` / ``sweep`` / ``experiment``.
        description: The config's ``description`` key.
        path: Its file.
    """

    name: str
    description: str
    path: Path


def bundled_configs() -> list[BundledConfig]:
    """Every bundled config, by name."""
    out = []
    for name in config_names():
        path = configs_dir() / f"{name}.yaml"
        description = read_yaml(path).get("description") or ""
        out.append(BundledConfig(name, str(description), path))
    return out


def format_config_list(configs: list[BundledConfig]) -> str:
    """A plain-text table of ``configs`` for the command line (the default marked ``*``)."""
    width = max((len(c.name) for c in configs), default=0) + 2
    lines = [
        f"{c.name + (' *' if c.name == DEFAULT_CONFIG_NAME else ''):<{width}}  {c.description}"
        for c in configs
    ]
    lines.append(
        f"(* the default of 'pinfollow run'; run one by name: 'pinfollow run NAME'; "
        f"files in {configs_dir()})"
    )
    return "\n".join(lines)


def portable_text(name: str) -> str:
    """A bundled config's YAML, rewritten to run from any folder.

    Its files are named relative to the bundled configs' folder (``../urdf/sagittal_arm.urdf``,
    ``recording_example.csv``): a bundled model becomes its name (``bundled:sagittal_arm``),
    any other file its absolute path. Comments and layout are kept.

    Raises:
        ConfigError: ``name`` is not a bundled config (the names are listed).
    """
    path = resolve_config(name) if name in config_names() else None
    if path is None:
        raise ConfigError(
            f"no bundled config of that name.{suggest(name, config_names())} Bundled configs: "
            f"{', '.join(config_names())}",
            file=name,
        )
    text = path.read_text(encoding="utf-8")
    models = urdf_dir().resolve()
    for value in sorted(_file_values(read_yaml(path), path.parent), key=len, reverse=True):
        target = (path.parent / value).resolve()
        if target.parent == models and target.suffix == ".urdf":
            new = f"bundled:{target.stem}"
        else:
            new = str(target)
        # the value as a YAML scalar: after "key: " or "- key: ", up to a comment or the end
        text = re.sub(
            rf"(:[ \t]+){re.escape(value)}(?=[ \t]*(#|$))", rf"\g<1>{new}", text, flags=re.M
        )
    return f"# pinfollow configs {name}: its files named so that it runs from any folder\n{text}"


def _file_values(node: object, base: Path) -> set[str]:
    """The strings of a config that name a file relative to ``base``."""
    if isinstance(node, str):
        return (
            {node} if node and not Path(node).is_absolute() and (base / node).is_file() else set()
        )
    if isinstance(node, dict):
        return set().union(*(_file_values(v, base) for v in node.values()))
    if isinstance(node, list):
        return set().union(*(_file_values(v, base) for v in node))
    return set()
