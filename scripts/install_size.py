"""Size of an installation of pinfollow, by distribution.

    python scripts/install_size.py                      # this environment
    python scripts/install_size.py --fresh .            # a fresh venv with `pip install .`
    python scripts/install_size.py --fresh ".[fast]"    # ... or any pip requirement
    python scripts/install_size.py --fresh dist/pinfollow-0.1.0-py3-none-any.whl \
        --save docs/install_size.json                   # also save the sizes (and the machine)
    python scripts/install_size.py --from docs/install_size.json [--blocks DIR]

Each distribution's size is the sum of the files its RECORD lists (what pip installed for
it, with the byte-code pip compiled), so the figures add up to the site-packages folder.
With ``--fresh`` the script makes a virtual environment in a temporary folder, installs
the requirement with pip (from the folder the script is started in), measures it, prints
the venv's whole size (``du``: the interpreter links, pip and setuptools included) and
removes it. ``--save`` writes the sizes with the machine, the date and the measured
environment's versions (scripts/benchmachine.py); ``--from`` renders docs/performance.md's
table from them, with the verdict against the 1.0 GB target computed from the sizes
(scripts/docblocks.py checks the page).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchmachine  # noqa: E402

#: What the default install may weigh, besides the venv's own pip and setuptools [bytes].
TARGET = 1.0e9
#: What every venv holds, whatever is installed in it.
VENV_OWN = ("pip", "setuptools", "wheel")
#: The distributions of Pinocchio and its C++ stack (besides every ``cmeel-*``).
PINOCCHIO = ("pin", "libpinocchio", "coal", "libcoal", "eigenpy", "jrl-cmakemodules", "cmeel")
#: matplotlib's own dependencies.
MATPLOTLIB = (
    "matplotlib", "fonttools", "pillow", "kiwisolver", "contourpy", "pyparsing",
    "python-dateutil", "cycler", "packaging", "six",
)  # fmt: skip

# what each distribution is there for (the rest: dependencies of these)
ROLE = {
    "pin": "Pinocchio (required)",
    "example-robot-data": "the default config's 3-D human, the UR5, the Z1 (required)",
    "numpy": "required",
    "pyyaml": "required",
    "matplotlib": "trajectory.png (required)",
    "numba": "compiled kernels ([fast] extra)",
    "llvmlite": "numba's compiler ([fast] extra)",
    "yourdfpy": "FK cross-check of the tests ([crosscheck] extra)",
    "meshcat": "the viewer ([viz] extra)",
    "pinfollow": "this package, its configs and models",
    "cmeel-boost": "Pinocchio's C++ dependencies (boost)",
    "cmeel-assimp": "Pinocchio's mesh loader",
    "eigenpy": "Pinocchio's NumPy bindings",
    "libpinocchio": "Pinocchio's C++ library",
    "coal": "Pinocchio's collision library",
    "libcoal": "Pinocchio's collision library",
    "jrl-cmakemodules": "a dependency of pin",
    "fonttools": "matplotlib",
    "pillow": "matplotlib",
    "kiwisolver": "matplotlib",
    "contourpy": "matplotlib",
    "pip": "in every venv",
    "setuptools": "in every venv",
}


def role_of(name: str) -> str:
    """What a distribution is there for: its own role, else its part's."""
    if name in ROLE:
        return ROLE[name]
    if name.startswith("cmeel"):
        return "Pinocchio's C++ dependencies"
    return "matplotlib" if name in MATPLOTLIB else ""


def group_of(name: str) -> str:
    """The part of the install a distribution belongs to."""
    if name in PINOCCHIO or name.startswith("cmeel"):
        return "Pinocchio with its C++ stack"
    if name in MATPLOTLIB:
        return "matplotlib with its dependencies"
    if name in VENV_OWN:
        return "the venv's own pip and setuptools"
    return name


def measure(site: Path) -> dict[str, int]:
    """Bytes installed per distribution in the site-packages folder ``site``."""
    from importlib.metadata import distributions

    sizes: dict[str, int] = {}
    for dist in distributions(path=[str(site)]):
        total = 0
        for f in dist.files or []:
            p = Path(str(dist.locate_file(f)))
            if p.is_file() and not p.is_symlink():
                total += p.stat().st_size
        name = dist.metadata["Name"].lower().replace("_", "-")
        sizes[name] = sizes.get(name, 0) + total
    return sizes


def tree_size(path: Path) -> int:
    """Bytes of every regular file under ``path`` (what ``du --apparent-size`` counts)."""
    total = 0
    for root, _dirs, files in os.walk(path):
        for name in files:
            p = Path(root) / name
            if not p.is_symlink():
                total += p.stat().st_size
    return total


def site_packages() -> Path:
    """This interpreter's site-packages folder."""
    import sysconfig

    return Path(sysconfig.get_paths()["purelib"])


