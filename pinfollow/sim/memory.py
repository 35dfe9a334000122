"""The memory a run's record needs, checked against what the process may still allocate.

:func:`pinfollow.simulate` keeps every step in memory (one row of ``t``, ``q``, ``q̇``, the
frame's position and velocity, ``v_F``, ``x_d``, the guard's record and the sensor's
reading: :func:`row_floats` numbers of 8 bytes), and writing ``trajectory.csv`` makes one
more table of the same size. A run whose record does not fit would stop deep inside NumPy
with a ``MemoryError``; :func:`check_record_memory` refuses it up front instead, naming
the steps, the bytes a step needs and what is available.

What is available is the smallest of: the system's ``MemAvailable`` (``/proc/meminfo``),
the room left under the process's cgroup limit (``memory.max``), and the room left under
its address-space and data limits (``ulimit -v``, ``ulimit -d``). Where none can be read
(a system without ``/proc``) only :data:`pinfollow.config.MAX_STEPS` bounds a run.
"""

from __future__ import annotations

import resource
from pathlib import Path

#: Copies of the record alive at once: the record, and the table ``write_csv`` builds.
RECORD_COPIES = 2
#: Bytes of one recorded number.
FLOAT_BYTES = 8


def row_floats(nq: int, nv: int, m: int, n_diagnostics: int, sensor: bool) -> int:
    """Numbers recorded per step: t, q, q̇, position (3), velocity (3), v_F, x_d, record, sensor."""
    return 1 + nq + nv + 3 + 3 + m + m + n_diagnostics + (m if sensor else 0)


def record_bytes(n_rows: int, floats_per_row: int) -> int:
    """Bytes a run of ``n_rows`` recorded steps needs at its peak [bytes]."""
    return RECORD_COPIES * FLOAT_BYTES * n_rows * floats_per_row


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_room() -> int | None:
    """Bytes left under this process's cgroup (v2) memory limit, or ``None``."""
    try:
        with open("/proc/self/cgroup", encoding="ascii") as fh:
            lines = fh.read().splitlines()
    except OSError:
        return None
    for line in lines:
        if line.startswith("0::"):
            folder = Path("/sys/fs/cgroup") / line[3:].lstrip("/")
            try:
                limit = (folder / "memory.max").read_text().strip()
                used = int((folder / "memory.current").read_text().strip())
            except (OSError, ValueError):
                return None
            if limit == "max":
                return None
            try:
                return max(int(limit) - used, 0)
            except ValueError:
                return None
    return None


def _status_bytes(field: str) -> int | None:
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _rlimit_room(limit: int, field: str) -> int | None:
    soft, _ = resource.getrlimit(limit)
    if soft == resource.RLIM_INFINITY or soft < 0:
        return None
    used = _status_bytes(field)
    return max(soft - used, 0) if used is not None else None


def available_memory() -> int | None:
    """Bytes this process can still allocate (the module docstring), or ``None`` when unknown."""
    rooms = [
        _meminfo_available(),
        _cgroup_room(),
        _rlimit_room(resource.RLIMIT_AS, "VmSize"),
        _rlimit_room(resource.RLIMIT_DATA, "VmData"),
    ]
    known = [r for r in rooms if r is not None]
    return min(known) if known else None


def memory_problem(n_rows: int, floats_per_row: int) -> str | None:
    """Why a record of ``n_rows`` rows does not fit in memory, or ``None`` when it does."""
    need = record_bytes(n_rows, floats_per_row)
    room = available_memory()
    if room is None or need <= room:
        return None
    return (
        f"a run of {n_rows} recorded steps needs about {_size(need)} of memory "
        f"({RECORD_COPIES} x {floats_per_row} numbers of {FLOAT_BYTES} bytes a step), and "
        f"{_size(room)} are available; shorten simulation.duration or make simulation.dt larger"
    )


def _size(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.3g} {unit}" if unit != "bytes" else f"{int(n)} bytes"
        n /= 1000
    return f"{n:.3g} TB"  # pragma: no cover
