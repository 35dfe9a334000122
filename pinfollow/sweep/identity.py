"""The name of a run: a hash of its config, its overrides and the code that computes it."""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def run_id(
    config: Mapping[str, Any], overrides: Mapping[str, Any], sources: Sequence[str] = ()
) -> str:
    """A stable name of one run (16 hex digits).

    It hashes the config, its overrides and the code (:func:`code_fingerprint`), so a
    resumed sweep reuses only the runs the same pinfollow computed; with ``sources`` (the
    files of a user's follower or leader the run imports) their bytes too.
    """
    content: dict[str, Any] = {"config": config, "overrides": overrides, "code": code_fingerprint()}
    if sources:
        content["sources"] = {str(p): _file_digest(str(p)) for p in sorted(sources)}
    blob = json.dumps(content, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _file_digest(path: str) -> str:
    """A hash of a file's bytes (``"missing"`` when it cannot be read)."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    except OSError:
        return "missing"


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A hash of pinfollow's own source files: it changes whenever the code does."""
    root = Path(__file__).resolve().parent.parent  # the pinfollow package
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]
