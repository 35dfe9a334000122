"""Start-up cost of a single run, as a ratio to importing pinfollow's own dependencies.

    python scripts/bench_startup.py                  # this environment (warm runs)
    python scripts/bench_startup.py --fresh .        # a fresh venv: pip install ., then the
                                                     # very first run after the install
    python scripts/bench_startup.py --fresh dist/pinfollow-0.1.0-py3-none-any.whl \
        --save docs/bench_startup.json                # also save the figures (and the machine)
    python scripts/bench_startup.py --from docs/bench_startup.json [--blocks DIR]

The baseline is ``python -c "import pinocchio, numpy, yaml"`` in the same environment,
measured in the same run, interleaved with the runs (so a machine's changing load hits
both alike). Every figure is the wall time of a new process:

  baseline     python -c "import pinocchio, numpy, yaml"
  import       python -c "import pinfollow"
  run          pinfollow run paper_3link --no-plot  (configs/paper_3link.yaml, 8001 steps)
  run --jit    the same with the compiled kernels (numba's cache warm; only with numba)
  run + plot   the same writing trajectory.png (matplotlib)
  first run    (--fresh) the very first ``pinfollow run paper_3link --no-plot`` after the
               install, before anything else ran in that environment

Medians over ``--repeat`` runs. The targets (docs/performance.md): run ≤ 4× the baseline
warm, first run ≤ 6×. ``--save`` writes the figures with the machine, its load average
before and after, the date and the measured environment's versions
(scripts/benchmachine.py); ``--from`` renders docs/performance.md's table from them, with
each target's verdict computed from the figures (scripts/docblocks.py checks the page).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchmachine  # noqa: E402

BASELINE = ["-c", "import pinocchio, numpy, yaml"]


def wall(cmd: list[str], cwd: Path, env: dict[str, str]) -> float:
    """Wall time of one process [s] (it must succeed)."""
    t = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def measure(python: Path, repeat: int, work: Path, first: bool) -> dict[str, list[float]]:
    """Wall times [s] of each figure's runs with the interpreter ``python``."""
    # PYTHONDONTWRITEBYTECODE (set on some build machines) would make every run of an
    # editable install compile pinfollow's sources again: a user's runs read the .pyc files
    dropped = ("PINFOLLOW_NO_JIT", "PYTHONDONTWRITEBYTECODE")
    env = {k: v for k, v in os.environ.items() if k not in dropped}
    scripts = python.parent
    pinfollow = str(scripts / "pinfollow")
    out = str(work / "run")
    run = [pinfollow, "run", "paper_3link", "--no-plot", "--out", out]
    figures: dict[str, list[float]] = {"baseline": [], "import": [], "run": []}
    got: dict[str, list[float]] = {}
    if first:  # before anything else touches this environment
        got["first run"] = [wall(run, work, env)]
    has_numba = (
        subprocess.run(
            [str(python), "-c", "import importlib.util as u; exit(u.find_spec('numba') is None)"],
            env=env,
        ).returncode
        == 0
    )
    if has_numba:
        figures["run --jit"] = []
        wall([*run, "--jit"], work, env)  # fill numba's cache once
    figures["run + plot"] = []
    wall([pinfollow, "run", "paper_3link", "--out", out], work, env)  # matplotlib's font cache
    for _ in range(repeat):
        figures["baseline"].append(wall([str(python), *BASELINE], work, env))
        figures["import"].append(wall([str(python), "-c", "import pinfollow"], work, env))
        figures["run"].append(wall(run, work, env))
        if has_numba:
            figures["run --jit"].append(wall([*run, "--jit"], work, env))
        figures["run + plot"].append(
            wall([pinfollow, "run", "paper_3link", "--out", out], work, env)
        )
    got.update(figures)
    return got


#: The targets: figure → largest ratio to the baseline.
TARGETS = {"run": 4.0, "first run": 6.0}
#: The figures in the order of the table, with what each runs.
FIGURES = {
    "baseline": '`python -c "import pinocchio, numpy, yaml"`',
    "import": '`python -c "import pinfollow"`',
    "run": "`pinfollow run paper_3link --no-plot`",
    "first run": "the first `pinfollow run paper_3link --no-plot` after the install",
    "run --jit": "`pinfollow run paper_3link --no-plot --jit`",
    "run + plot": "`pinfollow run paper_3link` (with trajectory.png)",
}


def medians(saved: dict) -> dict[str, float]:
    """The median wall time [s] of each figure."""
    return {k: statistics.median(v) for k, v in saved["runs_s"].items()}


