"""What a benchmark ran on: the machine, its load, the date and the versions (shared by scripts/).

Every benchmark that saves its figures (``--save FILE``) records this beside them, and its
docs block says it (:func:`where`), so a reader can tell a figure of a busy machine from one
of an idle machine:

    before = load()                      # before the measurement
    ...                                  # the measurement
    saved["machine"] = machine(before)   # after it: load_after, the date, the versions

The versions are those of the environment measured: this interpreter's, or, with
``python=`` (a fresh venv's interpreter), that one's (this file run as a script in it
prints them as JSON).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), else what :mod:`platform` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def load() -> float:
    """The 1-minute load average (processes running or waiting for a core)."""
    return os.getloadavg()[0]


def versions() -> dict[str, str]:
    """Python's, NumPy's, Pinocchio's and pinfollow's versions in this interpreter."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for key, dist in (("numpy", "numpy"), ("pinocchio", "pin"), ("pinfollow", "pinfollow")):
        try:
            out[key] = version(dist)
        except PackageNotFoundError:
            out[key] = "not installed"
    return out


def machine(load_before: float, python: Path | None = None) -> dict[str, object]:
    """The machine, its load before (given) and now, the date [UTC] and the versions.

    Args:
        load_before: :func:`load` taken before the measurement.
        python: The interpreter of the environment measured (default: this one).
    """
    if python is None:
        found = versions()
    else:
        out = subprocess.run([str(python), __file__], check=True, capture_output=True, text=True)
        found = json.loads(out.stdout)
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "load_before": round(load_before, 2),
        "load_after": round(load(), 2),
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
        "time_utc": time.strftime("%H:%M", time.gmtime()),
        **found,
    }


def where(m: dict, timed: bool = True) -> str:
    """What the figures were measured on, under which load, when (and, for timings, whether
    the load exceeded the cores)."""
    return (
        f"Measured on {m['date']} on {m['cpu']} ({m['cores']} cores), load average "
        f"{m['load_before']:.1f} before and {m['load_after']:.1f} after; Python {m['python']}, "
        f"NumPy {m['numpy']}, Pinocchio {m['pinocchio']}, pinfollow {m['pinfollow']}."
        + (
            " The load exceeded the cores: the processes timed here waited for a core part of"
            " the time, so the figures measure the load as well as the code."
            if timed and busy(m)
            else ""
        )
    )


def busy(m: dict) -> bool:
    """Whether the load average exceeded the number of cores, before or after."""
    return max(m["load_before"], m["load_after"]) > m["cores"]


def add_saved_options(parser: argparse.ArgumentParser, what: str = "figures") -> None:
    """``--save FILE``, ``--from FILE`` and ``--blocks DIR``: a benchmark's saved figures."""
    parser.add_argument("--save", metavar="FILE", help=f"save the {what} (and the machine) as JSON")
    parser.add_argument("--from", dest="saved", metavar="FILE", help=f"report saved {what}")
    parser.add_argument("--blocks", metavar="DIR", help="with --from: the docs' blocks as JSON")


def show_saved(
    args: argparse.Namespace,
    parser: argparse.ArgumentParser,
    blocks: Callable[[dict], dict[str, str]],
    report: Callable[[dict], str],
) -> bool:
    """With ``--from``: print the saved figures' report, or with ``--blocks`` the docs' blocks
    as JSON (scripts/docblocks.py); returns whether it did (nothing is measured then)."""
    if args.saved:
        saved = json.loads(Path(args.saved).read_text())
        print(json.dumps(blocks(saved), ensure_ascii=False) if args.blocks else report(saved))
        return True
    if args.blocks:
        parser.error("--blocks renders saved figures: give --from FILE")
    return False


def save(path: str | None, saved: dict) -> None:
    """Write the measured figures to ``path`` (``--save``) as JSON, when given."""
    if path:
        Path(path).write_text(json.dumps(saved, indent=2, ensure_ascii=False) + "\n")


if __name__ == "__main__":
    json.dump(versions(), sys.stdout)
    print()
