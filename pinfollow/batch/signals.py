"""SIGTERM handled like Ctrl-C: the command stops the same way, keeping what it finished.

``kill PID`` (and a batch system ending a job) sends SIGTERM. Inside
:func:`terminate_as_interrupt` it raises :class:`Terminated`, a ``KeyboardInterrupt``, in
the main thread, so the code that handles Ctrl-C (cancel what is queued, stop the
workers, write the results of the finished runs) handles it too; the command line then
exits with status 143 (128 + 15) instead of 130.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

from ..errors import Terminated


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated("terminated (SIGTERM)")


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (main thread only; else a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
