"""The bridge's safety classes of issue 19: real serve and device processes on 127.0.0.1.

Each class has the issue's example and a variant: a rejected measurement never becomes
a reference, HOLD echoes only accepted positions, the device refuses bad commands, a
HELLO cannot stop serve, serve runs what it loaded at start, datagrams cannot wedge or
starve a session, a full disk stops the log and not the follower.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import CONFIGS, REPO
from test_bridge_processes import (
    _NO_LSL,
    SHORT,
    Link,
    _env,
    finish,
    start_device,
    start_serve,
    stop,
    timing,
)

from pinfollow.bridge import protocol as p
from pinfollow.bridge.config import controller_of, layout_of, load_bridge_scenario

EXPERIMENT = CONFIGS / "experiment_3link.yaml"
Q0 = np.array([0.0, -2.7, 0.5235987755982988])
NS = 10_000_000  # one tick at 100 Hz [ns]


class Client:
    """A device written by hand: one UDP socket, requests answered in order."""

    def __init__(self, address: str, layout: p.Layout):
        host, port = address.rsplit(":", 1)
        self.addr = (host, int(port))
        self.layout = layout
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(10.0)

    def ask(self, data: bytes):
        self.sock.sendto(data, self.addr)
        return p.decode(self.sock.recv(4096), self.layout)

    def hello(self, session: int, rate: float = 100.0):
        return self.ask(p.encode_hello(session, 0, self.layout, rate, False))

    def measure(self, session: int, seq: int, q, stamp: int | None = None):
        stamp = seq * NS if stamp is None else stamp
        return self.ask(p.encode_measurement(session, seq, stamp, np.asarray(q, dtype=float)))


def _layout(*overrides: str) -> p.Layout:
    return layout_of(load_bridge_scenario(EXPERIMENT, [*SHORT[1::2], *overrides]))


def _serve(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, Link]:
    link = Link("udp")
    return start_serve(link, tmp_path / "serve", "--watchdog", "60", *extra), link


def _x_of(scenario):
    model = scenario.robot.model
    data = model.createData()
    fid, rows = scenario.task.frame_id, scenario.task.axis_index

    def x(q):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid].translation[rows].copy()

    return x


# -- 1. a rejected measurement never becomes the reference of an estimate -----------------


def test_a_glitch_then_a_lost_tick_moves_nothing(tmp_path):
    """The issue's example: elbow 1.2 rad at seq 3, seq 4 lost, 0.5236 again at seq 5."""
    serve, link = _serve(tmp_path)
    lay = _layout()
    dev = Client(link.address, lay)
    assert isinstance(dev.hello(3), p.Welcome)
    for k in range(3):
        assert not dev.measure(3, k, Q0).header.flags & p.HOLD
    glitch = Q0.copy()
    glitch[2] = 1.2
    r3 = dev.measure(3, 3, glitch)
    assert r3.header.flags & p.HOLD and r3.header.flags & p.FAULT
    assert r3.qdot_F.tolist() == [0.0] and r3.q_F.tolist() == [Q0[2]]  # the accepted position
    answers = [dev.measure(3, k, Q0) for k in (5, 6, 7, 8)]
    # the estimate restarted at seq 5, as a new session would: an in-process controller
    # given seq 5, 6, 7, 8 alone answers the same, bit for bit
    scenario = load_bridge_scenario(EXPERIMENT, SHORT[1::2], rate_hz=100.0)
    c = controller_of(scenario)
    c.reset()
    x = _x_of(scenario)
    prev = None
    for k, reply in zip((5, 6, 7, 8), answers, strict=True):
        dt = NS * 1e-9 if prev is None else (k * NS - prev) * 1e-9
        xdot = None if prev is None else (x(Q0) - x(Q0)) / dt
        u = c.step(Q0, xdot, dt)
        assert reply.qdot_F.tolist() == u.tolist() and reply.v_F.tolist() == c.v_F.tolist(), k
        assert not reply.header.flags & p.HOLD
        prev = k * NS
    assert answers[0].header.flags & p.RESET
    moved = sum(abs(float(r.qdot_F[0])) for r in answers) * 0.01
    assert moved < 1e-3  # [rad]; before the fix: about 0.11 rad from one glitch
    stop(serve)
    st = timing(tmp_path / "serve")
    assert st["guard_stops"] == 1 and st["dropped"] == 1


