"""Start-up cost of a single run, as a ratio to importing pinfollow's own dependencies.

    python scripts/bench_startup.py                  # this environment (warm runs)
    python scripts/bench_startup.py --fresh .        # a fresh venv: pip install ., then the
                                                     # very first run after the install
    python scripts/bench_startup.py --fresh dist/pinfollow-0.1.0-py3-none-any.whl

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
warm, first run ≤ 6×.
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

BASELINE = ["-c", "import pinocchio, numpy, yaml"]


def wall(cmd: list[str], cwd: Path, env: dict[str, str]) -> float:
    """Wall time of one process [s] (it must succeed)."""
    t = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def measure(python: Path, repeat: int, work: Path, first: bool) -> dict[str, float]:
    """Median wall times of each figure with the interpreter ``python``."""
    # PYTHONDONTWRITEBYTECODE (set on some build machines) would make every run of an
    # editable install compile pinfollow's sources again: a user's runs read the .pyc files
    dropped = ("PINFOLLOW_NO_JIT", "PYTHONDONTWRITEBYTECODE")
    env = {k: v for k, v in os.environ.items() if k not in dropped}
    scripts = python.parent
    pinfollow = str(scripts / "pinfollow")
    out = str(work / "run")
    run = [pinfollow, "run", "paper_3link", "--no-plot", "--out", out]
    figures: dict[str, list[float]] = {"baseline": [], "import": [], "run": []}
    got: dict[str, float] = {}
    if first:  # before anything else touches this environment
        got["first run"] = wall(run, work, env)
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
    got.update({k: statistics.median(v) for k, v in figures.items()})
    return got


def report(got: dict[str, float], what: str) -> str:
    """The figures as a table, each with its ratio to the baseline."""
    base = got["baseline"]
    lines = [what, "", "| figure | wall [s] | × baseline | target |", "|---|---:|---:|---:|"]
    targets = {"run": "≤ 4×", "first run": "≤ 6×"}
    for key in ("baseline", "import", "run", "first run", "run --jit", "run + plot"):
        if key in got:
            lines.append(
                f"| {key} | {got[key]:.2f} | {got[key] / base:.1f}× | {targets.get(key, '')} |"
            )
    return "\n".join(lines)


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeat", type=int, default=7, help="runs per figure (default 7)")
    parser.add_argument("--fresh", metavar="REQUIREMENT", help="install this in a fresh venv first")
    args = parser.parse_args()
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
            got = measure(python, args.repeat, work, first=True)
            what = f"fresh venv, pip install {args.fresh}; medians of {args.repeat}"
        else:
            python = Path(sys.executable)
            if shutil.which("pinfollow", path=str(python.parent)) is None:
                parser.error(f"no pinfollow command beside {python}")
            got = measure(python, args.repeat, work, first=False)
            what = f"{sys.prefix}; medians of {args.repeat}"
    print(report(got, what))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