def report(sizes: dict[str, int], site_total: int, venv_total: int | None, what: str) -> str:
    """The table of sizes, largest first, in MB (10⁶ bytes)."""
    mb = 1e6
    lines = [f"{what}", "", "| distribution | MB | what for |", "|---|---:|---|"]
    for name, size in sorted(sizes.items(), key=lambda kv: -kv[1]):
        if size >= 0.5 * mb:
            lines.append(f"| {name} | {size / mb:.0f} | {role_of(name)} |")
    small = [s for s in sizes.values() if s < 0.5 * mb]
    lines.append(f"| {len(small)} others under 0.5 MB each | {sum(small) / mb:.1f} | |")
    lines.append(f"| **site-packages** | **{site_total / mb:.0f}** | |")
    if venv_total is not None:
        lines.append(f"| **whole venv** | **{venv_total / mb:.0f}** | interpreter links, pip |")
    return "\n".join(lines)


def fresh(requirement: str) -> dict:
    """Install ``requirement`` in a fresh venv and measure it (then remove the venv)."""
    with tempfile.TemporaryDirectory(prefix="pinfollow-size-") as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        py = venv / "bin" / "python"
        subprocess.run(
            [str(py), "-m", "pip", "install", "--quiet", requirement],
            check=True,
        )
        out = subprocess.run(
            [str(py), __file__, "--json"], check=True, capture_output=True, text=True
        ).stdout
        got = json.loads(out)
        return {
            "requirement": Path(requirement).name if Path(requirement).exists() else requirement,
            "sizes": got["sizes"],
            "site_total": got["site_total"],
            "venv_total": tree_size(venv),
            "machine": benchmachine.machine(benchmachine.load(), py),
        }


def brought(saved: dict) -> int:
    """Bytes the requirement brought: every distribution but the venv's own pip and setuptools."""
    return sum(v for k, v in saved["sizes"].items() if k not in VENV_OWN)


def blocks(saved: dict) -> dict[str, str]:
    """docs/performance.md's install-size table and verdict, from a saved run (``--save``)."""
    mb = 1e6
    sizes = saved["sizes"]
    table = report(sizes, saved["site_total"], saved["venv_total"], "").lstrip("\n")
    groups: dict[str, int] = {}
    for name, size in sizes.items():
        groups[group_of(name)] = groups.get(group_of(name), 0) + size
    total = brought(saved)
    verdict = "met" if total <= TARGET else "**not met**"
    own = group_of("pip")
    big = sorted(
        ((g, v) for g, v in groups.items() if g != own and v >= 10 * mb), key=lambda kv: -kv[1]
    )
    rest = total - sum(v for _, v in big)
    parts = ", ".join(f"{g} {v / mb:.0f} MB" for g, v in big) + f", the rest {rest / mb:.0f} MB"
    margin = f"{abs(TARGET - total) / mb:.0f} MB {'under' if total <= TARGET else 'over'} it"
    text = (
        f"A fresh venv with `pip install {saved['requirement']}` (no extras); each "
        "distribution's installed files (1 MB = 10⁶ bytes):\n\n"
        f"{table}\n\n"
        f"What it brings besides the venv's own pip and setuptools: **{total / mb:.0f} MB** "
        f"({total / 1e9:.2f} GB, {total / 2**30:.2f} GiB); the target of ≤ 1.0 GB is {verdict}"
        f" ({margin}). By part: {parts}.\n\n" + benchmachine.where(saved["machine"], timed=False)
    )
    return {"install_size": text}


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--fresh", metavar="REQUIREMENT", help="measure a fresh venv with this")
    parser.add_argument("--json", action="store_true", help="print JSON (this environment)")
    parser.add_argument("--save", metavar="FILE", help="with --fresh: save the sizes as JSON")
    parser.add_argument("--from", dest="saved", metavar="FILE", help="report saved sizes")
    parser.add_argument("--blocks", metavar="DIR", help="with --from: the docs' blocks as JSON")
    args = parser.parse_args()
    if args.saved:
        saved = json.loads(Path(args.saved).read_text())
        if args.blocks:
            print(json.dumps(blocks(saved), ensure_ascii=False))
        else:
            print(report(saved["sizes"], saved["site_total"], saved["venv_total"], args.saved))
        return 0
    if args.blocks:
        parser.error("--blocks renders saved sizes: give --from FILE")
    if args.save and not args.fresh:
        parser.error("--save records a fresh install: give --fresh REQUIREMENT")
    if args.fresh:
        saved = fresh(args.fresh)
        what = f"fresh venv, pip install {args.fresh}"
        print(report(saved["sizes"], saved["site_total"], saved["venv_total"], what))
        if args.save:
            Path(args.save).write_text(json.dumps(saved, indent=2, ensure_ascii=False) + "\n")
        return 0
    site = site_packages()
    sizes, site_total = measure(site), tree_size(site)
    if args.json:
        print(json.dumps({"sizes": sizes, "site_total": site_total}))
    else:
        print(report(sizes, site_total, None, f"{site}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
