"""The name of a run: a hash of everything its result depends on.

A run's result depends on its config and overrides, on the bytes of every file it reads
(the URDF, attached devices, recordings, a user's modules: their digests, by role, from
:mod:`pinfollow.batch.runinputs`) and on the code that computes it: pinfollow's own
source (:func:`pinfollow.batch.environment.code_fingerprint`), the Python version and the
versions of Pinocchio, NumPy and numba (or that the compiled kernels are off):
:func:`pinfollow.batch.environment.environment`. A resumed sweep, experiment or fit
reuses a finished run only when all of these are the same. The name is computed where
the runs are submitted (the client of a cluster), from the client's files, so it is the
same whichever machine then runs it.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

from ..environment import (
    EnvironmentMismatchError,
    check_environment,
    code_fingerprint,
    environment,
    environment_differences,
)

__all__ = [
    "EnvironmentMismatchError",
    "check_environment",
    "code_fingerprint",
    "environment",
    "environment_differences",
    "run_id",
]


def run_id(
    config: Mapping[str, Any],
    overrides: Mapping[str, Any],
    inputs: Mapping[str, str] | None = None,
    env: Mapping[str, str] | None = None,
) -> str:
    """A stable name of one run (16 hex digits).

    Args:
        config: The config mapping (before overrides).
        overrides: The run's overrides (and anything else that makes it another run).
        inputs: Role → digest of every file the run reads
            (:meth:`pinfollow.batch.runinputs.RunInputs.digests`).
        env: The environment that computes it (default: this process's,
            :func:`environment`).
    """
    content: dict[str, Any] = {
        "config": config,
        "overrides": overrides,
        "environment": dict(env if env is not None else environment()),
    }
    if inputs:
        content["inputs"] = dict(sorted(inputs.items()))
    blob = json.dumps(content, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]
