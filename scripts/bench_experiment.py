"""Wall time of `pinfollow experiment` with 2 jobs and with 1, beside what 2 processes can give.

    python scripts/bench_experiment.py [--participants 10] [--seed 0] [--repeat 1]
    python scripts/bench_experiment.py --save docs/bench_experiment.json     # also save them
    python scripts/bench_experiment.py --from docs/bench_experiment.json [--blocks DIR]

Runs the command a user runs, as a new process each time::

    pinfollow experiment configs/experiment_3link.yaml --participants 10 --seed 0 --jobs J --out DIR

with ``--jobs 2`` and ``--jobs 1`` (alternated, ``--repeat`` times each; fresh output
folders), and counts the runs it wrote (``DIR/runs/``). Because a virtual machine's second
core may be shared, it also measures, in the same run, the speed-up of two copies of a plain
CPU-bound loop started together (scripts/bench_sweep.py's ceiling). ``--save`` writes every
timing with the machine, its load average before and after, the date and the versions
(scripts/benchmachine.py); ``--from`` renders docs/performance.md's block from them
(scripts/docblocks.py checks the page).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchmachine  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CONFIG = "configs/experiment_3link.yaml"


def command(participants: int, seed: int, jobs: int, out: str) -> list[str]:
    """The command line timed (as documented, with ``python -m pinfollow``)."""
    return [
        "experiment", CONFIG, "--participants", str(participants), "--seed", str(seed),
        "--jobs", str(jobs), "--out", out, "--no-progress",
    ]  # fmt: skip


def experiment_seconds(participants: int, seed: int, jobs: int) -> tuple[float, int]:
    """Wall time [s] of one experiment (a new process) and the number of runs it wrote."""
    with tempfile.TemporaryDirectory(prefix="pinfollow-experiment-") as tmp:
        out = str(Path(tmp) / "out")
        argv = [sys.executable, "-m", "pinfollow", *command(participants, seed, jobs, out)]
        t = time.perf_counter()
        subprocess.run(argv, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        elapsed = time.perf_counter() - t
        runs = sum(1 for p in (Path(out) / "runs").iterdir() if p.is_dir())
    return elapsed, runs


def measure(participants: int, seed: int, repeat: int) -> dict:
    """Every timing with 2 jobs and with 1, and the two-process ceiling."""
    from bench_sweep import two_process_ceiling

    load_before = benchmachine.load()
    two, one, ceiling, runs = [], [], [], 0
    for _ in range(repeat):
        t, runs = experiment_seconds(participants, seed, 2)
        two.append(t)
        t, runs = experiment_seconds(participants, seed, 1)
        one.append(t)
        ceiling.append(two_process_ceiling())
    return {
        "participants": participants,
        "seed": seed,
        "repeat": repeat,
        "runs": runs,
        "two_jobs_s": two,
        "one_job_s": one,
        "two_process_speedup": ceiling,
        "machine": benchmachine.machine(load_before),
    }


def figures(saved: dict) -> dict[str, float]:
    """The medians: 2 jobs and 1 [s], the speed-up and the ceiling."""
    two = statistics.median(saved["two_jobs_s"])
    one = statistics.median(saved["one_job_s"])
    return {
        "two": two,
        "one": one,
        "speedup": one / two,
        "ceiling": statistics.median(saved["two_process_speedup"]),
    }


def report(saved: dict) -> str:
    """The figures as lines of text."""
    f = figures(saved)
    shown = " ".join(command(saved["participants"], saved["seed"], 2, "DIR")[:-1])
    return "\n".join(
        [
            f"pinfollow {shown}: {saved['runs']} runs, median of {saved['repeat']}",
            f"  --jobs 2  {f['two']:6.1f} s wall",
            f"  --jobs 1  {f['one']:6.1f} s wall   (2 jobs: speed-up {f['speedup']:.2f}x)",
            f"two independent CPU-bound processes on this machine: speed-up {f['ceiling']:.2f}x",
        ]
    )


def blocks(saved: dict) -> dict[str, str]:
    """docs/performance.md's experiment block, from a saved run (``--save``)."""
    f = figures(saved)
    note = ""
    if f["speedup"] > 2:
        note = (
            f"A speed-up of {f['speedup']:.2f}× with 2 jobs is more than 2 processes can give: "
            "the machine's load changed between the two timings, so their ratio measures the "
            "load as well as the pool. "
        )
    text = "```\n" + report(saved) + "\n```\n\n" + note + benchmachine.where(saved["machine"])
    return {"experiment": text}


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--participants", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=1, help="timings of each (default 1)")
    benchmachine.add_saved_options(parser, "timings")
    args = parser.parse_args()
    if benchmachine.show_saved(args, parser, blocks, report):
        return 0
    saved = measure(args.participants, args.seed, args.repeat)
    print(report(saved))
    benchmachine.save(args.save, saved)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