def test_a_fault_the_guard_rides_out_leaves_the_reference_at_the_last_accepted(tmp_path):
    """Variant: the guard tolerates faults; a 50 rad elbow, then NaN, then motion again."""
    over = ["guard.max_consecutive_faults=3", "guard.range_tolerance=0.1"]
    serve, link = _serve(tmp_path, *[a for o in over for a in ("--set", o)])
    lay = _layout(*over)
    dev = Client(link.address, lay)
    assert isinstance(dev.hello(4), p.Welcome)
    for k in range(3):
        dev.measure(4, k, Q0)
    wild = Q0.copy()
    wild[2] = 50.0
    r3 = dev.measure(4, 3, wild)
    assert r3.header.flags & p.HOLD and r3.header.flags & p.FAULT
    assert r3.q_F.tolist() == [Q0[2]]  # never 50.0
    r4 = dev.measure(4, 4, [0.0, np.nan, 0.5])
    assert r4.header.flags & p.HOLD and r4.q_F.tolist() == [Q0[2]]
    q5 = Q0 + np.array([2e-3, -1e-3, 0.0])
    r5 = dev.measure(4, 5, q5)
    assert not r5.header.flags & p.HOLD
    # ẋ differenced from seq 2, the last accepted measurement, over 30 ms
    scenario = load_bridge_scenario(EXPERIMENT, [*SHORT[1::2], *over], rate_hz=100.0)
    c = controller_of(scenario)
    c.reset()
    x = _x_of(scenario)
    c.step(Q0, None, NS * 1e-9)
    c.step(Q0, (x(Q0) - x(Q0)) / (NS * 1e-9), NS * 1e-9)
    c.step(Q0, (x(Q0) - x(Q0)) / (NS * 1e-9), NS * 1e-9)
    dt = (5 * NS - 2 * NS) * 1e-9
    u = c.step(q5, (x(q5) - x(Q0)) / dt, dt)
    np.testing.assert_allclose(r5.v_F, c.v_F, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r5.qdot_F, u, rtol=1e-12, atol=1e-15)
    assert r5.q_F[0] == pytest.approx(q5[2] + r5.qdot_F[0] * 0.01, abs=1e-15)
    stop(serve)
    assert timing(tmp_path / "serve")["guard_stops"] == 0


def test_the_bridge_refuses_a_reading_far_outside_the_limits_by_default(tmp_path):
    """The issue's example with the config as bundled: a 50 rad elbow (limits −0.1…2.6 rad),
    as the first measurement and mid-session, is a fault, never echoed as ``q_F``."""
    from pinfollow.bridge.config import BRIDGE_RANGE_TOLERANCE

    start = load_bridge_scenario(EXPERIMENT, [], rate_hz=100.0)
    assert controller_of(start).settings.range_tolerance == BRIDGE_RANGE_TOLERANCE == 0.1
    given = load_bridge_scenario(EXPERIMENT, ["guard.range_tolerance=.inf"], rate_hz=100.0)
    assert controller_of(given).settings.range_tolerance == float("inf")  # the user's choice
    serve, link = _serve(tmp_path)
    dev = Client(link.address, _layout())
    assert isinstance(dev.hello(4), p.Welcome)
    wild = Q0.copy()
    wild[2] = 50.0
    first = dev.measure(4, 0, wild)
    assert first.header.flags & p.HOLD and first.header.flags & p.FAULT
    assert first.q_F.tolist() != [50.0]
    stop(serve)
    serve, link = _serve(tmp_path)
    dev = Client(link.address, _layout())
    assert isinstance(dev.hello(4), p.Welcome)
    for k in range(3):
        assert not dev.measure(4, k, Q0).header.flags & p.FAULT
    r = dev.measure(4, 3, wild)
    assert r.header.flags & p.HOLD and r.header.flags & p.FAULT
    assert r.q_F.tolist() == [Q0[2]]  # the last accepted elbow, never 50.0
    stop(serve)


