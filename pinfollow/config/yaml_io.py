"""Config text in and out: read a YAML file, apply dotted-key overrides, dump YAML."""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..errors import ConfigError
from .reader import kind


def read_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a config file with ``yaml.safe_load``.

    Raises:
        ConfigError: The file is missing, not YAML, or not a mapping at the top.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("config file not found", file=str(path))
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"not valid YAML{where}: {problem}", file=str(path)) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not a text file: {exc}", file=str(path)) from None
    if not isinstance(data, dict):
        raise ConfigError(
            f"expected a mapping of sections at the top, got {kind(data)}", file=str(path)
        )
    return data


def apply_overrides(
    cfg: dict[str, Any],
    overrides: Mapping[str, Any] | Sequence[str] | None,
    file: str | None = None,
) -> dict[str, Any]:
    """Return a copy of ``cfg`` with dotted-key overrides applied.

    ``overrides`` is a mapping ``{"follower.alpha": 20}`` or a list of ``"KEY=VALUE"``
    strings (the CLI's ``--set``), whose values are parsed as YAML (``20`` is a number,
    ``[1, 2]`` a list, an empty value is null: the key's default).

    Raises:
        ConfigError: An item is not ``KEY=VALUE``, a key is not dotted, or a key runs
            through a value that is not a section.
    """
    out = copy.deepcopy(cfg)
    if not overrides:
        return out
    for key, value in _override_items(overrides, file):
        parts = key.split(".")
        if not all(parts):
            raise ConfigError(f"not a dotted key: {key!r}", key=key, file=file)
        node = out
        for i, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(
                    f"cannot set {key!r}: {'.'.join(parts[: i + 1])} is not a section",
                    key=key,
                    file=file,
                )
            node = child
        node[parts[-1]] = value
    return out


def _override_items(
    overrides: Mapping[str, Any] | Sequence[str], file: str | None
) -> list[tuple[str, Any]]:
    """(dotted key, value) pairs of a mapping or of ``KEY=VALUE`` strings."""
    if isinstance(overrides, Mapping):
        return list(overrides.items())
    items = []
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}", file=file)
        key, _, text = item.partition("=")
        try:
            value = yaml.safe_load(text) if text.strip() else None
        except yaml.YAMLError:
            value = text
        items.append((key.strip(), value))
    return items


def dump_config(config: Mapping[str, Any]) -> str:
    """The resolved configuration as YAML text."""
    return yaml.safe_dump(_plain(config), sort_keys=False, default_flow_style=None)


def _plain(value: Any) -> Any:
    """Plain Python values (no NumPy scalars or arrays, no tuples) for ``yaml.safe_dump``."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value
