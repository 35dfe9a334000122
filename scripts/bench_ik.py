"""Benchmark of the marker IK (pinfollow.mocap) against Pinocchio's own kinematics.

Every figure is also a ratio to a baseline measured in the same process, because machines
are noisy: the baseline is one ``pin.computeJointJacobians`` + ``updateFramePlacements`` +
``getFrameJacobian`` of each marker's frame (LOCAL_WORLD_ALIGNED) on the same model: what
one Gauss-Newton step needs at least, computed by Pinocchio.

    python scripts/bench_ik.py                       # print the table
    python scripts/bench_ik.py --save out.json       # also save the figures
    python scripts/bench_ik.py --compare a.json b.json

Figures, on a synthetic 200 Hz reaching trial (0.5 mm noise) solved in order, each frame
warm-started from the last (median over batches of 20 consecutive frames, after warm-up):
  frame      MarkerIK.solve, one frame from Python (the live source's call), compiled
  trial      MarkerIK.solve_trial on chunks of 20 frames, per frame (a file's conversion),
             compiled
  plain      MarkerIK.solve on the plain path (Pinocchio + NumPy, no numba)
  10 min     solve_trial of a 10-minute trial at 200 Hz (120 000 frames), compiled [s]
  command    `pinfollow ik` on that trial as an XDF file, end to end (start, read, solve,
             write, plot) [s]; XDF, as LabRecorder writes it: ezc3d writes 65535 frames at most
Targets (issue 21): <= 50 µs a frame on the 3-link arm with 4 markers, <= 300 µs on the
3-D human with 12.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import pinfollow as pf
from pinfollow.mocap import MarkerIK, MarkerSet, compiled
from pinfollow.mocap.synthetic import reaching, record
from pinfollow.mocap.writers import write_xdf_trial

ROOT = Path(__file__).resolve().parent.parent
MODELS = {
    "3-link, 4 markers": (ROOT / "configs" / "experiment_3link.yaml", 50.0),
    "3-D human, 12 markers": (ROOT / "configs" / "human_prosthetic_elbow.yaml", 300.0),
}
BATCH = 20
RATE = 200.0


def time_frames(
    solve, frames: np.ndarray, calls: int, reset, warmup: int = 200
) -> dict[str, float]:
    """Median and 95th percentile of one call [µs]: consecutive frames, BATCH per timing."""
    n = len(frames)
    reset()
    for k in range(min(warmup, n)):
        solve(frames[k])
    per_call = []
    k = min(warmup, n)
    for _ in range(max(calls // BATCH, 1)):
        if k + BATCH > n:  # back to the start: a new trial, from its first posture
            reset()
            for j in range(min(warmup, n)):
                solve(frames[j])
            k = min(warmup, n)
        t0 = time.perf_counter_ns()
        for j in range(k, k + BATCH):
            solve(frames[j])
        per_call.append((time.perf_counter_ns() - t0) / BATCH / 1e3)
        k += BATCH
    per_call.sort()
    return {
        "median_us": statistics.median(per_call),
        "p95_us": per_call[int(0.95 * (len(per_call) - 1))],
    }


def bench_model(name: str, path: Path, calls: int, long_s: float, command: bool) -> dict:
    """The figures of one model."""
    scenario = pf.load_config(path)
    model = scenario.robot.model
    markers = MarkerSet.from_config(scenario.config)
    t = np.arange(0.0, 30.0, 1 / RATE)
    trial = record(model, markers, t, reaching(model, scenario.q0, t), seed=1)
    frames = np.ascontiguousarray(trial.positions)

    data = model.createData()
    fids = [model.getFrameId(m.frame) for m in markers.markers]
    Q = reaching(model, scenario.q0, t)

    def baseline_once(q: np.ndarray) -> None:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for f in fids:
            pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)

    out: dict = {"baseline": time_frames(baseline_once, Q, calls, lambda: None)}
    fast = MarkerIK(model, markers, q0=scenario.q0, fast=True)
    out["frame"] = time_frames(fast.solve, frames, calls, lambda: fast.reset(scenario.q0))
    # solve_trial on consecutive chunks of BATCH frames (the solver carries its posture
    # from one chunk to the next), timed like the frames: the median chunk, per frame
    fast.reset(scenario.q0)
    fast.solve_trial(frames[:200])  # warm-up
    per_frame = []
    for k in range(200, len(frames) - BATCH + 1, BATCH):
        t0 = time.perf_counter_ns()
        fast.solve_trial(frames[k : k + BATCH])
        per_frame.append((time.perf_counter_ns() - t0) / BATCH / 1e3)
    per_frame.sort()
    out["trial"] = {
        "median_us": statistics.median(per_frame),
        "p95_us": per_frame[int(0.95 * (len(per_frame) - 1))],
    }
    fast.reset(scenario.q0)
    res = fast.solve_trial(frames)
    out["iterations_mean"] = float(res.iterations[1:].mean())
    out["joint_rms_deg"] = float(np.degrees(np.sqrt(((res.q - Q) ** 2).mean())))
    plain = MarkerIK(model, markers, q0=scenario.q0, fast=False)
    out["plain"] = time_frames(
        plain.solve, frames, max(calls // 10, BATCH * 5), lambda: plain.reset(scenario.q0), 50
    )
    # a long trial: 10 minutes at 200 Hz
    t_long = np.arange(0.0, long_s, 1 / RATE)
    long_trial = record(model, markers, t_long, reaching(model, scenario.q0, t_long), seed=2)
    fast.reset(scenario.q0)
    t0 = time.perf_counter()
    fast.solve_trial(long_trial.positions)
    out["long"] = {"seconds": time.perf_counter() - t0, "frames": len(t_long)}
    if command:
        with tempfile.TemporaryDirectory() as folder:
            xdf = Path(folder) / "long.xdf"
            write_xdf_trial(xdf, long_trial)
            cmd = [
                sys.executable,
                "-m",
                "pinfollow",
                "ik",
                str(path),
                str(xdf),
                "--out",
                str(Path(folder) / "ik"),
            ]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            out["command"] = {"seconds": time.perf_counter() - t0, "frames": len(t_long)}
    print(f"  measured {name}", file=sys.stderr)
    return out


def machine() -> dict[str, str]:
    """What the figures were measured on."""
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = f"{os.getloadavg()[0]:.2f}"
    except OSError:
        load = "?"
    return {
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "load (1 min)": load,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "kernels": compiled.status(),
    }


def report(results: dict) -> str:
    """The table of figures and ratios."""
    lines = [
        "machine: " + ", ".join(f"{k} {v}" for k, v in results["machine"].items()),
        "",
        "| model | baseline FK+J [µs] | frame [µs] (× baseline) | trial, per frame [µs] (×) "
        "| plain frame [µs] (×) | steps a frame | target | 10 min at 200 Hz: solve [s] | command [s] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in results["models"].items():
        base = r["baseline"]["median_us"]

        def cell(key: str, r: dict = r, base: float = base) -> str:
            v = r[key]["median_us"]
            return f"{v:.1f} ({v / base:.1f}×)"

        command = f"{r['command']['seconds']:.1f}" if "command" in r else "—"
        lines.append(
            f"| {name} | {base:.1f} | {cell('frame')} | {cell('trial')} | {cell('plain')} "
            f"| {r['iterations_mean']:.2f} | ≤ {r['target_us']:.0f} µs "
            f"| {r['long']['seconds']:.2f} | {command} |"
        )
    return "\n".join(lines)


def compare(a_path: str, b_path: str) -> str:
    """Side-by-side figures of two saved runs (b relative to a)."""
    a, b = json.loads(Path(a_path).read_text()), json.loads(Path(b_path).read_text())
    lines = [f"{'model':24s} {'figure':9s} {'a [µs]':>10s} {'b [µs]':>10s} {'b/a':>6s}"]
    for name, ra in a["models"].items():
        rb = b["models"].get(name)
        if rb is None:
            continue
        for key in ("baseline", "frame", "trial", "plain"):
            va, vb = ra[key]["median_us"], rb[key]["median_us"]
            lines.append(f"{name:24s} {key:9s} {va:10.2f} {vb:10.2f} {vb / va:6.2f}")
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--calls", type=int, default=4000, help="frames timed per figure")
    p.add_argument("--long", type=float, default=600.0, help="the long trial [s] (default 600)")
    p.add_argument("--no-command", action="store_true", help="skip the end-to-end `pinfollow ik`")
    p.add_argument("--save", help="write the figures as JSON")
    p.add_argument("--compare", nargs=2, metavar=("A", "B"))
    args = p.parse_args()
    if args.compare:
        print(compare(*args.compare))
        return 0
    if not compiled.load():
        print(f"the compiled IK is needed: {compiled.status()}", file=sys.stderr)
        return 2
    results = {"machine": machine(), "models": {}}
    for name, (path, target) in MODELS.items():
        r = bench_model(name, path, args.calls, args.long, not args.no_command)
        r["target_us"] = target
        results["models"][name] = r
    print(report(results))
    if args.save:
        Path(args.save).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
