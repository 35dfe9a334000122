"""Build the wheel, install it in a fresh environment and use it from an unrelated folder.

    python scripts/check_wheel.py            # what .ci/run does
    python scripts/check_wheel.py --keep     # keep the temporary folder (printed)

1. ``pip wheel --no-deps .``; the wheel must hold every module of the source tree and every
   file of the data packages (``configs/``, ``urdf/``: what the bundled configs read);
2. a fresh venv, ``pip install WHEEL`` (the default install: neither numba nor yourdfpy
   may come with it), its size by distribution printed;
3. from a folder outside the checkout: ``pinfollow configs``, ``pinfollow check NAME`` for
   every bundled config (exit 2 naming the extra for those whose model needs one, such
   as the MyoSuite configs), ``pinfollow run`` (the default, with its plot) and
   ``pinfollow run recorded_3link`` (a config that reads a data file);
4. ``pip install "WHEEL[viz]"``, then the README's getting-started commands, word for word.

Exits non-zero at the first failure, saying which.
"""

from __future__ import annotations

import argparse
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = {"configs": "pinfollow/configs", "urdf": "pinfollow/urdf"}  # repository folder → wheel
#: Packages only an extra may bring ([fast], [crosscheck], [viz], [biomech], [opensim]).
EXTRAS_ONLY = (
    "numba", "llvmlite", "yourdfpy", "trimesh", "scipy", "meshcat", "mujoco", "myo_sim", "opensim",
)  # fmt: skip
#: Bundled configs whose model needs an extra: without it, ``check`` exits 2 naming it.
NEEDS_EXTRA = {
    "myo_prosthetic_elbow": "pinfollow[biomech]",
    "myo_supernumerary_arm": "pinfollow[biomech]",
}


def step(title: str) -> None:
    """Print a step's title."""
    print(f"\n== {title}", flush=True)


def run(cmd: list[str] | str, cwd: Path, shell: bool = False) -> str:
    """Run a command (its output shown); stop the script if it fails."""
    shown = cmd if isinstance(cmd, str) else shlex.join(cmd)
    print(f"$ {shown}", flush=True)
    res = subprocess.run(cmd, cwd=cwd, shell=shell, capture_output=True, text=True)
    print(res.stdout, end="")
    if res.returncode != 0:
        print(res.stderr, end="", file=sys.stderr)
        raise SystemExit(f"FAILED ({res.returncode}): {shown}")
    return res.stdout


def refused(pinfollow: str, name: str, extra: str, cwd: Path) -> None:
    """``pinfollow check NAME`` without the extra its model needs: exit 2 naming the extra."""
    print(f"$ {pinfollow} check {name}  (expects exit 2 naming {extra})", flush=True)
    res = subprocess.run([pinfollow, "check", name], cwd=cwd, capture_output=True, text=True)
    print(res.stderr, end="")
    if res.returncode != 2 or extra not in res.stderr or "Traceback" in res.stderr:
        raise SystemExit(f"FAILED: check {name} without {extra}: exit {res.returncode}")


def expected_files() -> set[str]:
    """Paths the wheel must hold: the package's modules and the data packages' files."""
    tracked = subprocess.run(
        ["git", "ls-files", "pinfollow", *DATA], cwd=ROOT, capture_output=True, text=True
    )
    if tracked.returncode == 0 and tracked.stdout.strip():
        files = tracked.stdout.split()
    else:  # not a git checkout: every file of the folders
        files = [
            str(p.relative_to(ROOT))
            for folder in ("pinfollow", *DATA)
            for p in (ROOT / folder).rglob("*")
            if p.is_file() and "__pycache__" not in p.parts
        ]
    out = set()
    for name in files:
        top, _, rest = name.partition("/")
        out.add(f"{DATA[top]}/{rest}" if top in DATA else name)
    return out


def check_contents(wheel: Path) -> None:
    """Every expected file is in the wheel."""
    with zipfile.ZipFile(wheel) as zf:
        held = set(zf.namelist())
    missing = sorted(expected_files() - held)
    if missing:
        raise SystemExit(f"FAILED: the wheel lacks {', '.join(missing)}")
    print(f"{wheel.name}: holds all {len(expected_files())} files of the package and its data")


def getting_started() -> list[str]:
    """The README's commands after "Then, from any folder", without their comments."""
    text = (ROOT / "README.md").read_text()
    block = re.findall(r"```bash\n(.*?)```", text[text.index("Then, from any folder") :], re.S)[0]
    return [line.split("  #", 1)[0].strip() for line in block.splitlines() if line.strip()]


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="pinfollow-wheel-"))
    try:
        step("build the wheel")
        dist = tmp / "dist"
        run(
            [
                sys.executable,
                "-m",
                "pip",
                "wheel",
                "--no-deps",
                "--quiet",
                str(ROOT),
                "-w",
                str(dist),
            ],
            tmp,
        )
        wheel = next(dist.glob("pinfollow-*.whl"))
        check_contents(wheel)

        step("install it in a fresh environment (the default install)")
        venv = tmp / "venv"
        run([sys.executable, "-m", "venv", str(venv)], tmp)
        bin_dir = venv / "bin"
        python = str(bin_dir / "python")
        run([python, "-m", "pip", "install", "--quiet", str(wheel)], tmp)
        probe = "import importlib.util as u; print([m for m in EXTRAS_ONLY if u.find_spec(m)])"
        lean = run([python, "-c", f"EXTRAS_ONLY = {EXTRAS_ONLY!r}; {probe}"], tmp)
        if lean.strip() != "[]":
            raise SystemExit(f"FAILED: the default install pulled {lean.strip()}")
        run([python, str(ROOT / "scripts" / "install_size.py")], tmp)

        step("use it from an unrelated folder")
        work = tmp / "work"
        work.mkdir()
        pinfollow = str(bin_dir / "pinfollow")
        listing = run([pinfollow, "configs"], work)
        names = [line.split()[0] for line in listing.splitlines()[:-1]]
        if len(names) < 10:
            raise SystemExit(f"FAILED: pinfollow configs lists {names}")
        for name in names:
            if name in NEEDS_EXTRA:
                refused(pinfollow, name, NEEDS_EXTRA[name], work)
            else:
                run([pinfollow, "check", name], work)
        run([pinfollow, "run"], work)
        run([pinfollow, "run", "recorded_3link", "--no-plot"], work)
        for name in ("human_prosthetic_elbow", "recorded_3link"):
            if not (work / "runs" / name / "metrics.json").is_file():
                raise SystemExit(f"FAILED: no runs/{name}/metrics.json")

        step("the README's getting-started commands, word for word (with the viz extra)")
        run([python, "-m", "pip", "install", "--quiet", f"{wheel}[viz]"], tmp)
        readme = tmp / "readme"
        readme.mkdir()
        for line in getting_started():
            run(f"PATH={shlex.quote(str(bin_dir))}:$PATH {line}", readme, shell=True)
        print("\nthe wheel works from an unrelated folder")
        return 0
    finally:
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
