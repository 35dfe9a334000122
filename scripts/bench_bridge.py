"""Benchmark of the device bridge: timing at 1 kHz over UDP and LSL, memory, and metrics.

    python scripts/bench_bridge.py                    # 60 s at 1 kHz, then LSL and the configs
    python scripts/bench_bridge.py --duration 600 --only udp   # the 10-minute drift run
    python scripts/bench_bridge.py --realtime         # serve and device with SCHED_FIFO
    python scripts/bench_bridge.py --only flood       # 1 kHz with and without a local flood
    python scripts/bench_bridge.py --only udp --only lsl --save docs/bench_bridge.json
    python scripts/bench_bridge.py --from docs/bench_bridge.json [--blocks DIR]

Every measurement runs ``pinfollow serve`` and ``pinfollow device`` as two processes on
127.0.0.1 and reads their timing.json. The baseline, measured in the same run, is a
plain UDP echo between two Python processes at the same rate and datagram sizes: the
bridge's latency is printed as a ratio to it.

1. ``udp``: UDP at ``--rate`` (1 kHz) for ``--duration`` s with configs/experiment_3link.yaml:
   ticks answered in time, latency percentiles, the achieved rate and its drift (first
   vs last tenth of the run), serve's resident memory over the run and its peak, and the
   memory of a process that only imported pinfollow.
2. ``lsl``: the same over LSL (at most 60 s unless ``--lsl-duration``).
3. ``flood``: UDP at ``--rate`` for ``--flood-duration`` s (default 20) twice, alone and
   beside another local process that sends serve ``--flood-rate`` datagrams/s (default
   100 000; half random bytes, half measurements of a session serve does not know): the
   device's ticks answered in time and its latency, with and without the flood.
4. ``configs``: configs/experiment_3link.yaml (50 Hz) and configs/human_prosthetic_elbow.yaml
   (100 Hz), whole schedule: targets reached, and every metric of the device's log beside
   ``pinfollow run`` of the same config (must be within 10 %), and beside the same
   connection in one process with every answer in time (what late ticks change).

``--save FILE`` adds the parts it ran to FILE (a JSON file of runs; a run of the same part,
rate, duration and priority already there is replaced), each with its figures, the
machine, the load average before and after it, the date and the priority, so that the
normal and ``--realtime`` runs, or floods at two rates, live in one file. ``--from FILE``
renders the report of docs/bridge.md from it; with ``--blocks DIR``, as the JSON object of
the page's blocks (scripts/docblocks.py checks that the page shows them): ``timing`` (UDP
and LSL, every priority), ``flood_<RATE>hz`` (each flood rate) and ``configs``.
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
sys.path.insert(0, str(REPO / "scripts"))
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


def figures_of(dev: dict, srv: dict, samples: list[tuple[float, float]]) -> dict:
    """What a run's two timing.json and serve's memory samples say, as saved (``--save``)."""
    early = [m for t, m in samples if t >= 5][:5] or [m for _, m in samples[:1]]
    late = [m for _, m in samples[-5:]]
    return {
        "ticks": dev["ticks"],
        "in_time": dev["in_time"],
        "late": dev["late"],
        "dropped": dev["dropped"],
        "overruns": dev["overruns"],
        "latency_us": dev["latency_us"],
        "rate_hz": dev["rate_hz"],
        "target_rate_hz": dev["target_rate_hz"],
        "drift": dev["rate_drift"],
        "serve_latency_us": srv["latency_us"],
        "serve_rss_mb": {
            "after_5s": float(np.median(early)) if early else math.nan,
            "end": float(np.median(late)) if late else math.nan,
            "peak": srv["peak_rss_mb"],
        },
        "device_peak_rss_mb": dev["peak_rss_mb"],
        "serve_rejected": sum(srv["rejected"].values()),
    }


def num(x: float | None, spec: str) -> str:
    """A figure of timing.json, or ``—`` where it holds ``null`` (too short a run to say)."""
    return "—" if x is None else format(x, spec)


def timing_report(title: str, f: dict, base: dict | None) -> None:
    """Print one timing run."""
    lat, drift, mem = f["latency_us"], f["drift"], f["serve_rss_mb"]
    print(f"\n## {title}")
    print(
        f"ticks {f['ticks']}, answered in time {100 * f['in_time'] / f['ticks']:.2f} % "
        f"(late {f['late']}, dropped {f['dropped']})"
    )
    print(
        f"latency [us] p50 {lat['p50']:.0f}  p99 {lat['p99']:.0f}  p999 {lat['p999']:.0f}  "
        f"max {lat['max']:.0f}"
        + (f"   (echo baseline p50 {base['p50']:.0f}, p99 {base['p99']:.0f}; ratio p50 "
           f"{lat['p50'] / base['p50']:.2f}, p99 {lat['p99'] / base['p99']:.2f})" if base else "")
    )  # fmt: skip
    print(
        f"rate {num(f['rate_hz'], '.4f')} Hz (target {f['target_rate_hz']:g}); "
        f"first tenth {num(drift['first_hz'], '.4f')} Hz, last tenth "
        f"{num(drift['last_hz'], '.4f')} Hz, drift {num(drift['relative'], '+.2e')}; "
        f"overruns {f['overruns']}"
    )
    own = f["serve_latency_us"]
    print(f"serve's own time per measurement [us] p50 {own['p50']:.0f}, p99 {own['p99']:.0f}")
    print(
        f"serve RSS [MB]: {mem['after_5s']:.1f} after 5 s, {mem['end']:.1f} at the end; "
        f"peak {mem['peak']:.1f} (device peak {f['device_peak_rss_mb']:.1f})"
    )


def import_rss_mb() -> float:
    """Resident memory of a Python process that imported pinfollow and nothing else [MB]."""
    code = (
        "import pinfollow, pathlib\n"
        "for l in pathlib.Path('/proc/self/status').read_text().splitlines():\n"
        "    if l.startswith('VmRSS:'): print(int(l.split()[1]) / 1024)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=ENV, check=True
    )
    return float(out.stdout.strip() or "nan")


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


#: What the docs say of each config's run.
CONFIG_NOTES = {
    "experiment_3link": "simulated participant",
    "human_prosthetic_elbow": "3-D human",
}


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
    worst_key = worst_ideal_key = ""
    for key, ref in run.items():
        if key not in device:
            continue
        d, i = device[key], ideal[key]
        rel = (d - ref) / ref if ref else (0.0 if d == 0 else math.inf)
        rel_i = (i - ref) / ref if ref else (0.0 if i == 0 else math.inf)
        if abs(ref) > 1e-9:
            if abs(rel) > worst:
                worst, worst_key = abs(rel), key
            if abs(rel_i) > worst_ideal:
                worst_ideal, worst_ideal_key = abs(rel_i), key
        print(
            f"{key:34s} {ref:13.6g} {d:12.6g} {served.get(key, math.nan):12.6g} {i:12.6g} "
            f"{100 * rel:12.2f}% {100 * rel_i:13.2f}%"
        )
    verdict = "within 10 %" if worst <= METRICS_WITHIN else "NOT within 10 %"
    print(
        f"largest difference {100 * worst:.2f} % ({verdict}); with every answer in time "
        f"(in process, serve's observation) {100 * worst_ideal:.2f} %"
    )
    return {
        "config": f"configs/{config.name}", "rate_hz": rate, "ticks": dev["ticks"],
        "in_time": dev["in_time"], "reached": int(reached), "targets": len(ends),
        "schedule_s": scenario.n_steps / rate,
        "worst_relative": worst, "worst_metric": worst_key,
        "worst_relative_in_time": worst_ideal, "worst_metric_in_time": worst_ideal_key,
    }  # fmt: skip


# --- saved runs (--save) and the blocks of docs/bridge.md (--from) ----------------------------

#: The targets of the bridge at 1 kHz over UDP (issue 12): ticks answered in time, p99 latency,
#: relative drift of the achieved rate over 10 minutes (10 ppm: 6 ms in 10 minutes), and the
#: largest metric difference of a connection to `pinfollow run`.
IN_TIME_TARGET = 0.99
P99_TARGET_US = 1000.0
DRIFT_TARGET = 1e-5
DRIFT_RUN_S = 600.0
METRICS_WITHIN = 0.10

SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def n0(x: float) -> str:
    """An integer figure with a space every three digits (``2 808``)."""
    return f"{x:,.0f}".replace(",", " ")


def pct(part: float, whole: float) -> str:
    """``99.04 %``: a count as a percentage of another."""
    return f"{100 * part / whole:.2f} %"


def sci(x: float | None) -> str:
    """``−8.7·10⁻⁷`` (0 as ``0``)."""
    if x is None:
        return "—"
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    exp = math.floor(math.log10(abs(x)))
    mant = x / 10**exp
    sign = "−" if mant < 0 else ""
    return f"{sign}{abs(mant):.1f}·10{str(exp).translate(SUPERSCRIPT)}"


def signed(x: float, digits: int) -> str:
    """``+1 147``, ``−0.6``: a difference with its sign."""
    text = f"{abs(x):,.{digits}f}".replace(",", " ")
    return ("−" if x < 0 else "+") + text


def met(ok: bool) -> str:
    """A verdict: ``met`` or ``not met``."""
    return "met" if ok else "not met"


def load_saved(path: Path) -> dict:
    """A saved file (``{"runs": [...]}``), or an empty one when it does not exist."""
    if not path.exists():
        return {"runs": []}
    saved = json.loads(path.read_text())
    if not isinstance(saved, dict) or not isinstance(saved.get("runs"), list):
        raise SystemExit(f"{path}: not a file of bench_bridge.py --save (no list 'runs')")
    return saved


def key_of(run: dict) -> tuple:
    """What a saved run replaces: a run of the same part, rate, duration and priority."""
    return (run["part"], run["rate_hz"], run["duration_s"], run["priority"])


def save_runs(path: Path, runs: list[dict]) -> None:
    """Add ``runs`` to the file, replacing runs of the same part, rate, duration and priority."""
    saved = load_saved(path)
    new = {key_of(r) for r in runs}
    saved["runs"] = [r for r in saved["runs"] if key_of(r) not in new] + runs
    saved["runs"].sort(key=lambda r: (r["part"], r["rate_hz"] or 0, r["duration_s"] or 0,
                                      r["priority"]))  # fmt: skip
    path.write_text(json.dumps(saved, indent=2, ensure_ascii=False) + "\n")


def where(run: dict) -> str:
    """``ended 2026-12-23 19:02 UTC, normal priority, load average 1.2 before → 1.9 after``.

    The load average is the 1-minute one, before and after the part.
    """
    import benchmachine

    load = {"load_before": run["load_before"][0], "load_after": run["load_after"][0]}
    busy = benchmachine.busy({**load, "cores": int(run["machine"]["cores"])})
    return (
        f"ended {run['date']}, {run['priority']} priority, load average "
        f"{load['load_before']:.1f} before → {load['load_after']:.1f} after"
        + (" (more than the cores: the processes timed waited for a core part of the time)"
           if busy else "")
    )  # fmt: skip


def machine_line(runs: list[dict]) -> str:
    """The machine of the first run, in a line."""
    m = runs[0]["machine"]
    return f"{m['cpu']}, {m['cores']} cores, Python {m['python']}, kernels {m['kernels']}"


def runs_of(saved: dict, part: str) -> list[dict]:
    """The saved runs of one part (``udp``, ``lsl``, ``flood``, ``configs``)."""
    return [r for r in saved["runs"] if r["part"] == part]


def column_name(run: dict) -> str:
    """A table column's name: priority and duration."""
    prio = "`--realtime`" if run["priority"] == "realtime" else "normal priority"
    return f"{prio}, {run['duration_s']:g} s"