# -- 3. the device applies only valid commands --------------------------------------------


def _fake_serve(layout: p.Layout, answers, stop_event: threading.Event):
    """A serve that answers the k-th measurement with ``answers(k)`` (qdot_F, flags)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.05)

    def loop():
        while not stop_event.is_set():
            try:
                data, peer = sock.recvfrom(4096)
            except TimeoutError:
                continue
            msg = p.decode(data, layout)
            h = msg.header
            if isinstance(msg, p.Hello):
                sock.sendto(p.encode_welcome(h.session, h.stamp_ns, layout, msg.rate_hz, 1.0), peer)
            elif isinstance(msg, p.Measurement):
                qdot_F, flags = answers(h.seq)
                q_F = msg.q[layout.follower_q]
                sock.sendto(
                    p.encode_command(h.session, h.seq, h.stamp_ns, flags, np.array([qdot_F]), q_F,
                                     np.zeros(layout.m)),
                    peer,
                )  # fmt: skip
        sock.close()

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    return sock.getsockname(), thread


@pytest.mark.parametrize(
    "bad",
    [
        np.nan,
        pytest.param(np.inf, marks=pytest.mark.slow),  # the same check as nan (isfinite)
        pytest.param(-np.inf, marks=pytest.mark.slow),
        pytest.param(1e300, marks=pytest.mark.slow),  # finite but beyond the limit: as limit+
        3.0 + 1e-9,
    ],
    ids=["nan", "inf", "-inf", "1e300", "limit+"],
)
def test_the_device_refuses_commands_it_must_not_apply(tmp_path, bad):
    """A fake serve answers every other tick with a bad velocity: the device holds there."""
    lay = _layout()
    ok = 3.0  # the elbow's velocity limit exactly: applied
    done = threading.Event()
    addr, thread = _fake_serve(lay, lambda k: (bad if k % 2 else ok * (-1) ** (k // 2), 0), done)
    link = Link("udp")
    link.address = f"{addr[0]}:{addr[1]}"
    dev = start_device(link, tmp_path / "device", "--duration", "1", "--rate", "50",
                       "--timeout", "15")  # fmt: skip
    code, _, err = finish(dev)
    done.set()
    thread.join()
    assert code == 0, err
    t = timing(tmp_path / "device")
    text = (tmp_path / "device" / "trajectory.csv").read_text().splitlines()
    cols = text[0].split(",")
    rows = np.loadtxt(text[1:], delimiter=",", ndmin=2)
    qdot = rows[:, cols.index("qdot.elbow")]
    q = rows[:, cols.index("q.elbow")]
    assert np.isfinite(q).all() and np.abs(qdot).max() <= 3.0
    answered = np.isfinite(rows[:, cols.index("bridge.latency_us")])
    odd = answered & (np.arange(len(rows)) % 2 == 1)
    assert np.all(qdot[odd] == 0.0) and np.all(rows[odd, cols.index("bridge.held")] == 1)
    even = answered & (np.arange(len(rows)) % 2 == 0)
    assert np.all(np.abs(qdot[even]) == 3.0)
    assert t["invalid_commands"] == int(odd.sum()) > 10
    assert "command not applied" in err


# -- 4, 5. a HELLO never ends serve; serve runs what it loaded ----------------------------


def test_a_hello_serve_cannot_run_is_refused_and_serve_goes_on(tmp_path):
    """The issue's example (10 kHz with a 1500 s schedule) and the config file removed."""
    config = tmp_path / "cfg" / "configs" / "experiment_3link.yaml"
    shutil.copytree(REPO / "configs", config.parent)
    shutil.copytree(REPO / "urdf", config.parent.parent / "urdf")
    link = Link("udp")
    cmd = [sys.executable, "-m", "pinfollow", "serve", str(config), "--bind", "127.0.0.1:0",
           "--set", "simulation.duration=1500", "--watchdog", "0.2",
           "--out", str(tmp_path / "s")]  # fmt: skip
    serve = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=_env())  # fmt: skip
    line = serve.stdout.readline()
    link.address = line.split()[4]
    lay = layout_of(load_bridge_scenario(config, []))
    dev = Client(link.address, lay)
    fast = dev.hello(10, rate=10_000.0)
    assert isinstance(fast, p.Welcome) and fast.rate_hz == 10_000.0
    assert not dev.measure(10, 0, Q0, stamp=0).header.flags & p.HOLD
    dev.sock.sendto(p.encode_bye(10, 1, 0), dev.addr)
    config.unlink()  # a new rate needs nothing from disk
    (config.parent.parent / "urdf" / "sagittal_arm.urdf").unlink()
    time.sleep(0.1)
    again = dev.hello(11, rate=80.0)
    assert isinstance(again, p.Welcome) and again.layout_hash == lay.hash
    assert not dev.measure(11, 0, Q0, stamp=0).header.flags & p.HOLD
    dev.sock.sendto(p.encode_bye(11, 1, 0), dev.addr)
    time.sleep(0.1)
    for rate in (float("nan"), 0.5, 1e9):  # refused: a REJECT, never the end of serve
        reply = dev.hello(12, rate=rate)
        assert isinstance(reply, p.Reject) and reply.reason == p.RejectReason.RATE
        time.sleep(0.06)
    assert serve.poll() is None
    code, _, err = stop(serve)
    assert code == 0, err
    st = timing(tmp_path / "s")
    assert st["sessions"] == 2 and st["hellos_refused"] == {"rate": 3}


