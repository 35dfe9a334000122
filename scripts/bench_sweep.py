"""Parallel speed-up of a sweep, beside what this machine gives two independent processes.

    python scripts/bench_sweep.py [--runs-per-axis 4] [--duration 240] [--repeat 2]

Runs the same sweep (a grid of leader × follower elbow weights on the 3-link arm, 16 runs
by default) with one and with two worker processes, through the Python API, and reports
the speed-up. Because a virtual machine's second core may be shared, it also measures, in
the same run, the speed-up of two copies of a plain CPU-bound loop started together: the
ceiling no process pool can pass here. The time per run is also given as a multiple of a
plain Python loop timed in the same run, to compare two versions of the code.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import tempfile
import time
from pathlib import Path

from pinfollow.batch.sweep import run_sweep
from pinfollow.fast import kernels

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "paper_3link.yaml"
WEIGHTS = [0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2, 6.4]
#: The unit of the per-run figure: a plain Python loop of this many additions, timed in the
#: same run (so figures of two runs compare on a machine whose load changes).
UNIT = 10_000_000


def busy(n: int) -> float:
    """A CPU-bound loop; returns its own wall time [s]."""
    t = time.perf_counter()
    s = 0
    for i in range(n):
        s += i
    return time.perf_counter() - t


def two_process_ceiling(n: int = 20_000_000) -> float:
    """Speed-up of running two copies of :func:`busy` at once instead of one after the other."""
    one = busy(n)
    with mp.Pool(2) as pool:
        t = time.perf_counter()
        pool.map(busy, [n, n])
        both = time.perf_counter() - t
    return 2 * one / both


def sweep_seconds(jobs: int, grid: list[str], duration: float) -> float:
    """Wall time of the sweep with ``jobs`` workers (fresh output folder)."""
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        result = run_sweep(
            CONFIG,
            grid,
            jobs=jobs,
            out=out,
            fixed={"simulation.duration": duration},
            progress=False,
        )
        elapsed = time.perf_counter() - t
    assert not result.failed, result.failed
    return elapsed


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--runs-per-axis", type=int, default=4, help="grid size per key (default 4: 16 runs)"
    )
    parser.add_argument("--duration", type=float, default=240.0, help="simulated seconds per run")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    values = ",".join(str(w) for w in WEIGHTS[: args.runs_per_axis])
    grid = [f"leader.weights.elbow={values}", f"follower.weights.elbow={values}"]
    sweep_seconds(1, grid[:1], 1.0)  # compile/load the kernels once in this process
    serial, parallel, ceiling, unit = [], [], [], []
    for _ in range(args.repeat):
        unit.append(busy(UNIT))
        serial.append(sweep_seconds(1, grid, args.duration))
        parallel.append(sweep_seconds(2, grid, args.duration))
        ceiling.append(two_process_ceiling())
    n = args.runs_per_axis**2
    s, p, u = statistics.median(serial), statistics.median(parallel), statistics.median(unit)
    print(f"sweep of {n} runs of {args.duration:g} s (3-link arm), median of {args.repeat}:")
    print(f"  1 worker  {s:6.2f} s   {s / n / u:.2f}x a loop of {UNIT:,} additions per run")
    print(f"  2 workers {p:6.2f} s   speed-up {s / p:.2f}x")
    print(f"  kernels: {kernels.status()}")
    print(
        f"two independent CPU-bound processes on this machine: speed-up {statistics.median(ceiling):.2f}x"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