def timing_block(saved: dict) -> str:
    """UDP and LSL at the timing rate: one column per UDP run, verdicts against the targets."""
    udp = runs_of(saved, "udp")
    # the LSL run of the same command (priority and duration) as a UDP run
    lsl = {(r["priority"], r["duration_s"]): r for r in runs_of(saved, "lsl")}
    lsl_of = lambda r: lsl.get((r["priority"], r["duration_s"]))  # noqa: E731
    if not udp:
        raise SystemExit("no udp run saved: python scripts/bench_bridge.py --only udp --save FILE")
    rate = udp[0]["rate_hz"]
    head = f"| {rate:g} Hz, `configs/experiment_3link.yaml` | " + " | ".join(
        column_name(r) for r in udp
    )
    rows: list[tuple[str, list[str]]] = []

    def row(label: str, cell) -> None:  # noqa: ANN001
        rows.append((label, [cell(r) for r in udp]))

    def lsl_row(label: str, cell) -> None:  # noqa: ANN001
        rows.append((label, ["" if lsl_of(r) is None else cell(lsl_of(r)) for r in udp]))

    f = lambda r: r["figures"]  # noqa: E731
    row("UDP: ticks answered in time", lambda r: pct(f(r)["in_time"], f(r)["ticks"]))
    row("UDP latency p50 / p99 / p999 [µs]", lambda r: " / ".join(
        n0(f(r)["latency_us"][k]) for k in ("p50", "p99", "p999")))  # fmt: skip
    row("UDP echo baseline p50 / p99 [µs] (same run, same priority)",
        lambda r: f"{n0(r['baseline']['p50'])} / {n0(r['baseline']['p99'])}")  # fmt: skip
    row("serve's own time per measurement p50 / p99 [µs]", lambda r: " / ".join(
        n0(f(r)["serve_latency_us"][k]) for k in ("p50", "p99")))  # fmt: skip
    row("achieved rate [Hz]; first / last tenth of the run; relative drift", lambda r: (
        f"{num(f(r)['rate_hz'], '.4f')}; {num(f(r)['drift']['first_hz'], '.4f')} / "
        f"{num(f(r)['drift']['last_hz'], '.4f')}; {sci(f(r)['drift']['relative'])}"))  # fmt: skip
    row("ticks the device itself started more than a tick late (overruns)",
        lambda r: n0(f(r)["overruns"]))  # fmt: skip
    row("serve's resident memory after 5 s / at the end / peak [MB]", lambda r: " / ".join(
        f"{f(r)['serve_rss_mb'][k]:.1f}" for k in ("after_5s", "end", "peak")))  # fmt: skip
    lsl_row("LSL: ticks answered in time (run of …)", lambda r: (
        f"{pct(f(r)['in_time'], f(r)['ticks'])} ({r['duration_s']:g} s)"))  # fmt: skip
    lsl_row("LSL latency p50 / p99 / p999 [µs]", lambda r: " / ".join(
        n0(f(r)["latency_us"][k]) for k in ("p50", "p99", "p999")))  # fmt: skip
    row("measured", where)
    lines = [head + " |", "|---|" + "---:|" * len(udp)]
    lines += [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]
    lines += ["", f"Machine: {machine_line(udp)}. \"In time\": the answer arrived within 90 % "
              "of the tick.", ""]  # fmt: skip
    for r in udp:
        fr = f(r)
        ok_t = fr["in_time"] / fr["ticks"] >= IN_TIME_TARGET
        ok_p = fr["latency_us"]["p99"] <= P99_TARGET_US
        text = (
            f"- UDP, {column_name(r)}: {pct(fr['in_time'], fr['ticks'])} of the ticks in time "
            f"(target ≥ {100 * IN_TIME_TARGET:.0f} %: {met(ok_t)}), p99 "
            f"{n0(fr['latency_us']['p99'])} µs (target ≤ {n0(P99_TARGET_US)} µs: {met(ok_p)})"
        )
        drift = fr["drift"]["relative"]
        if r["duration_s"] >= DRIFT_RUN_S:
            steady = drift is not None and abs(drift) <= DRIFT_TARGET
            text += (
                f", relative drift over {r['duration_s']:g} s {sci(drift)} (target |drift| ≤ "
                f"{sci(DRIFT_TARGET)} over {DRIFT_RUN_S:g} s: {met(steady)})"
            )
        else:
            text += (
                f"; relative drift {sci(drift)} over {r['duration_s']:g} s (the target is over "
                f"{DRIFT_RUN_S:g} s: `--duration {DRIFT_RUN_S:g}`)"
            )
        growth = fr["serve_rss_mb"]["end"] - fr["serve_rss_mb"]["after_5s"]
        text += f"; serve's memory changed by {signed(growth, 1)} MB from 5 s to the end."
        lines.append(text)
        run = lsl_of(r)
        if run is not None:
            lo = run["figures"]
            d50 = lo["latency_us"]["p50"] - fr["latency_us"]["p50"]
            d99 = lo["latency_us"]["p99"] - fr["latency_us"]["p99"]
            lines.append(
                f"- LSL, {column_name(run)}: {pct(lo['in_time'], lo['ticks'])} of the ticks in "
                f"time; latency p50 {signed(d50, 0)} µs and p99 {signed(d99, 0)} µs against UDP; "
                f"{where(run)}."
            )
    imported = [r["import_rss_mb"] for r in udp if "import_rss_mb" in r]
    if imported:
        lines.append(
            f"- A Python process that only ran `import pinfollow` holds {imported[0]:.0f} MB "
            "of that memory."
        )
    return "\n".join(lines)