def test_an_edited_urdf_does_not_change_what_serve_runs(tmp_path):
    """serve answers at a new rate with the arm it loaded, not the one on disk now."""
    config = tmp_path / "cfg" / "configs" / "experiment_3link.yaml"
    shutil.copytree(REPO / "configs", config.parent)
    shutil.copytree(REPO / "urdf", config.parent.parent / "urdf")
    urdf = config.parent.parent / "urdf" / "sagittal_arm.urdf"
    original = load_bridge_scenario(config, SHORT[1::2], rate_hz=80.0)
    link = Link("udp")
    cmd = [sys.executable, "-m", "pinfollow", "serve", str(config), *SHORT, "--bind",
           "127.0.0.1:0", "--watchdog", "60", "--out", str(tmp_path / "s")]  # fmt: skip
    serve = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=_env())  # fmt: skip
    link.address = serve.stdout.readline().split()[4]
    text = urdf.read_text()
    edited = text.replace('xyz="0 0 0.6"', 'xyz="0 0 0.9"')
    assert edited != text
    urdf.write_text(edited)
    changed = load_bridge_scenario(config, SHORT[1::2], rate_hz=80.0)
    lay = layout_of(original)
    dev = Client(link.address, lay)
    assert isinstance(dev.hello(21, rate=80.0), p.Welcome)
    q1 = Q0 + np.array([1e-3, -2e-3, 0.0])
    ns = 12_500_000
    dev.measure(21, 0, Q0, stamp=0)
    reply = dev.measure(21, 1, q1, stamp=ns)
    expected = {}
    for name, s in (("original", original), ("edited", changed)):
        c = controller_of(s)
        c.reset()
        x = _x_of(s)
        c.step(Q0, None, 1 / 80.0)
        dt = ns * 1e-9
        c.step(q1, (x(q1) - x(Q0)) / dt, dt)
        expected[name] = c.v_F.copy()
    np.testing.assert_allclose(reply.v_F, expected["original"], rtol=1e-12, atol=1e-15)
    assert np.abs(expected["edited"] - expected["original"]).max() > 1e-6
    code, _, err = stop(serve)
    assert code == 0, err


