"""Size of an installation of pinfollow, by distribution.

    python scripts/install_size.py                      # this environment
    python scripts/install_size.py --fresh .            # a fresh venv with `pip install .`
    python scripts/install_size.py --fresh ".[fast]"    # ... or any pip requirement
    python scripts/install_size.py --fresh dist/pinfollow-0.1.0-py3-none-any.whl

Each distribution's size is the sum of the files its RECORD lists (what pip installed for
it, with the byte-code pip compiled), so the figures add up to the site-packages folder.
With ``--fresh`` the script makes a virtual environment in a temporary folder, installs
the requirement with pip (from the folder the script is started in), measures it, prints
the venv's whole size (``du``: the interpreter links, pip and setuptools included) and
removes it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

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
    "pinfollow": "this package",
}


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
            lines.append(f"| {name} | {size / mb:.0f} | {ROLE.get(name, '')} |")
    small = [s for s in sizes.values() if s < 0.5 * mb]
    lines.append(f"| {len(small)} others under 0.5 MB each | {sum(small) / mb:.1f} | |")
    lines.append(f"| **site-packages** | **{site_total / mb:.0f}** | |")
    if venv_total is not None:
        lines.append(f"| **whole venv** | **{venv_total / mb:.0f}** | interpreter links, pip |")
    return "\n".join(lines)


def fresh(requirement: str) -> tuple[dict[str, int], int, int]:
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
        return got["sizes"], got["site_total"], tree_size(venv)


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--fresh", metavar="REQUIREMENT", help="measure a fresh venv with this")
    parser.add_argument("--json", action="store_true", help="print JSON (this environment)")
    args = parser.parse_args()
    if args.fresh:
        sizes, site_total, venv_total = fresh(args.fresh)
        print(report(sizes, site_total, venv_total, f"fresh venv, pip install {args.fresh}"))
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
