"""Runs on a Dask cluster: connect to its scheduler, check and warm its workers, submit.

Needs the optional extra ``pinfollow[cluster]`` (``dask[distributed]``) here and on every
worker (docs/cluster.md). :func:`connect` is what ``--scheduler ADDRESS`` opens (through
:func:`pinfollow.batch.executors.make_executor`):

1. the scheduler must answer within the timeout (a plain TCP connection first, so an
   unreachable address is a clear error, not a hang), and have a worker within it;
2. every worker must compute as this process does (:func:`pinfollow.batch.environment.environment`:
   pinfollow's code, Python, Pinocchio, NumPy, numba): a run's name says what computed it;
3. the warm-up runs once on each worker (:class:`WarmUp`, a Dask worker plugin: a worker
   that joins later runs it too), so the kernels are compiled once per worker before its
   first run, not inside it;
4. the :class:`ClusterExecutor` it yields submits tasks (``pure=False``: every submit is a
   run). A worker that dies mid-run is replaced by the scheduler (the task runs again on
   another worker, up to ``distributed.scheduler.allowed-failures`` times, then fails with
   ``KilledWorker``); when no worker is left for the timeout, the pending tasks fail with a
   :class:`~pinfollow.errors.ClusterError` instead of waiting for ever.

Tasks return their results by value; the client writes every file.
"""

from __future__ import annotations

import asyncio
import concurrent.futures as cf
import contextlib
import functools
import socket
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from ..errors import ClusterError
from .environment import environment, environment_differences

#: Address schemes that run over TCP (reachability is checked with a plain connection).
_TCP_SCHEMES = ("tcp", "tls", "ws", "wss")
#: Largest first message a Dask server may send (its handshake is a few hundred bytes).
MAX_HANDSHAKE_BYTES = 1 << 20
#: The name of the warm-up plugin on the workers (a new registration replaces the last).
WARM_UP_PLUGIN = "pinfollow-warm-up"


