"""Config text in and out: read a YAML file, apply dotted-key overrides, dump YAML."""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from .reader import kind
from .safe_yaml import MAX_YAML_BYTES, dump_yaml, load_yaml, yaml_value


def read_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a config file with :func:`~pinfollow.config.safe_yaml.load_yaml` (``yaml.safe_load`` with bounds).

    Raises:
        ConfigError: The file is missing, too large, not text, not YAML, passes a bound
            of :mod:`.safe_yaml` (aliases, nesting, duplicate keys, huge integers), or is
            not a mapping at the top.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError("is a folder, expected a YAML config file", file=str(path))
    if not path.is_file():
        raise ConfigError("config file not found", file=str(path))
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_YAML_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot be read: {exc.strerror or exc}", file=str(path)) from None
    if len(raw) > MAX_YAML_BYTES:
        raise ConfigError(
            f"larger than {MAX_YAML_BYTES // (1024 * 1024)} MiB; a config is a few kilobytes",
            file=str(path),
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"not a text file (byte {exc.start} is not UTF-8)", file=str(path)
        ) from None
    data = load_yaml(text, file=str(path))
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
            value = yaml_value(text, key=key.strip(), flag="--set")
        except ConfigError as exc:
            raise exc.located(file=file) from None
        items.append((key.strip(), value))
    return items


def dump_config(config: Mapping[str, Any]) -> str:
    """The resolved configuration as YAML text (read back equal by :func:`read_yaml`)."""
    return dump_yaml(_plain(config))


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
