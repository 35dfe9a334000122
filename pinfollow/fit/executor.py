"""Where the fit's batches run: the executor of ``--jobs N`` / ``--scheduler ADDRESS``.

Every batch of the fit (the identification's searches, the free-run checks, the tuning's
simulations) is submitted to the :class:`concurrent.futures.Executor` that
:func:`open_executor` yields, the one :func:`pinfollow.batch.executors.make_executor` chooses
for every command: a local process pool of ``jobs`` workers, this process for one job
(:class:`InProcessExecutor`), or the workers of a Dask cluster. Tasks are picklable and
return their results by value; the simulations carry the files they read
(:class:`pinfollow.batch.runinputs.RunConfig`) when they go to a cluster, and the searches carry
their recordings' data as arrays.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
from collections.abc import Callable, Iterator
from typing import Any

from ..batch.executors import DEFAULT_CLUSTER_TIMEOUT, InProcessExecutor, make_executor

__all__ = ["InProcessExecutor", "open_executor"]


@contextlib.contextmanager
def open_executor(
    jobs: int,
    warm_up: Callable[[], Any] | None = None,
    *,
    scheduler: str | None = None,
    timeout: float = DEFAULT_CLUSTER_TIMEOUT,
) -> Iterator[cf.Executor]:
    """The executor of ``--jobs N`` (or ``--scheduler``): see :func:`make_executor`.

    Raises:
        ConfigError: ``jobs`` is not a positive integer.
        ClusterError: The cluster cannot be used.
    """
    with make_executor(jobs, scheduler, warm_up=warm_up, timeout=timeout) as executor:
        yield executor
