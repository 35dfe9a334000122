"""Where the fit's batches run: the one place that chooses the executor.

Every batch of the fit (the identification's searches, the free-run checks, the tuning's
simulations) is submitted to the :class:`concurrent.futures.Executor` that
:func:`open_executor` yields: a local process pool of ``jobs`` workers, or, with one
job, :class:`InProcessExecutor`, which runs each task at once in this process. Tasks are
picklable and return their results by value; they read no file of the client but the
model the config names.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
from collections.abc import Callable, Iterator
from typing import Any

from ..errors import ConfigError


class InProcessExecutor(cf.Executor):
    """An executor that runs every task in the calling process when it is submitted."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        """Run ``fn(*args, **kwargs)`` now; return a finished future."""
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:  # the caller sees it through the future, as with a pool
            future.set_exception(exc)
        return future


@contextlib.contextmanager
def open_executor(jobs: int, warm_up: Callable[[], None] | None = None) -> Iterator[cf.Executor]:
    """The executor of ``--jobs N``: a process pool, or this process for ``jobs == 1``.

    Args:
        jobs: Number of worker processes (≥ 1).
        warm_up: Run once before the pool starts, so that forked workers inherit what it
            loaded (the compiled kernels).

    Raises:
        ConfigError: ``jobs`` is not a positive integer.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"--jobs expects a positive integer, got {jobs!r}")
    if jobs == 1:
        yield InProcessExecutor()
        return
    if warm_up is not None:
        warm_up()
    pool = cf.ProcessPoolExecutor(max_workers=jobs)
    try:
        yield pool
    finally:
        pool.shutdown(cancel_futures=True)
