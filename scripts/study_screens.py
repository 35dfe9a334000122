"""The screens of docs/study.md: the participant's page in a block and at rest, the operator's.

    python scripts/study_screens.py            # writes docs/study_participant.png,
                                               # docs/study_rest.png, docs/study_operator.png,
                                               # docs/study_participant_3d.png,
                                               # docs/study_operator_markers.png

A real session of configs/experiment_3link.yaml (two targets of 3 s, condition PC, the
simulated participant in real time) with its pages in headless Chromium, driven over the
DevTools protocol (tests/study/cdp.py; needs the extra ``viz`` for tornado); then one of
configs/human_participant_elbow.yaml (a 3-D task: two targets of 2 s) for the 3-D page,
and one with markers (a C3D trial of the 3-link arm replayed, WRIST hidden from 0.8 s to
2.0 s) for the operator's page with a marker not seen.
"""

from __future__ import annotations

import argparse
import http.client
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tests" / "study"))

from cdp import Browser  # noqa: E402
from study_helpers import ARM_MARKERS, free_port, short_config, study_command, wait_for  # noqa: E402

SCREENS = (
    "study_participant.png",
    "study_rest.png",
    "study_operator.png",
    "study_participant_3d.png",
    "study_operator_markers.png",
)


def post(port: int, action: str) -> None:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request(
        "POST", "/command", json.dumps({"action": action}), {"Content-Type": "application/json"}
    )
    conn.getresponse().read()


def up(port: int) -> bool:
    try:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
        conn.request("GET", "/")
        return conn.getresponse().status == 200
    except OSError:
        return False


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(REPO / "docs"), help="folder of the PNGs (default docs/)")
    args = p.parse_args()
    out = Path(args.out)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        config = short_config(folder, targets=2, hold=3.0)
        port = free_port()
        cmd = study_command(config, folder / "study", "P07", "--conditions", "PC,HC", "--order", "fixed",
                            "--training", "0", "--no-personalise", "--no-lsl", "--rest", "8",
                            "--display", f"127.0.0.1:{port}")  # fmt: skip
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
        page = operator = None
        try:
            wait_for(lambda: up(port), 60, "the session's pages")
            page = Browser(f"http://127.0.0.1:{port}/", size=(960, 600))
            operator = Browser(f"http://127.0.0.1:{port}/operator", size=(760, 620))
            wait_for(lambda: page.evaluate("scene !== null"), 30, "the scene")
            post(port, "start")
            wait_for(lambda: page.evaluate("latest && latest.mode === 'block' && latest.t >= 4.0"),
                     30, "the second target")  # fmt: skip
            page.screenshot(out / "study_participant.png")
            time.sleep(0.3)
            operator.screenshot(out / "study_operator.png")
            wait_for(
                lambda: page.evaluate("latest.mode === 'rest' && latest.rest_left < 6.5"),
                30,
                "the rest",
            )
            page.screenshot(out / "study_rest.png")
            post(port, "abort")
            proc.wait(timeout=60)
        finally:
            for b in (page, operator):
                if b is not None:
                    b.close()
            if proc.poll() is None:
                proc.kill()
        human = REPO / "configs" / "human_participant_elbow.yaml"
        screen_3d(human, folder / "study3d", out / "study_participant_3d.png")
        screen_markers(folder / "markers", out / "study_operator_markers.png")
    for name in SCREENS:
        print(out / name)
    return 0


def screen_3d(config: Path, folder: Path, png: Path) -> None:
    """The participant's page of a 3-D task, late in the second target's hold."""
    port = free_port()
    cmd = study_command(config, folder, "P07", "--conditions", "PC", "--training", "0",
                        "--no-personalise", "--no-lsl", "--rest", "0",
                        "--display", f"127.0.0.1:{port}",
                        "--set", "task.target_duration=2.0")  # fmt: skip
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
    page = None
    try:
        wait_for(lambda: up(port), 60, "the session's pages")
        page = Browser(f"http://127.0.0.1:{port}/", size=(960, 600))
        wait_for(lambda: page.evaluate("scene !== null"), 30, "the scene")
        post(port, "start")
        wait_for(lambda: page.evaluate("latest && latest.mode === 'block' && latest.t >= 3.5"),
                 30, "the second target")  # fmt: skip
        page.screenshot(png)
        post(port, "abort")
        proc.wait(timeout=60)
    finally:
        if page is not None:
            page.close()
        if proc.poll() is None:
            proc.kill()


def screen_markers(folder: Path, png: Path) -> None:
    """The operator's page of a session on markers while WRIST is not seen."""
    import numpy as np

    import pinfollow as pf
    from pinfollow.mocap import MarkerSet
    from pinfollow.mocap.synthetic import reaching, record
    from pinfollow.mocap.writers import write_c3d

    folder.mkdir()
    config = short_config(folder, targets=2, hold=1.5, markers=ARM_MARKERS)
    sc = pf.load_config(config)
    t = np.arange(0.0, 4.0, 0.01)
    trial = record(sc.robot.model, MarkerSet.from_config(sc.config), t,
                   reaching(sc.robot.model, sc.q0, t), noise=0.0,
                   occluded={"WRIST": (0.8, 2.0)})  # fmt: skip
    write_c3d(folder / "reach.c3d", trial)
    port = free_port()
    cmd = study_command(config, folder / "study", "P07", "--input", "reach.c3d",
                        "--conditions", "PC", "--training", "0", "--no-personalise", "--no-lsl",
                        "--rest", "0", "--display", f"127.0.0.1:{port}")  # fmt: skip
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, cwd=folder)
    operator = None
    try:
        wait_for(lambda: up(port), 60, "the session's pages")
        operator = Browser(f"http://127.0.0.1:{port}/operator", size=(760, 620))
        wait_for(lambda: operator.evaluate("document.getElementById('participant').textContent === 'P07'"),
                 30, "the operator's status")  # fmt: skip
        post(port, "start")
        hidden = (
            "document.getElementById('markers').textContent.includes('WRIST') && "
            "parseFloat(document.getElementById('elapsed').textContent) >= 1.2"
        )
        wait_for(lambda: operator.evaluate(hidden), 30, "WRIST hidden")
        operator.screenshot(png)
        post(port, "abort")
        proc.wait(timeout=60)
    finally:
        if operator is not None:
            operator.close()
        if proc.poll() is None:
            proc.kill()


if __name__ == "__main__":
    sys.exit(main())
