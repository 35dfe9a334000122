"""Size and load time of the self-contained HTML pages of `pinfollow view --html`.

For each robot (3-link arm, human, UR5, Panda, human with the Z1 arm) the script runs the
config (its own duration, or ``--duration`` s), writes the page with this checkout's code and with the
code of ``--baseline`` (the previous page format: the package of that git revision,
extracted to a temporary folder), opens both in headless Chromium and prints their sizes
and load times side by side. Load time: the browser's wall-clock time to open the page and
dump its DOM (``--dump-dom``) less that of an empty page opened just before (the browser's
own start-up, which on a loaded machine is seconds), and the page's own
``performance.now()`` once the scene is built (new format only: the old page does not
record it). Both formats are measured in the same run, so the machine's load cancels out
of the ratios.

    python scripts/bench_pages.py [--duration S] [--baseline d570905] [--only human_z1]

Needs the ``viz`` extra and Chromium (/usr/bin/chromium).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The last revision with the previous page format (meshes as files, float64 keyframes).
BASELINE = "d570905"
#: Target of issue 23: the human with the Z1 arm.
TARGET_MB, TARGET_S = 8.0, 5.0

PANDA = """\
description: "a Panda: the first four joints lead, the wrist follows"
model:
  urdf: example-robot-data:panda
  locked: {panda_finger_joint1: 0.02, panda_finger_joint2: 0.02}
partition:
  leader: [panda_joint1, panda_joint2, panda_joint3, panda_joint4]
  follower: [panda_joint5, panda_joint6, panda_joint7]
task:
  frame: panda_hand_tcp
  axes: [x, y, z]
  gain: 1.0
  targets: [[0.45, 0.25, 0.45], [0.55, -0.10, 0.50]]
  target_duration: 6.0
leader: {type: paper, assumes: paper}
follower: {type: intent-filter, alpha: 40.0}
simulation:
  dt: 0.01
  initial: {panda_joint2: -0.3, panda_joint4: -2.0, panda_joint6: 1.8}
"""

CASES = {
    "3link": ROOT / "configs" / "paper_3link.yaml",
    "human": ROOT / "configs" / "human_participant_elbow.yaml",
    "ur5": ROOT / "configs" / "ur5_base_leader.yaml",
    "panda": None,  # written by the script (PANDA)
    "human_z1": ROOT / "configs" / "human_supernumerary_arm.yaml",
}

#: Writes one page with whichever pinfollow is first on sys.path.
EXPORT = (
    "import sys\n"
    "from pinfollow.viz.playback import export_html\n"
    "export_html(sys.argv[1], sys.argv[2], play=False)\n"
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, help="run length [s] (default: the config's)")
    ap.add_argument("--baseline", default=BASELINE, help="git revision of the old format")
    ap.add_argument("--only", nargs="*", choices=sorted(CASES), help="robots to measure")
    ap.add_argument("--timeout", type=float, default=120.0, help="browser timeout [s]")
    ap.add_argument("--json", help="also write the measurements to this file")
    return ap.parse_args(argv)


def extract_baseline(rev: str, into: Path) -> Path:
    """The ``pinfollow`` package (and its data) of git revision ``rev``, under ``into``."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "pinfollow", "urdf", "configs"],
        check=True,
        capture_output=True,
    ).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into


def make_run(name: str, config: Path, out: Path, duration: float | None) -> Path:
    """Run ``config`` (for ``duration`` s if given) into ``out/name``, a replayable run folder."""
    run = out / name
    cmd = [sys.executable, "-m", "pinfollow", "run", str(config), "--out", str(run), "--no-plot"]
    cmd += [] if duration is None else ["--set", f"simulation.duration={duration}"]
    subprocess.run(cmd, check=True, capture_output=True)
    return run


def export(run: Path, page: Path, pythonpath: Path | None) -> float:
    """Write the page of ``run``; return the seconds it took."""
    import time

    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-W", "ignore", "-c", EXPORT, str(run), str(page)],
        check=True,
        capture_output=True,
        env=env,
        cwd=str(pythonpath or ROOT),
    )
    return time.perf_counter() - start