def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def test_hellos_at_ever_new_rates_keep_serve_s_memory_bounded(tmp_path):
    serve, link = _serve(tmp_path)
    lay = _layout()
    dev = Client(link.address, lay)

    def sessions(first: int, n: int) -> None:
        for i in range(first, first + n):
            assert isinstance(dev.hello(1000 + i, rate=100.0 + i), p.Welcome)
            dev.sock.sendto(p.encode_bye(1000 + i, 0, 0), dev.addr)

    sessions(0, 20)
    before = _rss_kb(serve.pid)
    sessions(20, 300)
    after = _rss_kb(serve.pid)
    code, _, err = stop(serve)
    assert code == 0, err
    assert timing(tmp_path / "serve")["sessions"] == 320
    assert after - before < 8_000  # [kB]; unbounded, 300 controllers took about 60 MB


# -- 6. datagrams cannot wedge or starve a session ----------------------------------------


def test_an_absurd_seq_jump_is_refused_and_the_session_goes_on(tmp_path):
    """The issue's example: seq 2**64 - 1 from the device's own address."""
    serve, link = _serve(tmp_path)
    lay = _layout()
    dev = Client(link.address, lay)
    assert isinstance(dev.hello(6), p.Welcome)
    for k in range(3):
        dev.measure(6, k, Q0)
    wild = dev.measure(6, 2**64 - 1, Q0, stamp=3 * NS)
    assert wild.header.flags & p.HOLD and wild.header.flags & p.STALE
    for k in (3, 4, 5):
        reply = dev.measure(6, k, Q0)
        assert reply.header.seq == k and not reply.header.flags & p.HOLD
    code, _, err = stop(serve)
    assert code == 0, err
    st = timing(tmp_path / "serve")
    assert st["rejected"]["seq_jump"] == 1 and st["dropped"] == 0
    assert st["link_losses"] == 0


def test_after_a_link_loss_any_seq_resumes_the_session(tmp_path):
    """Variant: a device that restarted its count (or jumped) after its link was lost."""
    link = Link("udp")
    serve = start_serve(link, tmp_path / "serve", "--watchdog", "0.2")
    lay = _layout()
    dev = Client(link.address, lay)
    assert isinstance(dev.hello(7), p.Welcome)
    for k in range(100, 103):
        dev.measure(7, k, Q0)
    time.sleep(0.5)  # the link is lost
    back = dev.measure(7, 0, Q0, stamp=200 * NS)
    assert not back.header.flags & p.HOLD and back.header.flags & p.RESET
    far = dev.measure(7, 1, Q0, stamp=201 * NS)
    assert not far.header.flags & p.HOLD
    code, _, err = stop(serve)
    assert code == 0, err
    st = timing(tmp_path / "serve")
    assert st["link_losses"] == 1 and st["dropped"] == 0 and "seq_jump" not in st["rejected"]


#: Linux's SO_TIMESTAMPNS (Python names it only on some builds).
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)


def _stamp_ns(sock: socket.socket) -> int:
    """Kernel receive time [ns] of the next datagram on ``sock`` (SO_TIMESTAMPNS)."""
    _, anc, _, _ = sock.recvmsg(4096, socket.CMSG_SPACE(16))
    for level, kind, data in anc:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
            sec, nsec = np.frombuffer(data[:16], dtype=np.int64)
            return int(sec) * 1_000_000_000 + int(nsec)
    raise AssertionError("no timestamp")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the session socket is Linux's")