def check_reachable(address: str, timeout: float) -> None:
    """Check that a Dask scheduler answers at ``address`` within ``timeout`` seconds.

    A plain TCP connection first (a refused connection is told at once), then the
    scheduler's ``identity`` over Dask's protocol, bounded by ``timeout``: something that
    accepts connections but never answers (another server, a stopped process) is an error,
    not a hang.

    Raises:
        ClusterError: A malformed address, nothing listening, no answer within the
            timeout, or an answer that is not a scheduler's.
    """
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        host, port = parse_host_port(location) if scheme in _TCP_SCHEMES else ("", 0)
    except ValueError as exc:
        raise ClusterError(
            f"--scheduler {address!r}: not a scheduler address ({exc}); expected e.g. "
            "tcp://127.0.0.1:8786"
        ) from None
    if scheme in _TCP_SCHEMES:
        try:
            with socket.create_connection((host, int(port)), timeout=timeout) as sock:
                if scheme == "tcp":
                    _check_first_frame(address, sock, timeout)
        except (OSError, OverflowError, ValueError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise ClusterError(
                f"--scheduler {address}: no scheduler reachable there within {timeout:g} s "
                f"({reason}); start one with 'dask scheduler' (docs/cluster.md)"
            ) from None
    try:
        identity = asyncio.run(asyncio.wait_for(_identity(address), timeout))
    except (asyncio.TimeoutError, TimeoutError):
        raise ClusterError(
            f"--scheduler {address}: cannot connect (no answer as a Dask scheduler within "
            f"{timeout:g} s)"
        ) from None
    except MemoryError:  # a length no Dask message has
        raise ClusterError(
            f"--scheduler {address}: cannot connect (not a Dask scheduler: its answer is no "
            "Dask message)"
        ) from None
    except Exception as exc:
        raise ClusterError(f"--scheduler {address}: cannot connect ({exc})") from None
    if not isinstance(identity, dict) or identity.get("type") != "Scheduler":
        raise ClusterError(f"--scheduler {address}: cannot connect (not a Dask scheduler)")


def _check_first_frame(address: str, sock: socket.socket, timeout: float) -> None:
    """Refuse a server whose first bytes are no Dask message, before Dask's client reads them.

    A Dask server writes its handshake as soon as a connection opens: 8 bytes giving the
    message's length (little-endian), then the message (a few hundred bytes). Dask's client
    allocates whatever length the first 8 bytes give; from another server (an HTTP server's
    ``HTTP/1.1 4``) that is exabytes ("Unable to allocate 3.01 EiB"), or gigabytes it would
    really take. A server that sends nothing within the timeout is no Dask server either
    (an HTTP server waits for a request, then answers what Dask's client would misread).

    Raises:
        ClusterError: Nothing within ``timeout``, or the first 8 bytes give no length a
            Dask handshake has.
    """
    sock.settimeout(timeout)
    head = b""
    with contextlib.suppress(TimeoutError, OSError):
        while len(head) < 8:
            chunk = sock.recv(8 - len(head))
            if not chunk:
                break
            head += chunk
    if not head:
        raise ClusterError(
            f"--scheduler {address}: cannot connect (no answer as a Dask scheduler within "
            f"{timeout:g} s: something accepts connections there but sends nothing)"
        )
    length = int.from_bytes(head.ljust(8, b"\0"), "little")
    if len(head) < 8 or not 0 < length <= MAX_HANDSHAKE_BYTES:
        raise ClusterError(
            f"--scheduler {address}: cannot connect (something answers there, but not as a "
            f"Dask scheduler: its first bytes are no Dask message); is the port "
            "another server's? Start a scheduler with 'dask scheduler' (docs/cluster.md)"
        )


async def _identity(address: str) -> Any:
    """The ``identity`` a Dask server at ``address`` answers."""
    from distributed.core import rpc
    from distributed.security import Security

    args = Security().get_connection_args("client")
    async with rpc(address, connection_args=args) as server:
        return await server.identity()


class WarmUp(WorkerPlugin):
    """A Dask worker plugin that runs a warm-up once on each worker (errors ignored).

    Args:
        task: A picklable callable (a one-step run of the first point of the batch).
    """

    def __init__(self, task: Callable[[], Any]):
        self.task = task

    def setup(self, worker: Any) -> None:
        """Run the warm-up (called by the worker when the plugin is registered or it joins)."""
        with contextlib.suppress(Exception):
            self.task()

    def teardown(self, worker: Any) -> None:
        """Nothing to release."""


class ClusterExecutor(cf.Executor):
    """A :class:`concurrent.futures.Executor` on a Dask client (see the module docstring).

    Args:
        client: A connected ``distributed.Client``.
        address: The scheduler's address (for messages).
        timeout: Seconds without any worker after which pending tasks fail [s].
    """

    def __init__(self, client: Any, address: str, timeout: float):
        self.client = client
        self.address = address
        self.timeout = timeout
        self._futures: dict[cf.Future, Any] = {}
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, daemon=True)
        self._watchdog.start()

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        """Submit ``fn(*args, **kwargs)`` to the cluster; cancelling the future cancels the task."""
        if self._closed.is_set():
            raise RuntimeError("cannot schedule new futures after shutdown")
        task = self.client.submit(fn, *args, pure=False, **kwargs)
        future: cf.Future = cf.Future()
        with self._lock:
            self._futures[future] = task
        future.add_done_callback(self._on_future_done)
        task.add_done_callback(functools.partial(self._on_task_done, future))
        return future

    def _on_future_done(self, future: cf.Future) -> None:
        with self._lock:
            task = self._futures.pop(future, None)
        if future.cancelled() and task is not None and task.status != "finished":
            task.cancel()

    @staticmethod
    def _on_task_done(future: cf.Future, task: Any) -> None:
        if future.done():
            return
        try:
            if task.status == "finished":
                future.set_result(task.result())
            elif task.status == "cancelled":
                future.cancel()
            else:
                future.set_exception(task.exception())
        except cf.InvalidStateError:  # cancelled meanwhile
            pass
        except Exception as exc:  # the result could not be fetched (connection lost)
            with contextlib.suppress(cf.InvalidStateError):
                future.set_exception(exc)

    def _pending(self) -> list[tuple[cf.Future, Any]]:
        with self._lock:
            return [(f, t) for f, t in self._futures.items() if not f.done()]

    def _watch(self) -> None:
        """Fail the pending tasks when no worker was connected for ``timeout`` seconds."""
        alone_since: float | None = None
        while not self._closed.wait(1.0):
            pending = self._pending()
            if not pending:
                alone_since = None
                continue
            try:
                workers = len(self.client.nthreads())
            except Exception:  # the scheduler does not answer: as bad as no worker
                workers = 0
            if workers:
                alone_since = None
                continue
            now = time.monotonic()
            alone_since = alone_since if alone_since is not None else now
            if now - alone_since >= self.timeout:
                error = ClusterError(
                    f"no worker was connected to the scheduler {self.address} for "
                    f"{self.timeout:g} s; {len(pending)} run(s) not done"
                )
                for future, task in pending:
                    with contextlib.suppress(cf.InvalidStateError):
                        future.set_exception(error)
                    with contextlib.suppress(Exception):
                        task.cancel()
                alone_since = None

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Stop submitting; cancel the pending tasks (``cancel_futures``); wait for the rest."""
        pending = self._pending()
        if cancel_futures:
            for future, _ in pending:
                future.cancel()
            with contextlib.suppress(Exception):
                self.client.cancel([t for _, t in pending], force=True)
        elif wait:
            cf.wait([f for f, _ in pending])
        self._closed.set()


def _worker_environment() -> dict[str, str]:
    """What computes runs on the worker this is called on (see :func:`environment`)."""
    return environment()


def check_workers(client: Any, address: str) -> dict[str, dict[str, str]]:
    """Every worker must compute as this process does.

    Returns:
        The environment of each worker, by address.

    Raises:
        ClusterError: A worker cannot import pinfollow, or computes with other code or
            other versions (naming the worker and what differs).
    """
    try:
        found: dict[str, dict[str, str]] = client.run(_worker_environment)
    except Exception as exc:
        raise ClusterError(
            f"the workers of {address} cannot run pinfollow ({type(exc).__name__}: {exc}); "
            "install pinfollow[cluster] on every worker (docs/cluster.md)"
        ) from None
    here = environment()
    for worker, env in sorted(found.items()):
        differences = environment_differences(here, env)
        if differences:
            raise ClusterError(
                f"worker {worker} of {address} computes with {differences}; install the "
                "same versions on the workers as here, so that a run's name says what "
                "computed it (docs/cluster.md)"
            )
    return found


@contextlib.contextmanager
def connect(
    address: str, *, timeout: float, warm_up: Callable[[], Any] | None = None
) -> Iterator[ClusterExecutor]:
    """A :class:`ClusterExecutor` on the scheduler at ``address`` (see the module docstring).

    On an exception in the block (Ctrl-C, SIGTERM) the pending tasks are cancelled on the
    cluster before the client disconnects.

    Raises:
        ClusterError: Dask is not installed, the address is malformed or unreachable, the
            scheduler has no worker within ``timeout``, or a worker computes differently.
    """
    import distributed

    check_reachable(address, timeout)
    try:
        client = distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ClusterError(f"--scheduler {address}: cannot connect ({exc})") from None
    executor: ClusterExecutor | None = None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            raise ClusterError(
                f"the scheduler at {address} has no worker (waited {timeout:g} s); start "
                f"workers with 'dask worker {address}' (docs/cluster.md)"
            ) from None
        check_workers(client, address)
        if warm_up is not None:
            client.register_plugin(WarmUp(warm_up), name=WARM_UP_PLUGIN)
        executor = ClusterExecutor(client, address, timeout)
        yield executor
    except BaseException:
        if executor is not None:
            executor.shutdown(wait=False, cancel_futures=True)
        raise
    else:
        executor.shutdown(wait=True)
    finally:
        with contextlib.suppress(Exception):
            client.close()
