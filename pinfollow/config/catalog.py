"""The bundled configs with their descriptions: what ``pinfollow configs`` lists."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..bundled import DEFAULT_CONFIG_NAME, config_names, configs_dir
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