def flood_block(runs: list[dict]) -> str:
    """One flood rate: alone and beside the flood, one column per priority."""
    r0 = runs[0]
    title = f"{r0['rate_hz']:g} Hz, {r0['duration_s']:g} s, `configs/experiment_3link.yaml`"
    cols = [(r, side) for r in runs for side in ("alone", "flood")]
    label = lambda r, side: (  # noqa: E731
        ("alone" if side == "alone" else f"beside {n0(r['flood_rate'])} datagrams/s")
        + ("" if len(runs) == 1 else f" ({column_name(r).split(',')[0]})")
    )
    fig = lambda r, side: r["figures"][side]  # noqa: E731
    rows = [
        ("ticks answered in time", lambda r, s: pct(fig(r, s)["in_time"], fig(r, s)["ticks"])),
        ("ticks dropped (never answered)", lambda r, s: n0(fig(r, s)["dropped"])),
        ("achieved rate [Hz]", lambda r, s: f"{fig(r, s)['rate_hz']:.2f}"),
        ("latency p50 / p99 / p999 [µs]", lambda r, s: " / ".join(
            n0(fig(r, s)["latency_us"][k]) for k in ("p50", "p99", "p999"))),
        ("ticks the device itself started more than a tick late (overruns)",
         lambda r, s: n0(fig(r, s)["overruns"])),
        ("serve's own time per measurement p50 / p99 [µs]", lambda r, s: " / ".join(
            n0(fig(r, s)["serve_latency_us"][k]) for k in ("p50", "p99"))),
        ("the flood's datagrams serve read (the kernel dropped the rest)",
         lambda r, s: n0(fig(r, s)["serve_rejected"]) if s == "flood" else ""),
        ("serve's resident memory after 5 s / at the end [MB]", lambda r, s: " / ".join(
            f"{fig(r, s)['serve_rss_mb'][k]:.1f}" for k in ("after_5s", "end"))),
    ]  # fmt: skip
    lines = [
        f"| {title} | " + " | ".join(label(r, s) for r, s in cols) + " |",
        "|---|" + "---:|" * len(cols),
    ]
    lines += [
        f"| {name} | " + " | ".join(cell(r, s) for r, s in cols) + " |" for name, cell in rows
    ]
    lines += ["", f"Machine: {machine_line(runs)}. The flood's sender, the device and serve share "
              "its cores.", ""]  # fmt: skip
    for r in runs:
        a, f = fig(r, "alone"), fig(r, "flood")
        late = f["ticks"] - f["in_time"]
        dropped = a["dropped"] + f["dropped"]
        growth = max(abs(x["serve_rss_mb"]["end"] - x["serve_rss_mb"]["after_5s"]) for x in (a, f))
        text = f"- {where(r)[0].upper()}{where(r)[1:]}: " + (
            "no tick was dropped" if dropped == 0 else f"{n0(dropped)} ticks were dropped"
        )
        text += (
            f"; serve's memory moved by at most {growth:.1f} MB from 5 s to the end of a run; "
            f"beside the flood {pct(f['in_time'], f['ticks'])} of the ticks were in time "
            f"({pct(a['in_time'], a['ticks'])} alone)"
        )
        if late:
            text += (
                f", and of its {n0(late)} ticks not answered in time up to "
                f"{n0(min(late, f['overruns']))} were ticks the device itself started more than "
                "a tick late"
            )
        if min(a["rate_hz"], f["rate_hz"]) < 0.99 * a["target_rate_hz"]:
            text += (
                f"; the device itself kept {a['rate_hz']:.0f} Hz alone and {f['rate_hz']:.0f} Hz "
                f"beside the flood, of its {a['target_rate_hz']:g} Hz"
            )
        lines.append(text + ".")
    return "\n".join(lines)