def test_the_session_s_measurement_is_answered_before_a_queued_flood(tmp_path):
    """1000 foreign datagrams queued before the device's measurement: it is handled first."""
    serve, link = _serve(tmp_path)
    lay = _layout()
    dev = Client(link.address, lay)
    assert isinstance(dev.hello(8), p.Welcome)
    dev.measure(8, 0, Q0)
    flood = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    flood.bind(("127.0.0.1", 0))
    for s in (dev.sock, flood):
        s.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    foreign = p.encode_measurement(99, 0, 0, Q0)  # a session serve does not know: REJECT
    os.kill(serve.pid, signal.SIGSTOP)
    try:
        for _ in range(1000):
            flood.sendto(foreign, dev.addr)
        dev.sock.sendto(p.encode_measurement(8, 1, NS, Q0), dev.addr)
    finally:
        os.kill(serve.pid, signal.SIGCONT)
    flood.settimeout(10.0)
    t_command = _stamp_ns(dev.sock)
    t_reject = _stamp_ns(flood)
    assert t_command < t_reject  # the device's answer left before any answer to the flood
    code, _, err = stop(serve)
    assert code == 0, err


# -- 7. a full disk stops the log, not the follower ---------------------------------------


def test_a_disk_that_fills_mid_session_does_not_stop_the_follower(tmp_path, small_disk):
    """The log's second chunk (rows 1024-2047) meets a full disk at 10.2 s: serve goes on."""
    filler = small_disk / "filler"
    filler.write_bytes(bytes(200 * 1024))  # about 50 kB left: the first chunk of rows fails
    link = Link("udp")
    serve = start_serve(link, small_disk / "serve", "--watchdog", "1")
    device = start_device(link, tmp_path / "device", "--duration", "12", "--rate", "200")
    code, _, err = finish(device, timeout=120)
    assert code == 0, err
    assert serve.poll() is None  # still serving after the disk filled
    filler.unlink()
    s_code, _, s_err = stop(serve)
    said = s_err.split("cannot be written")[0]
    assert "trajectory.csv cannot be written" in s_err and "keeps serving" in s_err, s_err
    assert "Traceback" not in said and "ended by the device" not in said
    text = (tmp_path / "device" / "trajectory.csv").read_text().splitlines()
    cols = text[0].split(",")
    rows = np.loadtxt(text[1:], delimiter=",", ndmin=2)
    after = rows[rows[:, cols.index("t")] > 10.5]  # after serve met the full disk
    assert len(after) > 0 and (after[:, cols.index("bridge.held")] == 0).sum() > 0.5 * len(after)
    assert timing(tmp_path / "device")["serve_byes"] == 0  # serve never stopped its service
    # at the end serve writes what it can (the space freed meanwhile): the rows it logged,
    # metrics.json, timing.json and config.yaml, in a folder marked as not a whole run
    kept = small_disk / "serve"
    assert {"metrics.json", "timing.json", "config.yaml"} <= {f.name for f in kept.iterdir()}, (
        sorted(f.name for f in kept.iterdir()),
        s_err,
    )
    assert timing(kept)["sessions"] == 1
    assert s_code == 2 and "Traceback" not in s_err, s_err


# -- issue 23: what the commands say --------------------------------------------------


def test_the_device_prints_its_progress_during_the_session(tmp_path):
    link = Link("udp")
    serve = start_serve(link, tmp_path / "serve")
    device = start_device(link, tmp_path / "device", "--duration", "6")
    code, _, err = finish(device)
    stop(serve)
    assert code == 0, err
    lines = [x for x in err.splitlines() if " / 6.0 s: " in x]
    assert lines and lines[0].startswith("device: 5.0 / 6.0 s: 500 ticks, "), err
    assert "answered in time" in lines[0] and "held" in lines[0]


@pytest.mark.skipif(_NO_LSL is not None, reason=_NO_LSL or "")
def test_serve_says_where_it_listens_once_per_transport(tmp_path):
    link = Link("lsl")
    cmd = [sys.executable, "-m", "pinfollow", "serve", str(EXPERIMENT), "--transport", "lsl",
           "--lsl-name", link.name, "--duration", "0.5", "--out", str(tmp_path / "s2")]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=120).stdout
    line = out.splitlines()[0]
    assert line.startswith(
        f"serve: listening on LSL streams {link.name}-measurement / {link.name}-command for "
    ), line
    assert "lsl LSL" not in line
