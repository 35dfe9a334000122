"""Timing of a connection: a bounded latency histogram and an absolute-deadline scheduler.

:class:`LatencyHistogram` keeps counts in logarithmic bins (each 1 % wide) from 1 µs to
100 s, so an hour at 1 kHz costs the same memory as a second: its percentiles are exact
to the bin (≤ 1 % too high) and its maximum is exact. :class:`Ticker` keeps a rate with
deadlines ``t₀ + k/rate`` on the monotonic clock (no drift: a late tick does not push the
next one), sleeping until shortly before each deadline and spinning the rest.
"""

from __future__ import annotations

import math
import time

import numpy as np

#: Smallest and largest latency the histogram resolves [µs]; values outside go to the
#: first or last bin (the maximum is kept exactly).
HIST_MIN_US = 1.0
HIST_MAX_US = 1e8
#: Relative width of a bin.
HIST_STEP = 0.01


class LatencyHistogram:
    """Counts of latencies [µs] in bins ``[lo·(1+s)^i, lo·(1+s)^(i+1))``, s = 1 %."""

    def __init__(self) -> None:
        self._log_step = math.log1p(HIST_STEP)
        n = int(math.ceil(math.log(HIST_MAX_US / HIST_MIN_US) / self._log_step)) + 1
        self.counts = np.zeros(n, dtype=np.int64)
        self.n = 0
        self.max_us = 0.0
        self.sum_us = 0.0

    def add(self, us: float) -> None:
        """Count one latency [µs] (a non-finite or negative one counts as 0)."""
        if not (us >= 0.0 and us < math.inf):
            us = 0.0
        i = 0 if us <= HIST_MIN_US else int(math.log(us / HIST_MIN_US) / self._log_step)
        self.counts[min(i, self.counts.size - 1)] += 1
        self.n += 1
        self.sum_us += us
        if us > self.max_us:
            self.max_us = us

    def percentile(self, p: float) -> float:
        """The ``p``-th percentile [µs]: the upper edge of the bin holding it (nan if empty)."""
        if self.n == 0:
            return math.nan
        rank = max(1, int(math.ceil(p / 100.0 * self.n)))
        i = int(np.searchsorted(np.cumsum(self.counts), rank))
        upper = HIST_MIN_US * math.exp((i + 1) * self._log_step)
        return min(upper, self.max_us)

    def summary(self) -> dict[str, float]:
        """``p50``, ``p99``, ``p999``, ``max`` and ``mean`` [µs] (nan when empty)."""
        return {
            "p50": self.percentile(50),
            "p99": self.percentile(99),
            "p999": self.percentile(99.9),
            "max": self.max_us if self.n else math.nan,
            "mean": self.sum_us / self.n if self.n else math.nan,
        }


#: Marks kept by :class:`RateMeter`, one a second: 27 h, about 10 MB; a longer run's drift
#: compares the first 27 h only.
MAX_MARKS = 100_000


