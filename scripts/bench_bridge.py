"""Benchmark of the device bridge: timing at 1 kHz over UDP and LSL, memory, and metrics.

    python scripts/bench_bridge.py                    # 60 s at 1 kHz, then LSL and the configs
    python scripts/bench_bridge.py --duration 600     # the 10-minute drift run
    python scripts/bench_bridge.py --duration 3600 --only udp   # an hour: serve's memory
    python scripts/bench_bridge.py --realtime         # serve and device with SCHED_FIFO
    python scripts/bench_bridge.py --only flood       # 1 kHz with and without a local flood

Every measurement runs ``pinfollow serve`` and ``pinfollow device`` as two processes on
127.0.0.1 and reads their timing.json. The baseline, measured in the same run, is a
plain UDP echo between two Python processes at the same rate and datagram sizes: the
bridge's latency is printed as a ratio to it.

1. UDP at ``--rate`` (1 kHz) for ``--duration`` s with configs/experiment_3link.yaml:
   ticks answered in time, latency percentiles, the achieved rate and its drift (first
   vs last tenth of the run), serve's resident memory over the run and its peak.
2. The same over LSL (at most 60 s unless ``--lsl-duration``).
3. ``flood``: UDP at ``--rate`` for ``--flood-duration`` s (default 20) twice, alone and
   beside another local process that sends serve ``--flood-rate`` datagrams/s (default
   100 000; half random bytes, half measurements of a session serve does not know): the
   device's ticks answered in time and its latency, with and without the flood.
4. configs/experiment_3link.yaml (50 Hz) and configs/human_prosthetic_elbow.yaml
   (100 Hz), whole schedule: targets reached, and every metric of the device's log beside
   ``pinfollow run`` of the same config (must be within 10 %), and beside the same
   connection in one process with every answer in time (what late ticks change).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
EXPERIMENT = REPO / "configs" / "experiment_3link.yaml"
HUMAN = REPO / "configs" / "human_prosthetic_elbow.yaml"
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


REALTIME: list[str] = []  # ["--realtime"] with --realtime


FLOOD = """
import os, socket, sys, time
host, port, rate = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
junk = [os.urandom(n) for n in (0, 7, 40, 56, 200, 1500)]
foreign = b"PFBR" + bytes([1, 4, 0, 0, 99, 0, 0, 0, 24]) + bytes(43)
batch, t0, sent = 100, time.perf_counter(), 0
while True:
    for i in range(batch):
        try:
            s.sendto(foreign if i % 2 else junk[i % len(junk)], (host, port))
        except OSError:
            pass
    sent += batch
    ahead = sent / rate - (time.perf_counter() - t0)
    if ahead > 0:
        time.sleep(ahead)
