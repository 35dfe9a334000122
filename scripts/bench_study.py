"""Benchmark of ``pinfollow study``: the page's frame rate, the latencies, a block's ticks.

    python scripts/bench_study.py               # one 168 s block (28 targets of 6 s) at 50 Hz
    python scripts/bench_study.py --targets 4   # a 24 s block (a quick look)
    python scripts/bench_study.py --fit         # also the fit step on full HC and PC blocks

One session of configs/experiment_3link.yaml in condition PC, in real time, with

* the markers of the paper's four clusters on the 3-link arm published at 100 Hz on a
  real LSL ``Mocap`` outlet by this process (``--input lsl``: the marker IK in the loop);
* the participant's page in a headless Chromium (``/usr/bin/chromium``), which measures
  its own frame rate and, with its clock synchronised to the session's, the latency from
  each command to the frame that draws it, and reports them to the session.

It prints what session.json recorded: the page's frame rate (needs >= 50 frames/s), input
sample -> command p99 (<= 5 ms; from the tick reading the newest solved sample to its
command) and the age of that sample, command -> drawn frame p99 (<= 40 ms), and the
block's late ticks (0 on an idle machine). The baseline, measured in the same run, is a
bare deadline loop at the same rate for 10 s: its own late ticks say how loaded the
machine was. ``--fit`` runs a dry session of HC and PC (the simulated participant, 20x)
and prints the fit step's seconds (needs <= 60 s on an idle 2-core machine).
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "configs" / "experiment_3link.yaml"
ARM_MARKERS = {
    "set": {
        "HIP": {"frame": "trunk", "at": [0.05, -0.10, 0.08]},
        "SHOULDER": {"frame": "trunk", "at": [0.0, -0.12, 0.60]},
        "ELBOW": {"frame": "upper_arm", "at": [0.0, -0.06, 0.30]},
        "WRIST": {"frame": "forearm", "at": [0.0, -0.04, 0.25]},
    },
}
MOCAP_RATE = 100.0


def config_with_markers(folder: Path, targets: int) -> Path:
    cfg = yaml.safe_load(CONFIG.read_text())
    cfg["model"]["urdf"] = str((CONFIG.parent / cfg["model"]["urdf"]).resolve())
    cfg["task"]["targets"] = cfg["task"]["targets"][:targets]
    cfg["markers"] = ARM_MARKERS
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def publish_markers(config: Path, name: str, stop: threading.Event) -> threading.Thread:
    """A thread publishing the markers of a reaching arm at 100 Hz on a Mocap outlet."""
    from pinfollow.config import load_config
    from pinfollow.mocap.live import open_mocap_outlet
    from pinfollow.mocap.markerset import MarkerSet
    from pinfollow.mocap.synthetic import reaching, world_positions, world_to_lab

    sc = load_config(config)
    markers = MarkerSet.from_config(sc.config)
    outlet = open_mocap_outlet(markers.names, name=name, rate=MOCAP_RATE)

    def run() -> None:
        start = time.perf_counter()
        k = 0
        while not stop.is_set():
            deadline = start + k / MOCAP_RATE
            time.sleep(max(0.0, deadline - time.perf_counter()))
            q = reaching(sc.robot.model, sc.q0, np.array([k / MOCAP_RATE]))[0]
            lab = world_to_lab(markers, world_positions(sc.robot.model, markers, q))[0]
            outlet.push_sample(lab.reshape(-1).tolist())
            k += 1

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def baseline_late(rate: float, seconds: float) -> tuple[int, int]:
    """Late ticks of a bare deadline loop (the machine's load), as the study counts them."""
    from pinfollow.bridge.timing import Ticker
    from pinfollow.study.engine import LATE_FRACTION

    ticker = Ticker(rate)
    ticker.start()
    n = int(seconds * rate)
    late = 0
    for k in range(n):
        deadline = ticker.deadline(k)
        now = ticker.wait(deadline)
        late += now - deadline > LATE_FRACTION / rate
    return late, n


def post(port: int, action: str) -> int:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request(
        "POST", "/command", json.dumps({"action": action}), {"Content-Type": "application/json"}
    )
    return conn.getresponse().status


def status_ok(port: int) -> bool:
    try:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
        conn.request("GET", "/")
        return conn.getresponse().status == 200
    except OSError:
        return False


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def chromium(url: str, profile: Path) -> subprocess.Popen:
    from pinfollow.viz.snapshot import CHROMIUM_FLAGS, find_chromium

    exe = find_chromium()
    if exe is None:
        sys.exit("bench_study: no Chromium (/usr/bin/chromium)")
    flags = [f for f in CHROMIUM_FLAGS if f != "--headless"]
    return subprocess.Popen(
        [exe, "--headless=new", *flags, f"--user-data-dir={profile}", "--window-size=1280,800", url],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip


def session(targets: int, folder: Path) -> dict:
    config = config_with_markers(folder, targets)
    name = f"bench-study-{os.getpid()}"
    stop = threading.Event()
    publish_markers(config, name, stop)
    port = free_port()
    cmd = [sys.executable, "-m", "pinfollow", "study", str(config), "--participant", "B01",
           "--out", str(folder / "out"), "--input", "lsl", "--lsl-input", name,
           "--conditions", "PC", "--training", "0", "--no-personalise", "--no-lsl",
           "--display", f"127.0.0.1:{port}"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL)
    browser = None
    try:
        end = time.monotonic() + 60
        while not status_ok(port):
            if time.monotonic() > end or proc.poll() is not None:
                sys.exit("bench_study: the session did not start")
            time.sleep(0.2)
        browser = chromium(f"http://127.0.0.1:{port}/", folder / "profile")
        time.sleep(4.0)  # the page loads and synchronises its clock
        post(port, "start")
        proc.wait(timeout=targets * 6.0 + 120)
    finally:
        stop.set()
        if browser is not None:
            os.killpg(browser.pid, 9)
            browser.wait()
        if proc.poll() is None:
            proc.kill()
    return json.loads((folder / "out" / "B01" / "session.json").read_text())


def fit_seconds(folder: Path) -> float | None:
    cmd = [sys.executable, "-m", "pinfollow", "study", str(CONFIG), "--participant", "F01",
           "--out", str(folder / "fit"), "--conditions", "HC,PC", "--training", "0",
           "--unattended", "--speed", "20", "--rest", "0.5", "--display", "127.0.0.1:0",
           "--no-lsl"]  # fmt: skip
    subprocess.run(cmd, check=False, stdin=subprocess.DEVNULL)
    rec = json.loads((folder / "fit" / "F01" / "session.json").read_text())
    return (rec.get("personalisation") or {}).get("fit_seconds")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--targets", type=int, default=28, help="targets of 6 s in the block (default 28: 168 s)"
    )
    p.add_argument("--fit", action="store_true", help="also time the fit step")
    args = p.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="pinfollow-bench-study-"))
    try:
        late0, n0 = baseline_late(50.0, 10.0)
        rec = session(args.targets, folder)
        b = rec["blocks"][0]
        lat, fps = b["latency_ms"], b["page_fps"]
        ratio = (b["late_ticks"] / max(b["ticks"], 1)) / max(late0 / n0, 1 / n0)
        print(f"block: {b['status']}, {b['rows']} rows, {b['ticks']} ticks, late ticks "
              f"{b['late_ticks']} (baseline loop: {late0} of {n0}; ratio {ratio:.2f})")  # fmt: skip
        print(f"page: {fps['median']:.1f} frames/s median, {fps['min']:.1f} min over "
              f"{fps['reports']} reports (needs >= 50)")  # fmt: skip
        ic, age, cf = lat["input_to_command"], lat["input_age"], lat["command_to_frame"]
        print(f"input sample -> command: p50 {ic['p50']:.3f} ms, p99 {ic['p99']:.3f} ms (needs <= 5 ms); "
              f"the sample's age then: p50 {age['p50']:.2f} ms, p99 {age['p99']:.2f} ms")  # fmt: skip
        print(
            f"command -> drawn frame: p50 {cf['p50']:.2f} ms, p99 {cf['p99']:.2f} ms (needs <= 40 ms)"
        )
        if args.fit:
            s = fit_seconds(folder)
            print(f"fit step: {s} s (needs <= 60 s)")
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
