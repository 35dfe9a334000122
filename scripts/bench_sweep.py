"""Parallel speed-up of a sweep, beside what this machine gives two independent processes.

    python scripts/bench_sweep.py [--runs-per-axis 4] [--duration 240] [--repeat 2]
    python scripts/bench_sweep.py --repeat 3 --save docs/bench_sweep.json   # also save them
    python scripts/bench_sweep.py --from docs/bench_sweep.json [--blocks DIR]   # the docs' block

Runs the same sweep (a grid of leader × follower elbow weights on the 3-link arm, 16 runs
by default) with one and with two worker processes, through the Python API, and reports
the speed-up. Because a virtual machine's second core may be shared, it also measures, in
the same run, the speed-up of two copies of a plain CPU-bound loop started together: the
ceiling no process pool can pass here. The time per run is also given as a multiple of a
plain Python loop timed in the same run, to compare two versions of the code.

``--save`` writes every timing with the machine, its load average before and after, the
date and the versions (scripts/benchmachine.py); ``--from`` renders docs/performance.md's
block from them (scripts/docblocks.py checks the page).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import sys
import tempfile
import time
from pathlib import Path

from pinfollow.batch.sweep import run_sweep
from pinfollow.fast import kernels

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchmachine  # noqa: E402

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


def measure(runs_per_axis: int, duration: float, repeat: int) -> dict:
    """Every timing of the sweep on 1 and 2 workers, the ceiling and the unit [s]."""
    load_before = benchmachine.load()
    values = ",".join(str(w) for w in WEIGHTS[:runs_per_axis])
    grid = [f"leader.weights.elbow={values}", f"follower.weights.elbow={values}"]
    sweep_seconds(1, grid[:1], 1.0)  # compile/load the kernels once in this process
    serial, parallel, ceiling, unit = [], [], [], []
    for _ in range(repeat):
        unit.append(busy(UNIT))
        serial.append(sweep_seconds(1, grid, duration))
        parallel.append(sweep_seconds(2, grid, duration))
        ceiling.append(two_process_ceiling())
    return {
        "runs": runs_per_axis**2,
        "duration_s": duration,
        "repeat": repeat,
        "one_worker_s": serial,
        "two_workers_s": parallel,
        "two_process_speedup": ceiling,
        "unit_s": unit,
        "kernels": kernels.status(),
        "machine": benchmachine.machine(load_before),
    }


def figures(saved: dict) -> dict[str, float]:
    """The medians: 1 and 2 workers [s], the speed-ups, the time per run in units."""
    s = statistics.median(saved["one_worker_s"])
    p = statistics.median(saved["two_workers_s"])
    u = statistics.median(saved["unit_s"])
    return {
        "one": s,
        "two": p,
        "speedup": s / p,
        "ceiling": statistics.median(saved["two_process_speedup"]),
        "per_run_units": s / saved["runs"] / u,
    }


def report(saved: dict) -> str:
    """The figures as the script prints them."""
    f = figures(saved)
    return "\n".join(
        [
            f"sweep of {saved['runs']} runs of {saved['duration_s']:g} s (3-link arm), "
            f"median of {saved['repeat']}:",
            f"  1 worker  {f['one']:6.2f} s   {f['per_run_units']:.2f}x a loop of {UNIT:,} "
            "additions per run",
            f"  2 workers {f['two']:6.2f} s   speed-up {f['speedup']:.2f}x",
            f"  kernels: {saved['kernels']}",
            f"two independent CPU-bound processes on this machine: speed-up {f['ceiling']:.2f}x",
        ]
    )


def blocks(saved: dict) -> dict[str, str]:
    """docs/performance.md's sweep block, from a saved run (``--save``)."""
    f = figures(saved)
    text = (
        "```\n"
        + report(saved)
        + "\n```\n\n"
        + f"The sweep's speed-up on 2 workers is {f['speedup'] / f['ceiling']:.0%} of what two "
        "independent CPU-bound processes get on this machine in the same run (the ceiling no "
        "process pool can pass here). " + benchmachine.where(saved["machine"])
    )
    return {"sweep": text}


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
    benchmachine.add_saved_options(parser, "timings")
    args = parser.parse_args()
    if benchmachine.show_saved(args, parser, blocks, report):
        return 0
    saved = measure(args.runs_per_axis, args.duration, args.repeat)
    print(report(saved))
    benchmachine.save(args.save, saved)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