"""


def start_flood(address: str, rate: float) -> subprocess.Popen:
    """Another local process sending serve ``rate`` datagrams per second."""
    host, port = address.rsplit(":", 1)
    return subprocess.Popen([sys.executable, "-c", FLOOD, host, port, str(rate)])


def pair(
    config: Path,
    out: Path,
    transport: str,
    rate: float | None,
    duration: float | None,
    flood_rate: float = 0.0,
) -> tuple[dict, dict, list[tuple[float, float]]]:
    """Run serve and device (beside a flood of ``flood_rate`` datagrams/s when > 0).

    Returns both timing.json and serve's RSS samples (t, MB).
    """
    if transport == "udp":
        s_args, d_args = ["--bind", "127.0.0.1:0"], None
    else:
        name = f"pfbench-{uuid.uuid4().hex[:8]}"
        s_args = d_args = ["--transport", "lsl", "--lsl-name", name]
    cmd = [sys.executable, "-m", "pinfollow", "serve", str(config), *s_args]
    serve = subprocess.Popen(
        [*cmd, "--out", str(out / "serve"), "--quiet", *REALTIME],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    line = serve.stdout.readline()
    if not line.startswith("serve: listening"):
        raise SystemExit(f"serve did not start: {line}{serve.stderr.read()}")
    if d_args is None:
        d_args = ["--connect", line.split()[4]]
    flood = start_flood(line.split()[4], flood_rate) if flood_rate > 0 else None
    extra = [] if rate is None else ["--rate", str(rate)]
    extra += [] if duration is None else ["--duration", str(duration)]
    samples: list[tuple[float, float]] = []
    done = threading.Event()

    def watch() -> None:
        t0 = time.perf_counter()
        while not done.wait(1.0):
            samples.append((time.perf_counter() - t0, rss_mb(serve.pid)))

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    device = subprocess.run(
        [sys.executable, "-m", "pinfollow", "device", str(config), *d_args, *extra,
         "--out", str(out / "device"), "--quiet", *REALTIME],
        capture_output=True, text=True, env=ENV,
    )  # fmt: skip
    done.set()
    if flood is not None:
        flood.kill()
        flood.wait()
    serve.terminate()
    serve.communicate(timeout=120)
    if device.returncode != 0:
        raise SystemExit(f"device failed: {device.stderr}")
    read = lambda side: json.loads((out / side / "timing.json").read_text())  # noqa: E731
    return read("device"), read("serve"), samples


def echo_baseline(rate: float, duration: float, size_out: int, size_back: int) -> dict:
    """Round trip of a plain UDP echo between two processes, paced like the device."""
    fifo = (
        "import os;os.sched_setscheduler(0,os.SCHED_FIFO,os.sched_param(50))\n" if REALTIME else ""
    )
    code = (
        fifo + "import socket,sys\n"
        "s=socket.socket(socket.AF_INET,socket.SOCK_DGRAM);s.bind(('127.0.0.1',0))\n"
        "print(s.getsockname()[1],flush=True)\n"
        f"pad=bytes({size_back})\n"
        "while True:\n"
        "    d,a=s.recvfrom(2048)\n"
        "    if d==b'stop': break\n"
        "    s.sendto(d[:8]+pad[8:],a)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    port = int(proc.stdout.readline())
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(("127.0.0.1", port))
    if REALTIME:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    period = 1.0 / rate
    n = int(duration * rate)
    rtt = np.full(n, np.nan)
    t0 = time.perf_counter()
    payload = bytes(size_out)
    for k in range(n):
        deadline = t0 + k * period
        while time.perf_counter() < deadline - 3e-4:
            time.sleep(max(deadline - 3e-4 - time.perf_counter(), 0))
        while time.perf_counter() < deadline:
            pass
        sent = time.perf_counter()
        sock.send(k.to_bytes(8, "little") + payload[8:])
        sock.settimeout(0.9 * period)
        try:
            while True:
                d = sock.recv(2048)
                if int.from_bytes(d[:8], "little") == k:
                    rtt[k] = (time.perf_counter() - sent) * 1e6
                    break
        except TimeoutError:
            pass
    sock.send(b"stop")
    proc.wait(timeout=10)
    if REALTIME:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    ok = rtt[np.isfinite(rtt)]
    return {
        "in_time": ok.size / n,
        "p50": float(np.percentile(ok, 50)),
        "p99": float(np.percentile(ok, 99)),
        "p999": float(np.percentile(ok, 99.9)),
    }


def timing_report(title: str, dev: dict, srv: dict, samples: list, base: dict | None) -> dict:
    lat = dev["latency_us"]
    in_time = dev["in_time"] / dev["ticks"]
    drift = dev["rate_drift"]
    print(f"\n## {title}")
    late, dropped = dev["late"], dev["dropped"]
    print(
        f"ticks {dev['ticks']}, answered in time {100 * in_time:.2f} % (late {late}, dropped {dropped})"
    )
    print(
        f"latency [us] p50 {lat['p50']:.0f}  p99 {lat['p99']:.0f}  p999 {lat['p999']:.0f}  "
        f"max {lat['max']:.0f}"
        + (f"   (echo baseline p50 {base['p50']:.0f}, p99 {base['p99']:.0f}; ratio p50 "
           f"{lat['p50'] / base['p50']:.2f}, p99 {lat['p99'] / base['p99']:.2f})" if base else "")
    )  # fmt: skip
    print(
        f"rate {dev['rate_hz']:.4f} Hz (target {dev['target_rate_hz']:g}); "
        f"first tenth {drift['first_hz']:.4f} Hz, last tenth {drift['last_hz']:.4f} Hz, "
        f"drift {drift['relative']:+.2e}; overruns {dev['overruns']}"
    )
    own = srv["latency_us"]
    print(f"serve's own time per measurement [us] p50 {own['p50']:.0f}, p99 {own['p99']:.0f}")
    if samples:
        early = [m for t, m in samples if t >= 5][:5] or [samples[0][1]]
        late = [m for _, m in samples[-5:]]
        print(
            f"serve RSS [MB]: {np.median(early):.1f} after 5 s, {np.median(late):.1f} at the end; "
            f"peak {srv['peak_rss_mb']:.1f} (device peak {dev['peak_rss_mb']:.1f})"
        )
    return {
        "in_time": in_time, "latency_us": lat, "rate_hz": dev["rate_hz"], "drift": drift,
        "serve_peak_rss_mb": srv["peak_rss_mb"], "baseline": base,
    }  # fmt: skip


def in_process(config: Path, rate: float) -> dict:
    """The connection with every answer in time: the device's plant and serve's observation in one process.

    The follower sees ``ẋ`` as serve does (positions differenced over the tick) and its
    command is applied at once; what differs from `pinfollow run` is then the observation
    alone, and what differs from the connection is the late ticks.
    """
    import pinocchio as pin

    import pinfollow as pf
    from pinfollow.bridge.config import controller_of
    from pinfollow.bridge.device import Plant
    from pinfollow.bridge.metrics import StreamMetrics

    s = pf.load_config(config, {"simulation.dt": 1.0 / rate})
    plant, c = Plant(s), controller_of(s)
    c.reset()
    plant.reset()
    model = s.robot.model
    data, fid, axes = model.createData(), s.task.frame_id, s.task.axis_index
    nq, nv, m = model.nq, model.nv, s.task.dim
    acc = StreamMetrics(plant.q_names, plant.qdot_names, len(s.targets), s.dt)
    prev = None
    for _ in range(s.n_steps + 1):
        pin.framesForwardKinematics(model, data, plant.q)
        x = data.oMf[fid].translation[axes].copy()
        u = c.step(plant.q, None if prev is None else (x - prev) * rate, s.dt)
        prev = x
        plant.lead()
        r = plant.follow(u, c.v_F)
        a = 1 + nq + nv
        acc.add(
            r[0],
            r[1 : 1 + nq],
            r[1 + nq : a],
            r[a : a + m],
            r[a + m : a + 2 * m],
            r[a + 3 * m : a + 4 * m],
        )
    return acc.result()


def compare(config: Path, rate: float, out: Path) -> dict:
    """A whole schedule over UDP beside `pinfollow run` of the same config."""
    sys.path.insert(0, str(REPO))
    import pinfollow as pf

    dev, srv, _ = pair(config, out, "udp", rate, None)
    device = json.loads((out / "device" / "metrics.json").read_text())
    served = json.loads((out / "serve" / "metrics.json").read_text())
    scenario = pf.load_config(config, {"simulation.dt": 1.0 / rate})
    traj = pf.simulate(scenario)
    run = traj.metrics()
    # targets reached: the error at the last tick of each hold
    text = (out / "device" / "trajectory.csv").read_text().splitlines()
    cols = text[0].split(",")
    rows = np.loadtxt(text[1:], delimiter=",", ndmin=2)
    axes = scenario.task.axes
    e = np.linalg.norm(
        rows[:, [cols.index(f"x.{a}") for a in axes]]
        - rows[:, [cols.index(f"xd.{a}") for a in axes]],
        axis=1,
    )
    per = int(round(scenario.target_duration * rate))
    ends = [min((g + 1) * per - 1, len(rows) - 1) for g in range(len(scenario.targets))]
    reached = sum(e[k] < 0.02 for k in ends)
    print(f"\n## {config.name} at {rate:g} Hz over UDP: {reached}/{len(ends)} targets reached; "
          f"{dev['in_time']}/{dev['ticks']} ticks answered in time")  # fmt: skip
    ideal = in_process(config, rate)
    head = f"{'metric':34s} {'pinfollow run':>13s} {'device':>12s} {'serve':>12s} {'in time':>12s}"
    print(head + f" {'device/run-1':>13s} {'in time/run-1':>14s}")
    worst = worst_ideal = 0.0
    for key, ref in run.items():
        if key not in device:
            continue
        d, i = device[key], ideal[key]
        rel = (d - ref) / ref if ref else (0.0 if d == 0 else math.inf)
        rel_i = (i - ref) / ref if ref else (0.0 if i == 0 else math.inf)
        if abs(ref) > 1e-9:
            worst, worst_ideal = max(worst, abs(rel)), max(worst_ideal, abs(rel_i))
        print(
            f"{key:34s} {ref:13.6g} {d:12.6g} {served.get(key, math.nan):12.6g} {i:12.6g} "
            f"{100 * rel:12.2f}% {100 * rel_i:13.2f}%"
        )
    verdict = "within 10 %" if worst <= 0.10 else "NOT within 10 %"
    print(
        f"largest difference {100 * worst:.2f} % ({verdict}); with every answer in time "
        f"(in process, serve's observation) {100 * worst_ideal:.2f} %"
    )
    return {
        "reached": reached, "targets": len(ends), "worst_relative": worst,
        "worst_relative_in_time": worst_ideal, "in_time": dev["in_time"] / dev["ticks"],
    }  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--duration", type=float, default=60.0, help="seconds of the 1 kHz UDP run (600: 10 min)"
    )
    ap.add_argument(
        "--lsl-duration",
        type=float,
        default=None,
        help="seconds of the LSL run (default min(60, --duration))",
    )
    ap.add_argument("--rate", type=float, default=1000.0, help="tick rate of the timing runs [Hz]")
    ap.add_argument(
        "--only",
        choices=["udp", "lsl", "flood", "configs"],
        action="append",
        help="run only these parts",
    )
    ap.add_argument(
        "--flood-duration", type=float, default=20.0, help="seconds of each flood run [s]"
    )
    ap.add_argument(
        "--flood-rate", type=float, default=100_000.0, help="datagrams per second of the flood"
    )
    ap.add_argument("--save", help="write the figures as JSON")
    ap.add_argument("--realtime", action="store_true", help="run serve and device with --realtime")
    args = ap.parse_args()
    if args.realtime:
        REALTIME.append("--realtime")
    parts = args.only or ["udp", "lsl", "flood", "configs"]
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        if "udp" in parts:
            sizes = (32 + 8 * 3, 32 + 8 * 4)
            base = echo_baseline(args.rate, min(args.duration, 20.0), *sizes)
            dev, srv, samples = pair(EXPERIMENT, tmp_p / "udp", "udp", args.rate, args.duration)
            results["udp"] = timing_report(
                f"UDP loopback, {args.rate:g} Hz, {args.duration:g} s (experiment_3link)",
                dev,
                srv,
                samples,
                base,
            )
        if "lsl" in parts:
            d = args.lsl_duration or min(60.0, args.duration)
            dev, srv, samples = pair(EXPERIMENT, tmp_p / "lsl", "lsl", args.rate, d)
            results["lsl"] = timing_report(
                f"LSL, {args.rate:g} Hz, {d:g} s (experiment_3link)", dev, srv, samples, None
            )
        if "flood" in parts:
            d = args.flood_duration
            for label, rate in (("alone", 0.0), ("flood", args.flood_rate)):
                dev, srv, samples = pair(
                    EXPERIMENT, tmp_p / f"flood-{label}", "udp", args.rate, d, rate
                )
                title = f"UDP, {args.rate:g} Hz, {d:g} s, " + (
                    "no flood" if rate == 0 else f"beside a flood of {rate:g} datagrams/s"
                )
                results[f"flood_{label}"] = timing_report(title, dev, srv, samples, None)
                if rate:
                    read = sum(srv["rejected"].values())
                    print(
                        f"serve read {read} of the flood's datagrams (the kernel dropped the rest)"
                    )
        if "configs" in parts:
            results["experiment_3link"] = compare(EXPERIMENT, 50.0, tmp_p / "exp")
            results["human_prosthetic_elbow"] = compare(HUMAN, 100.0, tmp_p / "human")
    if args.save:
        Path(args.save).write_text(json.dumps(results, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