def configs_block(saved: dict) -> str:
    """The metrics of whole schedules beside `pinfollow run`."""
    runs = runs_of(saved, "configs")
    lines = [
        "| config | rate | targets reached | ticks in time | largest metric difference to "
        "`pinfollow run` | … with every answer in time |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    notes = []
    for run in runs:
        for c in run["figures"]:
            name = Path(c["config"]).stem
            lines.append(
                f"| `{c['config']}` ({c['schedule_s']:g} s, {CONFIG_NOTES.get(name, name)}) "
                f"| {c['rate_hz']:g} Hz | {c['reached']} / {c['targets']} "
                f"| {c['in_time']} / {c['ticks']} "
                f"| {100 * c['worst_relative']:.2f} % (`{c['worst_metric']}`) "
                f"| {100 * c['worst_relative_in_time']:.2f} % |"
            )
            ok = c["reached"] == c["targets"] and c["worst_relative"] <= METRICS_WITHIN
            notes.append(
                f"- `{name}`: {c['reached']} of {c['targets']} targets reached, metrics within "
                f"{100 * c['worst_relative']:.2f} % of `pinfollow run` (target: every target "
                f"reached, within {100 * METRICS_WITHIN:.0f} %: {met(ok)})."
            )
        notes.append(f"- Measured on {machine_line(runs)}; {where(run)}.")
    return "\n".join([*lines, "", *notes])


def blocks(saved: dict) -> dict[str, str]:
    """The blocks of docs/bridge.md (scripts/docblocks.py), from the saved runs."""
    out: dict[str, str] = {}
    if runs_of(saved, "udp"):
        out["timing"] = timing_block(saved)
    floods: dict[float, list[dict]] = {}
    for r in runs_of(saved, "flood"):
        floods.setdefault(r["rate_hz"], []).append(r)
    for rate, runs in sorted(floods.items()):
        out[f"flood_{rate:g}hz"] = flood_block(runs)
    if runs_of(saved, "configs"):
        out["configs"] = configs_block(saved)
    return out


def fifo_allowed() -> bool:
    """Whether this user may run a process with SCHED_FIFO (root, CAP_SYS_NICE, rtprio)."""
    code = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


def machine() -> dict[str, object]:
    """The machine the runs measured (scripts/benchmachine.py) and how serve's kernels load."""
    import benchmachine

    from pinfollow.fast import kernels

    kernels.load()  # as they load in serve (the on-disk cache is shared)
    return {
        "cpu": benchmachine.cpu_model(),
        "cores": os.cpu_count(),
        **benchmachine.versions(),
        "kernels": kernels.status(),
    }


def run_record(part: str, rate: float | None, duration: float | None, load_before: tuple,
               figures: object, **extra: object) -> dict:  # fmt: skip
    """One saved run: its figures and what they were measured on."""
    return {
        "part": part,
        "rate_hz": rate,
        "duration_s": duration,
        "priority": "realtime" if REALTIME else "normal",
        "command": " ".join(["python", "scripts/bench_bridge.py", *sys.argv[1:]]),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),  # the part's end
        "load_before": list(load_before),
        "load_after": list(os.getloadavg()),
        "machine": MACHINE,
        "figures": figures,
        **extra,
    }


