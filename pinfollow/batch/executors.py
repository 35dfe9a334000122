"""Where batches of runs go: the one place that chooses the executor of a command.

:func:`make_executor` is what ``sweep``, ``experiment`` and ``fit`` open for their
``--jobs N`` / ``--scheduler ADDRESS``:

* ``--scheduler``: a Dask cluster (:mod:`pinfollow.batch.cluster`, the optional extra
  ``pinfollow[cluster]``); tasks must carry everything they read
  (:class:`pinfollow.batch.runinputs.RunConfig`) and return their results by value;
* ``jobs > 1``: a :class:`LocalPool` of worker processes on this machine;
* ``jobs == 1``: :class:`InProcessExecutor`, each task run in this process when submitted.

All three are :class:`concurrent.futures.Executor` objects, so any other engine's
executor can be given to :func:`pinfollow.batch.sweep.run_sweep` instead.

A local pool's workers never outlive the command: each asks the kernel to kill it when
its parent dies (``PR_SET_PDEATHSIG`` on Linux) and watches its parent from a thread
(every system), and each leaves Ctrl-C to the parent, which cancels what is queued and
stops the workers at once (:meth:`LocalPool.stop`).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any

from ..errors import ClusterError
from .options import DEFAULT_CLUSTER_TIMEOUT, check_jobs

__all__ = [
    "DEFAULT_CLUSTER_TIMEOUT",
    "InProcessExecutor",
    "LocalPool",
    "check_jobs",
    "make_executor",
]

#: How often a pool worker looks at its parent and at the stop flag [s].
WATCH_INTERVAL = 0.2
_PR_SET_PDEATHSIG = 1


class InProcessExecutor(cf.Executor):
    """An executor that runs every task in the calling process when it is submitted.

    An exception of the task is the future's (as with a pool); Ctrl-C is not: it stops
    the caller.
    """

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        """Run ``fn(*args, **kwargs)`` now; return a finished future."""
        future: cf.Future = cf.Future()
        future.set_running_or_notify_cancel()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:
            future.set_exception(exc)
        return future


def _set_parent_death_signal() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (nothing elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no libc to call: the watchdog thread still runs
        pass


def _watch_parent(parent: int, stop: Any) -> None:
    """End this worker when its parent is gone or asks it to stop (a daemon thread)."""
    while True:
        if stop.wait(WATCH_INTERVAL) or os.getppid() != parent:
            os._exit(1)


def _init_worker(parent: int, stop: Any) -> None:
    """Initializer of a :class:`LocalPool` worker (runs in the worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _set_parent_death_signal()
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent, stop), daemon=True).start()


class LocalPool(cf.ProcessPoolExecutor):
    """A process pool whose workers end with their parent and stop on request.

    Args:
        jobs: Number of worker processes.
    """

    def __init__(self, jobs: int):
        self._stop = multiprocessing.Event()
        super().__init__(
            max_workers=jobs, initializer=_init_worker, initargs=(os.getpid(), self._stop)
        )

    def stop(self) -> None:
        """Cancel the queued tasks and end the workers now (a running task is abandoned)."""
        self._stop.set()
        self.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def make_executor(
    jobs: int = 1,
    scheduler: str | None = None,
    *,
    warm_up: Callable[[], Any] | None = None,
    timeout: float = DEFAULT_CLUSTER_TIMEOUT,
) -> Iterator[cf.Executor]:
    """The executor of ``--jobs N`` / ``--scheduler ADDRESS`` (see the module docstring).

    On leaving the block normally it waits for what was submitted; on an exception
    (Ctrl-C, SIGTERM through :func:`pinfollow.batch.signals.terminate_as_interrupt`) it cancels
    what is queued and stops at once: a local pool's workers are ended, a cluster's pending
    tasks are cancelled.

    Args:
        jobs: Local worker processes (``1``: this process); ignored with ``scheduler``.
        scheduler: Address of a Dask scheduler (``tcp://host:8786``), or ``None``.
        warm_up: Run once before the work: in this process before a pool starts its
            workers (they inherit what it loaded: the compiled kernels), or once on each
            cluster worker (then it must be picklable and read nothing of the client's).
            Its errors are ignored: the tasks report their own.
        timeout: Seconds to wait for the scheduler, for its first worker, and for a
            worker to come back when the last one left [s].

    Raises:
        ConfigError: ``jobs`` is not a positive integer.
        ClusterError: See :func:`pinfollow.batch.cluster.connect`.
    """
    if scheduler is not None:
        try:
            from .cluster import connect
        except ImportError as exc:
            if (exc.name or "").split(".")[0] not in ("distributed", "dask"):
                raise
            raise ClusterError(
                "--scheduler needs Dask's distributed scheduler, which is not installed: "
                "pip install 'pinfollow[cluster]' (here and on every worker)"
            ) from None

        with connect(scheduler, timeout=timeout, warm_up=warm_up) as executor:
            yield executor
        return
    check_jobs(jobs)
    if jobs == 1:
        yield InProcessExecutor()
        return
    if warm_up is not None:
        with contextlib.suppress(Exception):
            warm_up()
    pool = LocalPool(jobs)
    try:
        yield pool
    except BaseException:
        pool.stop()
        raise
    pool.shutdown(wait=True)