class RateMeter:
    """The achieved rate and its drift from tick start times [s] (bounded memory).

    The rate over the whole run is ``(K − 1) / (t_K − t_1)``; its drift compares the first
    and the last tenth of the run (each at least 1 s when the run is long enough): a
    scheduler without drift gives the same rate in both.
    """

    def __init__(self) -> None:
        self.first: float | None = None
        self.last = 0.0
        self.count = 0
        self._marks: list[tuple[float, int]] = []  # one per second: (time, count)

    def tick(self, t: float) -> None:
        """A tick started at ``t`` [s]."""
        if self.first is None:
            self.first = t
            self._marks.append((t, 0))
        elif t - self._marks[-1][0] >= 1.0 and len(self._marks) < MAX_MARKS:
            self._marks.append((t, self.count))
        self.last = t
        self.count += 1

    def rate(self) -> float:
        """Ticks per second over the run [Hz] (nan with fewer than two ticks)."""
        if self.count < 2 or self.first is None or self.last <= self.first:
            return math.nan
        return (self.count - 1) / (self.last - self.first)

    def drift(self) -> dict[str, float]:
        """Rates of the first and last tenth of the run [Hz] and their relative difference."""
        marks = self._marks
        if len(marks) < 3:
            return {"first_hz": math.nan, "last_hz": math.nan, "relative": math.nan}
        k = max(1, (len(marks) - 1) // 10)
        (t0, c0), (t1, c1) = marks[0], marks[k]
        (t2, c2), (t3, c3) = marks[-1 - k], marks[-1]
        first = (c1 - c0) / (t1 - t0)
        last = (c3 - c2) / (t3 - t2)
        return {"first_hz": first, "last_hz": last, "relative": (last - first) / first}


#: The interpreter's thread switch interval in the bridge's processes [s]: the log writer
#: thread gives the GIL back to the control loop within this (Python's default is 5 ms).
SWITCH_INTERVAL = 1e-4


#: Timer slack asked of Linux for this process [ns] (its default, 50 µs, makes every
#: sleep end up to 50 µs late).
TIMER_SLACK_NS = 1000


#: Priority asked with ``--realtime`` (SCHED_FIFO, 1 … 99).
REALTIME_PRIORITY = 50


def real_time_process(realtime: bool = False) -> str | None:
    """Tune the process for a control loop (best effort: nothing fails without it).

    The loop takes the GIL back from other threads (the log writer, the viewer) within
    :data:`SWITCH_INTERVAL`, and on Linux sleeps end within about a microsecond of their
    time (``prctl(PR_SET_TIMERSLACK)``), so :class:`Ticker` spins less. With ``realtime``
    the calling thread asks for ``SCHED_FIFO`` at :data:`REALTIME_PRIORITY` (needs root,
    ``CAP_SYS_NICE`` or an ``rtprio`` limit); call it after the helper threads started
    (Linux sets the policy of the calling thread only), and threads started later go back
    to the normal policy themselves (:func:`background_thread`).

    Returns:
        Why ``realtime`` could not be had, or ``None``.
    """
    import ctypes
    import ctypes.util
    import os
    import sys

    sys.setswitchinterval(SWITCH_INTERVAL)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            libc.prctl(29, TIMER_SLACK_NS, 0, 0, 0)  # PR_SET_TIMERSLACK
        except (OSError, AttributeError):
            pass
    if not realtime:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
    except (AttributeError, OSError) as exc:
        return f"SCHED_FIFO not granted ({exc}); running at normal priority"
    return None


class NoCyclicGC:
    """No cyclic garbage collection while a loop keeps its deadlines (a context manager).

    A full collection walks every object the process holds (the session's recordings,
    the page's buffers): tens of milliseconds, the length of a tick. On entry the garbage
    so far is collected and the surviving objects are moved out of the collector's sight
    (:func:`gc.freeze`); inside, the collector is off (reference counting still frees
    everything but reference cycles); on exit it is on again, as it was, and collects
    what the loop left. A 168 s block at 50 Hz leaves a few megabytes of cycles at most.
    """

    def __enter__(self) -> NoCyclicGC:
        import gc

        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        return self

    def __exit__(self, *exc: object) -> None:
        import gc

        gc.unfreeze()
        if self._was_enabled:
            gc.enable()
        gc.collect()


def background_thread() -> None:
    """Called first in a helper thread: normal policy, lowest priority (Linux, best effort).

    A thread inherits the policy of the thread that starts it; the log writer and the
    viewer must not compete with the control loop.
    """
    import os
    import threading

    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (AttributeError, OSError):
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except (AttributeError, OSError):
        pass


def peak_rss_mb() -> float:
    """This process's peak resident memory so far [MB] (``getrusage``; Linux: kB units)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class Ticker:
    """Deadlines ``t₀ + k·period`` on the monotonic clock, kept by sleeping then spinning.

    Args:
        rate_hz: Ticks per second [Hz].
        spin_s: How long before a deadline the sleep ends and the spin starts [s].
    """

    def __init__(self, rate_hz: float, spin_s: float = 2e-4):
        self.period = 1.0 / float(rate_hz)
        self.spin = float(spin_s)
        self.t0 = time.perf_counter()
        self.k = 0

    def start(self) -> float:
        """Set ``t₀`` to now; returns it [s]."""
        self.t0 = time.perf_counter()
        self.k = 0
        return self.t0

    def deadline(self, k: int) -> float:
        """Start time of tick ``k`` [s]."""
        return self.t0 + k * self.period

    def wait(self, until: float) -> float:
        """Sleep-then-spin until ``until`` [s, perf_counter]; returns the time reached."""
        now = time.perf_counter()
        if until - now > self.spin:
            time.sleep(until - now - self.spin)
        now = time.perf_counter()
        while now < until:
            now = time.perf_counter()
        return now
