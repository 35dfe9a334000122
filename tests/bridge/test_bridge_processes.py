"""serve and device as separate processes on 127.0.0.1, over UDP and LSL.

No timing thresholds: the machine may be loaded, so a tick may be late; the tests check
what must hold whatever the timing (counts that add up, targets reached, the follower
held, the watchdog's reset, hostile datagrams counted and harmless).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIGS, REPO

from pinfollow import Trajectory
from pinfollow.bridge import protocol as p
from pinfollow.bridge.config import layout_of, load_bridge_scenario

EXPERIMENT = CONFIGS / "experiment_3link.yaml"
#: Two targets, 2.5 s each: the simulated participant reaches each within about 2 s.
SHORT = ["--set", "task.targets=[[0.33, 0.7], [0.41, 0.6]]", "--set", "task.target_duration=2.5"]
RATE = "100"


def _lsl_loads() -> str | None:
    try:
        from pinfollow.bridge.lsl import load_pylsl

        load_pylsl().local_clock()  # liblsl configured as serve and device configure it
    except Exception as exc:  # noqa: BLE001 (any failure to load liblsl)
        return f"pylsl cannot load liblsl: {exc}"
    return None


_NO_LSL = _lsl_loads()
TRANSPORTS = [
    "udp",
    pytest.param("lsl", marks=pytest.mark.skipif(_NO_LSL is not None, reason=_NO_LSL or "")),
]
#: The same, with LSL left to the slow suite (a fault the transport does not change).
TRANSPORTS_LSL_SLOW = [
    "udp",
    pytest.param(
        "lsl",
        marks=[pytest.mark.slow, pytest.mark.skipif(_NO_LSL is not None, reason=_NO_LSL or "")],
    ),
]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


class Link:
    """The arguments that put a serve and its devices on one transport."""

    def __init__(self, transport: str):
        self.transport = transport
        self.name = f"pftest-{uuid.uuid4().hex[:8]}"
        self.address: str | None = None

    def serve_args(self) -> list[str]:
        if self.transport == "udp":
            return ["--bind", "127.0.0.1:0"]
        return ["--transport", "lsl", "--lsl-name", self.name]

    def device_args(self) -> list[str]:
        if self.transport == "udp":
            assert self.address is not None
            return ["--connect", self.address]
        return ["--transport", "lsl", "--lsl-name", self.name]


def start_serve(link: Link, out: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "pinfollow", "serve", str(EXPERIMENT), *SHORT, *link.serve_args()]
    proc = subprocess.Popen(
        [*cmd, "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    line = proc.stdout.readline()  # "serve: listening on udp 127.0.0.1:PORT for ..."
    assert line.startswith("serve: listening on"), line + proc.stderr.read()
    if link.transport == "udp":
        link.address = line.split()[4]
    return proc


def start_device(link: Link, out: Path, *extra: str) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "pinfollow",
        "device",
        str(EXPERIMENT),
        *SHORT,
        *link.device_args(),
    ]
    return subprocess.Popen(
        [*cmd, "--rate", RATE, "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )


def wait_connected(proc: subprocess.Popen) -> None:
    """Read the device's stderr until it says it is connected."""
    for line in proc.stderr:
        if "connected to" in line:
            return
    raise AssertionError(f"the device never connected; exit {proc.wait()}")


def finish(proc: subprocess.Popen, timeout: float = 60) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def stop(proc: subprocess.Popen) -> tuple[int, str, str]:
    proc.send_signal(signal.SIGTERM)
    return finish(proc)


def table(run: Path) -> tuple[list[str], np.ndarray]:
    text = (run / "trajectory.csv").read_text().splitlines()
    return text[0].split(","), np.loadtxt(text[1:], delimiter=",", ndmin=2)


def timing(run: Path) -> dict:
    return json.loads((run / "timing.json").read_text())


