"""JSON that every parser reads: ``null`` where a number is NaN or infinite.

Python's :mod:`json` writes ``NaN``, ``Infinity`` and ``-Infinity``, which are not JSON:
C libraries (cJSON, jansson), C#/Unity's ``JsonUtility`` and JavaScript's ``JSON.parse``
refuse the whole file. Every JSON file pinfollow writes (``metrics.json``,
``timing.json``, ``overrides.json``, ``report.json``, a study's ``session.json`` ...) goes
through :func:`dumps`, which converts the value first (:func:`strict`: a non-finite float
becomes ``None``, NumPy scalars and arrays become Python numbers and lists, paths become
strings) and then serialises with ``allow_nan=False``: a non-strict token cannot reach a
file by construction, and an object JSON has no form for is a ``TypeError`` (a bug), not
a ``repr`` in the file.

Readers of our own files map ``null`` back to NaN where a number is expected
(:func:`numbers_of`); files of older versions, which may hold ``NaN``, still read.

Layer: imports only the standard library and NumPy.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any

import numpy as np

#: Largest JSON file read back [bytes] (metrics and timing files are a few kilobytes).
MAX_JSON_BYTES = 64 << 20


def strict(value: Any) -> Any:
    """``value`` as plain JSON data: non-finite floats as ``None``, NumPy and paths converted.

    Raises:
        TypeError: A value JSON cannot represent (a set, an object): a programming error.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, int):
        return int(value)
    if isinstance(value, np.generic):
        return strict(value.item())
    if isinstance(value, Mapping):
        return {_key(k): strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict(value.tolist())
    if isinstance(value, PurePath):
        return str(value)
    raise TypeError(f"no JSON form for a {type(value).__name__}: {value!r:.80}")


def _key(key: Any) -> str:
    if isinstance(key, str):
        return key
    if isinstance(key, (bool, int, float, np.generic)) or key is None:
        return json.dumps(strict(key))
    raise TypeError(f"no JSON key for a {type(key).__name__}: {key!r:.80}")


def dumps(value: Any, indent: int | None = 2) -> str:
    """Strict JSON text of ``value`` (see :func:`strict`), key order kept."""
    return json.dumps(strict(value), indent=indent, allow_nan=False)


def read(path: str | os.PathLike[str], max_bytes: int = MAX_JSON_BYTES) -> Any:
    """Read a JSON file of at most ``max_bytes`` (``NaN`` of older files is accepted).

    Raises:
        OSError: The file cannot be read.
        ValueError: It is larger than ``max_bytes``, not UTF-8 or not JSON.
    """
    with open(path, "rb") as fh:
        raw = fh.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise ValueError(f"larger than {max_bytes} bytes")
    return json.loads(raw.decode("utf-8"))


def numbers_of(data: Mapping[str, Any]) -> dict[str, Any]:
    """A flat mapping read back with ``null`` as NaN (metrics are floats; NaN was written as null)."""
    return {k: math.nan if v is None else v for k, v in data.items()}
