"""Whether a process id names a live process: for sweeping what dead processes left behind."""

from __future__ import annotations

import os
from pathlib import Path


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this machine and is not a zombie.

    A process of another user counts as alive (it cannot be signalled, but it exists). A
    zombie (ended, not yet reaped by its parent — in a container whose first process
    reaps nothing it may stay so) counts as gone.
    """
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True  # no /proc: trust the signal test
    return stat.rpartition(")")[2].split()[:1] != ["Z"]