def check_device_counts(run: Path) -> dict:
    t = timing(run)
    cols, rows = table(run)
    c = {n: i for i, n in enumerate(cols)}
    assert t["ticks"] == len(rows) == t["sent"]
    assert t["received"] + t["dropped"] == t["sent"]
    assert 0 <= t["late"] <= t["received"]
    in_time = np.isfinite(rows[:, c["bridge.latency_us"]])
    assert t["in_time"] == t["received"] - t["late"] == int(in_time.sum())
    assert t["held"] == int(rows[:, c["bridge.held"]].sum())
    assert set(json.loads((run / "metrics.json").read_text())) >= {"final_error", "distance_error"}
    return t


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_connection_reaches_the_targets_and_its_counts_add_up(tmp_path, transport):
    link = Link(transport)
    serve = start_serve(link, tmp_path / "serve")
    device = start_device(link, tmp_path / "device")
    code, out, err = finish(device)
    assert code == 0, err
    assert "wrote" in out
    s_code, _, s_err = stop(serve)
    assert s_code == 0, s_err

    dev = tmp_path / "device"
    t = check_device_counts(dev)
    cols, rows = table(dev)
    c = {n: i for i, n in enumerate(cols)}
    e = np.hypot(rows[:, c["x.x"]] - rows[:, c["xd.x"]], rows[:, c["x.z"]] - rows[:, c["xd.z"]])
    hold_end = [int(round(2.5 * 100)) - 1, len(rows) - 1]  # the last tick of each target
    assert all(e[k] < 0.02 for k in hold_end), e[hold_end]
    metrics = json.loads((dev / "metrics.json").read_text())
    assert metrics["final_error"] < 0.02
    # the log is a run's: it reads back as a Trajectory and the run's metrics apply
    expected = Trajectory.read_csv(dev / "trajectory.csv").metrics(n_targets=2)
    assert set(expected) == set(metrics)
    for key, value in expected.items():
        assert metrics[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key

    st = timing(tmp_path / "serve")
    assert st["sessions"] == 1 and st["received"] <= t["sent"] and t["received"] <= st["sent"]
    s_cols, s_rows = table(tmp_path / "serve")
    stale = sum(st["rejected"].get(k, 0) for k in ("duplicate", "out_of_order", "nan"))
    assert len(s_rows) == st["received"] - stale
    # serve logged what the device measured: the same q at the same ticks
    sc = {n: i for i, n in enumerate(s_cols)}
    seq = s_rows[:, sc["bridge.seq"]].astype(int)
    np.testing.assert_array_equal(s_rows[:, sc["q.hip"]], rows[seq, c["q.hip"]])
    # the command serve sent is what the device applied on the ticks it arrived in time
    ok = np.flatnonzero(rows[:, c["bridge.held"]] == 0)
    common = np.intersect1d(ok, seq)
    by_seq = dict(zip(seq.tolist(), s_rows[:, sc["cmd.elbow"]].tolist(), strict=True))
    assert np.array_equal(rows[common, c["qdot.elbow"]], [by_seq[k] for k in common])
    for run in (dev, tmp_path / "serve"):
        assert {f.name for f in run.iterdir()} == {
            "trajectory.csv", "metrics.json", "timing.json", "config.yaml"
        }  # fmt: skip


@pytest.mark.parametrize("transport", TRANSPORTS_LSL_SLOW)
def test_the_follower_holds_when_serve_is_killed(tmp_path, transport):
    link = Link(transport)
    serve = start_serve(link, tmp_path / "serve")
    device = start_device(link, tmp_path / "device", "--duration", "3")
    wait_connected(device)
    time.sleep(1.0)
    serve.kill()
    serve.wait()
    code, _, err = finish(device)
    assert code == 0, err
    check_device_counts(tmp_path / "device")
    cols, rows = table(tmp_path / "device")
    c = {n: i for i, n in enumerate(cols)}
    answered = np.flatnonzero(rows[:, c["bridge.held"]] == 0)
    assert answered.size > 0
    after = rows[answered[-1] + 1 :]
    assert len(after) > 10  # serve was killed a while before the end
    assert np.all(after[:, c["bridge.held"]] == 1)
    assert np.all(after[:, c["qdot.elbow"]] == 0.0)
    assert np.all(after[:, c["q.elbow"]] == after[0, c["q.elbow"]])  # held still
    t = timing(tmp_path / "device")
    assert t["dropped"] + t["late"] >= len(after)  # each unanswered in time


@pytest.mark.parametrize("transport", TRANSPORTS_LSL_SLOW)
def test_serve_survives_the_device_killed_and_restarted(tmp_path, transport):
    link = Link(transport)
    serve = start_serve(link, tmp_path / "serve", "--watchdog", "0.2")
    first = start_device(link, tmp_path / "first", "--duration", "30")
    wait_connected(first)
    time.sleep(1.5)
    first.kill()
    first.wait()
    second = start_device(link, tmp_path / "second", "--duration", "1.5")
    code, _, err = finish(second)
    assert code == 0, err
    assert serve.poll() is None  # still serving
    s_code, _, s_err = stop(serve)
    assert s_code == 0, s_err
    assert "link lost" in s_err
    check_device_counts(tmp_path / "second")

    st = timing(tmp_path / "serve")
    assert st["sessions"] == 2 and st["link_losses"] >= 1
    kinds = [e["event"].split()[0] for e in st["events"]]
    # in this order (a loaded machine may add a link loss and a resumption in between)
    first = kinds.index("session")
    lost = kinds.index("link", first)
    assert "session" in kinds[lost:], kinds
    cols, rows = table(tmp_path / "serve")
    c = {n: i for i, n in enumerate(cols)}
    sessions = rows[:, c["bridge.session"]]
    firsts = [int(np.flatnonzero(sessions == s)[0]) for s in dict.fromkeys(sessions.tolist())]
    assert len(firsts) == 2
    start2 = firsts[1]
    assert np.any(rows[start2 - 1, [c["vF.x"], c["vF.z"]]] != 0)  # an estimate was under way
    assert int(rows[start2, c["bridge.flags"]]) & p.RESET  # reset before the new session
    assert np.all(rows[start2, [c["vF.x"], c["vF.z"]]] == 0)  # no stale intent
    assert np.all(np.diff(rows[:, c["t"]]) > 0)


def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def test_hostile_datagrams_are_counted_and_harmless(tmp_path):
    link = Link("udp")
    serve = start_serve(link, tmp_path / "serve", "--watchdog", "60")  # no link loss here
    host, port = link.address.rsplit(":", 1)
    addr = (host, int(port))
    lay = layout_of(load_bridge_scenario(EXPERIMENT, SHORT[1::2]))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(5.0)

    def ask(data: bytes):
        sock.sendto(data, addr)
        return p.decode(sock.recv(4096), lay)

    # a measurement before any HELLO: refused
    reply = ask(p.encode_measurement(5, 0, 0, np.zeros(3)))
    assert isinstance(reply, p.Reject) and reply.reason == p.RejectReason.NO_SESSION
    time.sleep(0.06)  # REJECTs are rate-limited
    # wrong layout, then a right HELLO
    wrong = p.Layout(3, 3, 2, lay.follower_v, lay.follower_q, lay.joints, b"\0" * 8)
    reply = ask(p.encode_hello(5, 0, wrong, 100.0, False))
    assert isinstance(reply, p.Reject) and reply.reason == p.RejectReason.LAYOUT
    assert "hip 1 1 L" in reply.text
    time.sleep(0.06)
    reply = ask(p.encode_hello(5, 0, lay, 100.0, False))
    assert isinstance(reply, p.Welcome) and reply.layout_hash == lay.hash
    q = np.array([0.0, -2.7, 0.5235987755982988])
    ns = 10_000_000  # 100 Hz
    for k in range(3):
        reply = ask(p.encode_measurement(5, k, k * ns, q))
        assert isinstance(reply, p.Command) and reply.header.seq == k
        assert not reply.header.flags & p.HOLD and np.all(np.isfinite(reply.qdot_F))
    good_q_F = reply.q_F
    nan = ask(p.encode_measurement(5, 3, 3 * ns, np.array([0.0, np.nan, 0.5])))
    assert nan.header.flags & p.HOLD and nan.header.flags & p.FAULT
    assert nan.qdot_F.tolist() == [0.0] and nan.q_F.tolist() == [q[2]]  # held where it was
    dup = ask(p.encode_measurement(5, 3, 3 * ns, q))
    assert dup.header.flags & p.STALE and dup.qdot_F.tolist() == [0.0]
    old = ask(p.encode_measurement(5, 1, 1 * ns, q))
    assert old.header.flags & p.STALE and old.header.flags & p.HOLD
    assert np.all(np.isfinite(good_q_F))

    good = p.encode_measurement(5, 4, 4 * ns, q)
    hostile = {
        "truncated": [good[:20], good[:-3]],
        "oversized": [good + bytes(2000)],
        "bad_magic": [b"EVIL" + good[4:]],
        "version": [good[:4] + bytes([7]) + good[5:]],
        "unknown_type": [good[:5] + bytes([200]) + good[6:]],
        "wrong_size": [p.encode_measurement(5, 4, 4 * ns, np.zeros(5))],
    }
    for datagrams in hostile.values():
        for data in datagrams:
            sock.sendto(data, addr)
    time.sleep(0.2)
    while True:  # the REJECT of the wrong version, if any
        try:
            sock.settimeout(0.1)
            sock.recv(4096)
        except TimeoutError:
            break
    rss_before = _rss_kb(serve.pid)
    flood = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = np.random.default_rng(0)
    n_flood = 20_000
    for i in range(n_flood):
        flood.sendto(rng.bytes(int(rng.integers(0, 1600))) if i % 2 else b"PFBR" + bytes(60), addr)
    flood.close()
    sock.settimeout(5.0)
    # still answering: seq 10 comes 80 ms after the last q used (seq 2), more than the
    # guard's 5 ticks: a dt fault, answered with a HOLD (the follower reset) ...
    reply = ask(p.encode_measurement(5, 10, 10 * ns, q))
    assert isinstance(reply, p.Command) and reply.header.seq == 10
    assert reply.header.flags & p.HOLD and reply.header.flags & p.FAULT
    # ... and the next tick is followed again, from a reset estimate
    reply = ask(p.encode_measurement(5, 11, 11 * ns, q))
    assert reply.header.seq == 11 and not reply.header.flags & p.HOLD
    assert reply.header.flags & p.RESET
    rss_after = _rss_kb(serve.pid)
    sock.close()
    s_code, _, s_err = stop(serve)
    assert s_code == 0, s_err
    st = timing(tmp_path / "serve")
    rej = st["rejected"]
    assert rej["nan"] == 1 and rej["duplicate"] == 1 and rej["out_of_order"] == 1
    assert rej["foreign"] == 1
    assert st["hellos_refused"] == {"layout": 1}
    for kind, datagrams in hostile.items():
        assert rej.get(kind, 0) >= len(datagrams), kind
    flood_counted = sum(rej.values()) - 3 - 1 - sum(len(d) for d in hostile.values())
    assert 0 < flood_counted <= n_flood  # the kernel may drop some of a flood, never invent any
    assert st["dropped"] == 6  # seq 4 … 9 never came (4 was only sent broken)
    assert st["link_losses"] == 0 and st["sessions"] == 1
    assert rss_after - rss_before < 20_000  # [kB]: a flood does not grow serve's memory
    assert st["received"] == 3 + 3 + 2  # three good, NaN, duplicate, old, the last two
    assert st["guard_stops"] == 1


def test_sigterm_and_ctrl_c_end_both_sides_with_their_files(tmp_path):
    link = Link("udp")
    serve = start_serve(link, tmp_path / "serve")
    device = start_device(link, tmp_path / "device", "--duration", "60")
    wait_connected(device)
    time.sleep(0.5)
    device.send_signal(signal.SIGTERM)
    code, out, err = finish(device)
    assert code == 0, err
    t = check_device_counts(tmp_path / "device")
    assert 0 < t["ticks"] < 60 * 100
    serve.send_signal(signal.SIGINT)  # Ctrl-C
    s_code, s_out, s_err = finish(serve)
    assert s_code == 0, s_err
    for run in (tmp_path / "device", tmp_path / "serve"):
        assert {f.name for f in run.iterdir()} == {
            "trajectory.csv", "metrics.json", "timing.json", "config.yaml"
        }  # fmt: skip
    assert timing(tmp_path / "serve")["sessions"] == 1


def test_bad_arguments_exit_2_with_a_message(tmp_path, capsys):
    """Each refused before anything runs (in this process: the command line's own path)."""
    from pinfollow.cli import main

    def run(*args: str) -> subprocess.CompletedProcess:
        code = main(list(args))
        err = capsys.readouterr().err
        return subprocess.CompletedProcess(args, code, "", err)

    for args, needle in [
        (["device", str(EXPERIMENT), "--rate", "0"], "--rate"),
        (["device", str(EXPERIMENT), "--connect", "nowhere"], "HOST:PORT"),
        (["serve", str(EXPERIMENT), "--bind", "127.0.0.1:99999"], "port"),
        (["serve", str(EXPERIMENT), "--watchdog", "-1"], "--watchdog"),
        (["serve", str(EXPERIMENT), "--set", "follower.type=centralized"], "follower.type"),
        (["device", str(EXPERIMENT), "--connect", "127.0.0.1:9", "--connect-timeout", "0.3",
          "--out", str(tmp_path / "d")], "no answer from serve"),
    ]:  # fmt: skip
        res = run(*args)
        assert res.returncode == 2, (args, res.stderr)
        assert needle in res.stderr and "Traceback" not in res.stderr, res.stderr


@pytest.mark.slow  # the viewer beside serve: both are tested apart in CI
def test_serve_with_the_live_view_follows_the_same(tmp_path):
    pytest.importorskip("meshcat")
    link = Link("udp")
    serve = start_serve(link, tmp_path / "serve", "--view")
    device = start_device(link, tmp_path / "device", "--duration", "1")
    code, _, err = finish(device)
    assert code == 0, err
    s_code, _, s_err = stop(serve)
    assert s_code == 0, s_err
    assert "MeshCat viewer: http://127.0.0.1:" in s_err
    check_device_counts(tmp_path / "device")
    _, rows = table(tmp_path / "serve")
    assert 0 < len(rows) <= timing(tmp_path / "serve")["received"]


def test_serve_observes_differenced_positions_or_the_sent_velocities(tmp_path):
    """Eq. 6 line 3 on what serve observes, checked against an independent computation."""
    import pinocchio as pin

    link = Link("udp")
    serve = start_serve(link, tmp_path / "serve", "--watchdog", "60")
    host, port = link.address.rsplit(":", 1)
    addr = (host, int(port))
    scenario = load_bridge_scenario(EXPERIMENT, SHORT[1::2], rate_hz=100.0)
    lay = layout_of(scenario)
    model = scenario.robot.model
    data = model.createData()
    fid, axes = scenario.task.frame_id, scenario.task.axis_index
    alpha, dt = (
        40.0,
        0.01,
    )  # the config's alpha; the rate of the HELLO below (not the config's 50 Hz)

    def x_of(q):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid].translation[axes].copy()

    def J_of(q):
        return pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[axes]

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(5.0)

    def ask(data_: bytes):
        sock.sendto(data_, addr)
        return p.decode(sock.recv(4096), lay)

    assert isinstance(ask(p.encode_hello(9, 0, lay, 100.0, True)), p.Welcome)
    q0 = np.array([0.0, -2.7, 0.5235987755982988])
    q1 = q0 + np.array([1e-3, -2e-3, 0.0])
    qdot2 = np.array([0.05, -0.1, 0.02])
    q2 = q1 + 1e-3
    r0 = ask(p.encode_measurement(9, 0, 0, q0))
    assert r0.header.flags & p.RESET and np.all(r0.v_F == 0)  # nothing observed yet
    assert r0.q_F[0] == pytest.approx(q0[2] + r0.qdot_F[0] * dt, abs=1e-15)
    r1 = ask(p.encode_measurement(9, 1, 10_000_000, q1))
    v1 = alpha * dt * (x_of(q1) - x_of(q0)) / dt
    np.testing.assert_allclose(r1.v_F, v1, rtol=1e-12, atol=1e-15)
    r2 = ask(p.encode_measurement(9, 2, 20_000_000, q2, qdot2))
    v2 = v1 + alpha * dt * (J_of(q2) @ qdot2 - v1)
    np.testing.assert_allclose(r2.v_F, v2, rtol=1e-12, atol=1e-15)
    assert r2.q_F[0] == pytest.approx(q2[2] + r2.qdot_F[0] * dt, abs=1e-15)
    sock.close()
    s_code, _, s_err = stop(serve)
    assert s_code == 0, s_err
    config = (tmp_path / "serve" / "config.yaml").read_text()
    assert "dt: 0.01" in config  # serve ran the config at the device's rate