MACHINE: dict[str, object] = {}


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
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
    ap.add_argument("--save", metavar="FILE", help="add the runs' figures to FILE (JSON)")
    ap.add_argument("--realtime", action="store_true", help="run serve and device with --realtime")
    ap.add_argument("--from", dest="saved", metavar="FILE", help="report saved runs (--save)")
    ap.add_argument("--blocks", metavar="DIR", help="with --from: docs/bridge.md's blocks as JSON")
    args = ap.parse_args()
    if args.saved:
        rendered = blocks(load_saved(Path(args.saved)))
        if args.blocks:
            print(json.dumps(rendered, ensure_ascii=False))
        else:
            print("\n\n".join(f"## {name}\n\n{text}" for name, text in rendered.items()))
        return 0
    if args.blocks:
        ap.error("--blocks renders saved runs: give --from FILE")
    if args.realtime:
        if not fifo_allowed():
            ap.error("--realtime: SCHED_FIFO is refused here (needs root, CAP_SYS_NICE or rtprio)")
        REALTIME.append("--realtime")
    if args.save:
        MACHINE.update(machine())
    parts = args.only or ["udp", "lsl", "flood", "configs"]
    runs: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp_p = Path(tmp)
        if "udp" in parts:
            load = os.getloadavg()
            sizes = (32 + 8 * 3, 32 + 8 * 4)
            base = echo_baseline(args.rate, min(args.duration, 20.0), *sizes)
            dev, srv, samples = pair(EXPERIMENT, tmp_p / "udp", "udp", args.rate, args.duration)
            fig = figures_of(dev, srv, samples)
            title = f"UDP loopback, {args.rate:g} Hz, {args.duration:g} s (experiment_3link)"
            timing_report(title, fig, base)
            imported = import_rss_mb()
            print(f"a process that only imported pinfollow: {imported:.1f} MB")
            runs.append(run_record("udp", args.rate, args.duration, load, fig,
                                   baseline=base, import_rss_mb=imported))  # fmt: skip
        if "lsl" in parts:
            load = os.getloadavg()
            d = args.lsl_duration or min(60.0, args.duration)
            dev, srv, samples = pair(EXPERIMENT, tmp_p / "lsl", "lsl", args.rate, d)
            fig = figures_of(dev, srv, samples)
            timing_report(f"LSL, {args.rate:g} Hz, {d:g} s (experiment_3link)", fig, None)
            runs.append(run_record("lsl", args.rate, d, load, fig))
        if "flood" in parts:
            load = os.getloadavg()
            d = args.flood_duration
            floods = {}
            for label, rate in (("alone", 0.0), ("flood", args.flood_rate)):
                dev, srv, samples = pair(
                    EXPERIMENT, tmp_p / f"flood-{label}", "udp", args.rate, d, rate
                )
                title = f"UDP, {args.rate:g} Hz, {d:g} s, " + (
                    "no flood" if rate == 0 else f"beside a flood of {rate:g} datagrams/s"
                )
                floods[label] = figures_of(dev, srv, samples)
                timing_report(title, floods[label], None)
                if rate:
                    print(
                        f"serve read {floods[label]['serve_rejected']} of the flood's datagrams "
                        "(the kernel dropped the rest)"
                    )
            runs.append(run_record("flood", args.rate, d, load, floods,
                                   flood_rate=args.flood_rate))  # fmt: skip
        if "configs" in parts:
            load = os.getloadavg()
            configs = [
                compare(EXPERIMENT, 50.0, tmp_p / "exp"),
                compare(HUMAN, 100.0, tmp_p / "human"),
            ]
            runs.append(run_record("configs", None, None, load, configs))
    if args.save:
        save_runs(Path(args.save), runs)
        print(f"\nsaved {len(runs)} run(s) in {args.save}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
