"""Sweep grids: ``--grid KEY=V1,V2,...`` items parsed, and their Cartesian product."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

from ...config.safe_yaml import yaml_value
from ...errors import ConfigError

#: A grid: dotted config key → the values it takes.
Grid = dict[str, list[Any]]


def _split_top(text: str) -> list[str]:
    """Split at commas outside brackets and quotes (``[1, 2],3`` → ``["[1, 2]", "3"]``)."""
    parts: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        if ch == "," and depth == 0 and not quote:
            parts.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    parts.append("".join(cur))
    if depth != 0 or quote:
        raise ConfigError(f"--grid {text!r}: unbalanced brackets or quotes")
    return parts


def parse_grid(items: Sequence[str] | Mapping[str, Sequence[Any]]) -> Grid:
    """Parse ``--grid KEY=V1,V2,...`` items (or check a mapping) into a grid.

    Values are YAML (``0.5`` is a number, ``[1, 2]`` a list); commas inside brackets do
    not split.

    Raises:
        ConfigError: An item without ``=``, a malformed dotted key, an empty value, a key
            given twice, or a key with no values.
    """
    grid: Grid = {}
    if isinstance(items, Mapping):
        pairs = [(str(k), list(v) if isinstance(v, (list, tuple)) else v) for k, v in items.items()]
        for key, values in pairs:
            if not isinstance(values, list):
                raise ConfigError(f"grid key {key!r}: expected a list of values, got {values!r}")
            _check_key(key)
            if not values:
                raise ConfigError(f"grid key {key!r}: no values")
            grid[key] = values
        return grid
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--grid expects KEY=V1,V2,...; got {item!r} (no '=')")
        key, _, text = item.partition("=")
        key = key.strip()
        _check_key(key)
        if key in grid:
            raise ConfigError(f"--grid key {key!r} given twice; list all its values in one --grid")
        if not text.strip():
            raise ConfigError(f"--grid {key}: no values after '='")
        values = []
        for part in _split_top(text):
            if not part.strip():
                raise ConfigError(f"--grid {key}: empty value in {text!r}")
            values.append(yaml_value(part, key=key, flag="--grid"))
        grid[key] = values
    return grid


def _check_key(key: str) -> None:
    parts = key.split(".")
    if not key or not all(p.strip() for p in parts) or any(" " in p for p in parts):
        raise ConfigError(f"grid: not a dotted config key: {key!r} (e.g. follower.alpha)")


def expand_grid(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """The Cartesian product of a grid, last key fastest: a list of override mappings."""
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]