@pytest.mark.skipif(_NO_LSL is not None, reason=_NO_LSL or "")
def test_hostile_lsl_streams_are_counted_and_harmless(tmp_path):
    from pinfollow.bridge import lsl as bl

    lsl = bl.load_pylsl()
    link = Link("lsl")
    serve = start_serve(link, tmp_path / "serve", "--watchdog", "60")
    lay = layout_of(load_bridge_scenario(EXPERIMENT, SHORT[1::2]))
    n = bl.HEAD + lay.nq

    def outlet(version: str, channels: int, uid: str):
        info = lsl.StreamInfo(f"{link.name}-measurement", bl.MEASUREMENT_TYPE, channels, 100.0,
                              lsl.cf_double64, uid)  # fmt: skip
        fields = {"version": version, "layout_hash": lay.hash_hex, "nq": lay.nq, "nv": lay.nv,
                  "rate": "100.0", "has_qdot": 0}  # fmt: skip
        bl._describe(info, fields, [])
        return lsl.StreamOutlet(info)

    old = outlet("9", n, "old-version")
    wide = outlet("1", n + 5, "too-many-channels")
    dev = outlet("1", n, "rogue-device")
    found = lsl.resolve_byprop("name", f"{link.name}-command", 1, 10.0)
    commands = lsl.StreamInlet(found[0])
    commands.open_stream(5.0)

    def answer(session: int, seq: int, kind: int, payload=(0.0, 0.0, 0.0)):
        dev.push_sample([session, seq, kind, 0, *payload], seq * 0.01, True)
        until = time.perf_counter() + 10.0
        while time.perf_counter() < until:
            sample, _ = commands.pull_sample(timeout=1.0)
            if sample is not None and (int(sample[0]), int(sample[1])) == (session, seq):
                if int(sample[2]) == p.MessageType.COMMAND:  # not a repeated WELCOME
                    return sample
        raise AssertionError("no answer")

    q = [0.0, -2.7, 0.5235987755982988]
    hello = None
    for _ in range(50):  # serve opens the stream within its discovery period
        dev.push_sample([7, 0, 1, 0, 0.0, 0.0, 0.0], 0.0, True)
        sample, _ = commands.pull_sample(timeout=0.2)
        if sample is not None and int(sample[0]) == 7:
            hello = sample
            break
    assert hello is not None and int(hello[2]) == p.MessageType.WELCOME
    good = answer(7, 1, p.MessageType.MEASUREMENT, q)
    assert int(good[2]) == p.MessageType.COMMAND and not int(good[3]) & p.HOLD
    nan = answer(7, 2, p.MessageType.MEASUREMENT, [0.0, float("nan"), 0.5])
    assert int(nan[3]) & p.HOLD and int(nan[3]) & p.FAULT and nan[bl.HEAD] == 0.0
    for k in range(5000):  # a flood of measurements of a session serve does not know
        dev.push_sample([99, k, 4, 0, *q], 0.0, False)
    dev.push_sample([99, 5000, 4, 0, *q], 0.0, True)
    time.sleep(1.0)
    again = answer(7, 3, p.MessageType.MEASUREMENT, q)  # serve still follows session 7
    assert int(again[1]) == 3 and not int(again[3]) & p.HOLD
    del old, wide
    s_code, _, s_err = stop(serve)
    assert s_code == 0, s_err
    st = timing(tmp_path / "serve")
    rej = st["rejected"]
    assert rej["version"] == 1 and rej["wrong_size"] == 1 and rej["nan"] == 1
    assert 0 < rej["foreign"] <= 5001
    assert st["sessions"] == 1
