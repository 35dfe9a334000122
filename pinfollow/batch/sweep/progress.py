"""A one-line progress bar of a sweep's runs."""

from __future__ import annotations

import sys
import time
from typing import Any


class Progress:
    """A one-line progress bar on a stream (stderr): ``[####....] 6/16 runs, 2 skipped``."""

    def __init__(self, total: int, stream: Any = None, width: int = 30, label: str = "runs"):
        self.total, self.width, self.label = total, width, label
        self.stream = sys.stderr if stream is None else stream
        self.done = self.skipped = self.failed = 0
        self.start = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1.0

    def update(self, skipped: bool = False, failed: bool = False) -> None:
        """Count one finished (or skipped, or failed) run and redraw."""
        self.done += 1
        self.skipped += skipped
        self.failed += failed
        now = time.perf_counter()
        if self._tty or self.done == self.total or now - self._last > 5.0:
            self._last = now
            self.draw()

    def draw(self) -> None:
        """Write the bar (a carriage return on a terminal, a line otherwise)."""
        n = self.total or 1
        filled = int(self.width * self.done / n)
        bar = "#" * filled + "." * (self.width - filled)
        extra = f", {self.skipped} skipped" if self.skipped else ""
        extra += f", {self.failed} failed" if self.failed else ""
        text = (
            f"[{bar}] {self.done}/{self.total} {self.label}{extra}, "
            f"{time.perf_counter() - self.start:.1f} s"
        )
        end = "" if self._tty and self.done < self.total else "\n"
        self.stream.write(("\r" if self._tty else "") + text + end)
        self.stream.flush()