def measure(page: Path, timeout: float) -> dict[str, float | None]:
    """Size [MB], browser wall time [s] and in-page scene time [s] of ``page``."""
    from pinfollow.errors import PinfollowError
    from pinfollow.viz.snapshot import dump_dom

    size = page.stat().st_size / 1e6
    try:
        dom, wall = dump_dom(page, timeout=timeout)
    except PinfollowError:
        return {"mb": size, "wall_s": None, "scene_s": None}
    m = re.search(r'data-scene-ms="([0-9.]+)"', dom)
    return {"mb": size, "wall_s": wall, "scene_s": float(m.group(1)) / 1e3 if m else None}


def blank_open(tmp: Path, timeout: float) -> float:
    """Wall-clock seconds headless Chromium takes to open an empty page and dump it."""
    from pinfollow.viz.snapshot import dump_dom

    page = tmp / "blank.html"
    page.write_text("<!DOCTYPE html><html><body></body></html>")
    return dump_dom(page, timeout=timeout)[1]


def fmt(v: float | None, unit: str) -> str:
    """``v`` with its unit, or ``timeout``/``-`` when missing."""
    return "   -   " if v is None else f"{v:6.2f} {unit}"


def main(argv: list[str] | None = None) -> int:
    """Measure every case; print old vs new; exit 1 when the human with Z1 misses the target."""
    args = parse_args(argv)
    names = args.only or list(CASES)
    results: dict[str, dict[str, dict[str, float | None]]] = {}
    with tempfile.TemporaryDirectory(prefix="pinfollow-bench-pages-") as tmp:
        tmp_path = Path(tmp)
        old_code = extract_baseline(args.baseline, tmp_path / "baseline")
        panda = tmp_path / "panda.yaml"
        panda.write_text(PANDA)
        print(f"baseline {args.baseline} (old format) vs this checkout (new format)")
        print(
            f"{'robot':9s} {'old size':>9s} {'new size':>9s} {'ratio':>6s} | "
            f"{'old open':>9s} {'new open':>9s} {'ratio':>6s} | {'new scene':>9s}"
            " (open: less an empty page's)"
        )
        for name in names:
            config = CASES[name] or panda
            run = make_run(name, config, tmp_path / "runs", args.duration)
            res: dict[str, dict[str, float | None]] = {}
            for fmt_name, code in (("old", old_code), ("new", None)):
                page = tmp_path / f"{name}-{fmt_name}.html"
                seconds = export(run, page, code)
                blank = blank_open(tmp_path, args.timeout)
                m = measure(page, args.timeout)
                wall = m["wall_s"]
                m["open_s"] = None if wall is None else max(wall - blank, 0.0)
                res[fmt_name] = {**m, "blank_s": blank, "export_s": seconds}
            results[name] = res
            old, new = res["old"], res["new"]
            ratio = (
                f"{new['open_s'] / old['open_s']:6.2f}"
                if old["open_s"] and new["open_s"]
                else "   -  "
            )
            print(
                f"{name:9s} {fmt(old['mb'], 'MB')} {fmt(new['mb'], 'MB')} "
                f"{new['mb'] / old['mb']:6.2f} | {fmt(old['open_s'], 's')} "  # type: ignore[operator]
                f"{fmt(new['open_s'], 's')} {ratio} | {fmt(new['scene_s'], 's')} "
                f"(empty page {fmt(new['blank_s'], 's').strip()})",
                flush=True,
            )
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    z1 = results.get("human_z1", {}).get("new")
    if z1 is not None:
        ok = z1["mb"] <= TARGET_MB and z1["open_s"] is not None and z1["open_s"] <= TARGET_S  # type: ignore[operator]
        print(
            f"human_z1 target: <= {TARGET_MB:g} MB and <= {TARGET_S:g} s to open: "
            f"{'met' if ok else 'NOT met'}"
        )
        return 0 if ok else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
