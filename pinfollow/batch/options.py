"""Command-line options of the commands that run batches: ``--scheduler``, ``--cluster-timeout``, ``--jobs``.

Kept apart from :mod:`pinfollow.batch.executors` (process pools, a cluster) so that the command
line can offer them without importing ``concurrent.futures`` and ``multiprocessing``:
a single ``pinfollow run`` needs neither (docs/performance.md, "Start-up of a single run").
"""

from __future__ import annotations

import argparse
from typing import Any

from ..errors import ConfigError

#: Seconds to wait for a scheduler to answer, for its first worker, and after the last
#: worker left (``--cluster-timeout``).
DEFAULT_CLUSTER_TIMEOUT = 30.0


def add_scheduler_options(parser: argparse.ArgumentParser) -> None:
    """``--scheduler ADDRESS`` and ``--cluster-timeout S`` of a command that runs batches."""
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster of this scheduler (e.g. tcp://127.0.0.1:8786) instead "
        "of local processes [cluster]; see docs/cluster.md",
    )
    parser.add_argument(
        "--cluster-timeout",
        type=_positive_seconds,
        default=DEFAULT_CLUSTER_TIMEOUT,
        metavar="S",
        help="seconds to wait for the scheduler, for a first worker, and without any "
        f"worker before failing (default {DEFAULT_CLUSTER_TIMEOUT:g})",
    )


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def check_jobs(jobs: Any) -> int:
    """``--jobs``: a positive integer.

    Raises:
        ConfigError: Anything else.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"--jobs expects a positive integer, got {jobs!r}")
    return jobs
