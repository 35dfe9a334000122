"""What computes a run: pinfollow's code and the versions of the packages it depends on.

A run's name (:func:`pinfollow.batch.sweep.run_id`) hashes :func:`environment`, so a resumed
batch never reuses what another version computed, and a cluster worker refuses a task
named for another environment than its own (:func:`check_environment`).
"""

from __future__ import annotations

import functools
import hashlib
import sys
from collections.abc import Mapping
from pathlib import Path

from ..errors import EnvironmentMismatchError


def environment() -> dict[str, str]:
    """What computes a run here: pinfollow's code, Python, Pinocchio, NumPy and numba.

    ``numba`` is ``"not used"`` when the compiled kernels are off (``PINFOLLOW_NO_JIT=1``,
    numba missing, or switched off by :func:`pinfollow.fast.kernels.use_compiled`): the plain
    path agrees with them to 1e-12, not to the last bit.
    """
    import numpy as np
    import pinocchio as pin

    from ..fast import kernels

    numba = "not used"
    if kernels.AVAILABLE and kernels.compiled_wanted():
        import numba as nb

        numba = str(nb.__version__)
    return {
        "pinfollow": code_fingerprint(),
        "python": f"{sys.version_info.major}.{sys.version_info.minor}",
        "pin": str(pin.__version__),
        "numpy": str(np.__version__),
        "numba": numba,
    }


def check_environment(expected: Mapping[str, str], where: str = "this worker") -> None:
    """Raise unless this process computes as ``expected`` says (the client's environment).

    Raises:
        EnvironmentMismatchError: Naming what differs (a worker's result would be stored
            under a name that says otherwise).
    """
    differences = environment_differences(expected, environment())
    if differences:
        raise EnvironmentMismatchError(
            f"{where} computes with {differences}; install the same versions on the "
            "workers as where the runs are submitted"
        )


def environment_differences(expected: Mapping[str, str], actual: Mapping[str, str]) -> str:
    """``"numpy 2.0.1 (client: 2.1.0), ..."`` for what differs, ``""`` when nothing does."""
    keys = sorted(set(expected) | set(actual))
    shown = {"pinfollow": "pinfollow code"}
    return ", ".join(
        f"{shown.get(k, k)} {actual.get(k, 'missing')} (client: {expected.get(k, 'missing')})"
        for k in keys
        if expected.get(k) != actual.get(k)
    )


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A hash of pinfollow's own source files: it changes whenever the code does."""
    root = Path(__file__).resolve().parents[1]  # the pinfollow package
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]
