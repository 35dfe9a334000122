"""``results.csv`` of a sweep: one row per point, the overrides then every metric."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ...files.atomic import atomic_open


def write_results(path: Path, rows: Sequence[Mapping[str, Any]], keys: Sequence[str] = ()) -> Path:
    """Write ``results.csv``: ``run``, ``status``, the override ``keys``, metrics, ``error``.

    Metric columns are sorted by name; ``error`` (a failed run's message) comes last.
    """
    fixed = ["run", "status", *keys]
    metric_cols = sorted({c for r in rows for c in r if c not in fixed and c != "error"})
    columns = fixed + metric_cols + (["error"] if any("error" in r for r in rows) else [])
    with atomic_open(path, newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row.get(c, "")) for c in columns])
    return path


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return str(value)