def verdicts(saved: dict) -> dict[str, bool]:
    """Whether each target is met (its ratio to the baseline within it): of a fresh install only."""
    if not saved["fresh"]:
        return {}
    med = medians(saved)
    return {k: med[k] / med["baseline"] <= t for k, t in TARGETS.items() if k in med}


def report(saved: dict) -> str:
    """The figures as a table, each with its ratio to the baseline."""
    med = medians(saved)
    base = med["baseline"]
    lines = [
        f"{saved['environment']}; medians of {saved['repeat']}",
        "",
        "| figure | wall [s] | × baseline | target |",
        "|---|---:|---:|---:|",
    ]
    for key in FIGURES:
        if key in med:
            target = f"≤ {TARGETS[key]:g}×" if key in TARGETS and saved["fresh"] else ""
            lines.append(f"| {key} | {med[key]:.2f} | {med[key] / base:.1f}× | {target} |")
    return "\n".join(lines)


def blocks(saved: dict) -> dict[str, str]:
    """docs/performance.md's start-up table and verdicts, from a saved run (``--save``)."""
    med = medians(saved)
    base = med["baseline"]
    met = verdicts(saved)
    lines = ["| figure | wall [s] | × baseline |", "|---|---:|---:|"]
    if met:
        lines = [lines[0] + " target |", lines[1] + "---|"]
    for key, what in FIGURES.items():
        if key not in med:
            continue
        ratio = med[key] / base
        row = f"| {what} | {med[key]:.2f} | {ratio:.2f}× |"
        if key in met:
            verdict = "met" if met[key] else "**not met**"
            row = f"| {what} | {med[key]:.2f} | **{ratio:.2f}×** | ≤ {TARGETS[key]:g}×: {verdict} |"
        elif met:
            row += "  |"
        lines.append(row)
    if not met:
        summary = "The start-up targets are those of a fresh install (`--fresh`, above)."
    elif all(met.values()):
        summary = "Both targets are met." if len(met) == 2 else "The target is met."
    else:
        missed = [k for k, ok in met.items() if not ok]
        summary = (
            "Not met: "
            + ", ".join(
                f"{FIGURES[k]} takes {med[k] / base:.2f}× the baseline (target ≤ {TARGETS[k]:g}×)"
                for k in missed
            )
            + "."
        )
    notes = [summary]
    if "run --jit" in med:
        faster = med["run --jit"] < med["run"]
        notes.append(
            "With the compiled kernels (`--jit`) this run is "
            + ("faster" if faster else "slower")
            + f" ({med['run --jit'] / base:.2f}× against {med['run'] / base:.2f}×): numba's import "
            "and the load of its cache cost "
            + ("less" if faster else "more")
            + " than the kernels save on 8001 steps."
        )
    firsts = " (the first run after the install: once)" if "first run" in med else ""
    head = (
        f"{saved['environment']}: medians of {saved['repeat']} runs of each figure, "
        f"interleaved with the baseline{firsts}."
    )
    text = "\n".join(
        [head, "", *lines, "", " ".join(notes), "", benchmachine.where(saved["machine"])]
    )
    return {"startup" if saved["fresh"] else "startup_dev": text}


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeat", type=int, default=7, help="runs per figure (default 7)")
    parser.add_argument("--fresh", metavar="REQUIREMENT", help="install this in a fresh venv first")
    benchmachine.add_saved_options(parser, "figures")
    args = parser.parse_args()
    if benchmachine.show_saved(args, parser, blocks, report):
        return 0
    load_before = benchmachine.load()
    with tempfile.TemporaryDirectory(prefix="pinfollow-startup-") as tmp:
        work = Path(tmp) / "work"
        work.mkdir()
        if args.fresh:
            venv = Path(tmp) / "venv"
            subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
            python = venv / "bin" / "python"
            requirement = args.fresh
            if Path(requirement).exists():
                requirement = str(Path(requirement).resolve())
            subprocess.run(
                [str(python), "-m", "pip", "install", "--quiet", requirement], check=True
            )
            load_before = benchmachine.load()  # the install's own load aside
            runs = measure(python, args.repeat, work, first=True)
            what = f"A fresh venv with `pip install {Path(args.fresh).name}` (the default install)"
        else:
            python = Path(sys.executable)
            if shutil.which("pinfollow", path=str(python.parent)) is None:
                parser.error(f"no pinfollow command beside {python}")
            runs = measure(python, args.repeat, work, first=False)
            what = "The development environment (an editable install with its extras)"
        saved = {
            "environment": what,
            "fresh": bool(args.fresh),
            "repeat": args.repeat,
            "runs_s": runs,
            "machine": benchmachine.machine(load_before, python),
        }
    print(report(saved))
    benchmachine.save(args.save, saved)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
