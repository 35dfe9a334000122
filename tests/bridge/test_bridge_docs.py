"""docs/bridge.md, statement by statement, against a real serve on 127.0.0.1.

Each test quotes what the page says and checks serve does exactly that: the example
packets byte for byte, the header of each REJECT, WELCOME's seq, the gaps that count as
dropped and those that stop the guard, the keys of timing.json, the flags of the first
answers, what a repeated HELLO does, the size field, the guard-stop line.
"""

from __future__ import annotations

import re
import socket
import struct
import time

import numpy as np
import pinocchio as pin
import pytest
from conftest import CONFIGS, REPO
from test_bridge_processes import SHORT, Link, start_serve, stop, timing
from test_bridge_safety import NS, Q0, Client, _layout, _serve

from pinfollow.bridge import protocol as p
from pinfollow.bridge.config import layout_of, load_bridge_scenario

DOC = (REPO / "docs" / "bridge.md").read_text()
EXPERIMENT = CONFIGS / "experiment_3link.yaml"


def _hex_after(caption: str) -> bytes:
    """The bytes of the code block after ``caption`` in docs/bridge.md."""
    block = DOC.split(caption, 1)[1].split("```", 2)[1]
    return bytes.fromhex("".join(block.split()))


def test_the_example_packets_are_what_serve_sends_and_reads(tmp_path):
    lay = layout_of(load_bridge_scenario(EXPERIMENT, []))
    hello = _hex_after("HELLO at 50 Hz, device time 1 s:")
    meas = _hex_after("MEASUREMENT seq 7 at 1.14 s")
    command = _hex_after("its COMMAND, as serve answers it")
    assert hello == p.encode_hello(0x2A, 1_000_000_000, lay, 50.0, False)
    pi6 = float(np.pi / 6)
    assert meas == p.encode_measurement(0x2A, 7, 1_140_000_000, np.array([0.0, -2.7, pi6]))
    assert DOC.count(f"{pi6!r}") >= 1
    link = Link("udp")
    serve = start_serve(link, tmp_path / "s", "--watchdog", "60")
    host, port = link.address.rsplit(":", 1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(10.0)
    sock.sendto(hello, (host, int(port)))
    assert isinstance(p.decode(sock.recv(4096), lay), p.Welcome)
    sock.sendto(meas, (host, int(port)))
    assert sock.recv(4096) == command
    stop(serve)
    bye = DOC.split("BYE: `", 1)[1].split("`", 1)[0]
    assert p.encode_bye(0x2A, 9, 9)[:16] == bytes.fromhex(bye.replace(" ", ""))
    decoded = p.decode(command, lay)
    assert decoded.header.flags == p.RESET
    assert (decoded.qdot_F.tolist(), decoded.q_F.tolist(), decoded.v_F.tolist()) == (
        [0.0],
        [pi6],
        [0.0, 0.0],
    )


def test_each_reject_has_the_documented_header(tmp_path):
    """VERSION: session 0, seq 0, stamp 0; LAYOUT/RATE/BUSY: the HELLO's; NO_SESSION: the measurement's."""
    assert "VERSION — session 0, seq 0, stamp 0" in DOC
    serve, link = _serve(tmp_path)
    lay = _layout()
    dev = Client(link.address, lay)

    def rejected(data: bytes) -> p.Reject:
        reply = dev.ask(data)
        assert isinstance(reply, p.Reject)
        time.sleep(0.06)  # REJECTs are rate-limited
        return reply

    meas = p.encode_measurement(0x51, 4, 777, Q0)
    r = rejected(meas)
    assert r.reason == p.RejectReason.NO_SESSION
    assert (r.header.session, r.header.seq, r.header.stamp_ns) == (0x51, 4, 777)
    r = rejected(meas[:4] + bytes([9]) + meas[5:])
    assert r.reason == p.RejectReason.VERSION
    assert (r.header.session, r.header.seq, r.header.stamp_ns) == (0, 0, 0)
    wrong = p.Layout(3, 3, 2, lay.follower_v, lay.follower_q, lay.joints, b"\1" * 8)
    r = rejected(p.encode_hello(0x52, 888, wrong, 100.0, False))
    assert r.reason == p.RejectReason.LAYOUT
    assert (r.header.session, r.header.seq, r.header.stamp_ns) == (0x52, 0, 888)
    r = rejected(p.encode_hello(0x53, 999, lay, 20_000.0, False))
    assert r.reason == p.RejectReason.RATE
    assert (r.header.session, r.header.seq, r.header.stamp_ns) == (0x53, 0, 999)
    welcome = dev.ask(p.encode_hello(0x54, 1234, lay, 100.0, False))
    assert isinstance(welcome, p.Welcome)
    # "WELCOME: session and stamp echo the HELLO's, seq is always 0"
    assert (welcome.header.session, welcome.header.seq, welcome.header.stamp_ns) == (0x54, 0, 1234)
    dev.measure(0x54, 0, Q0)
    other = Client(link.address, lay)
    reply = other.ask(p.encode_hello(0x55, 4321, lay, 100.0, False))
    assert isinstance(reply, p.Reject) and reply.reason == p.RejectReason.BUSY
    assert (reply.header.session, reply.header.seq, reply.header.stamp_ns) == (0x55, 0, 4321)
    stop(serve)
    assert timing(tmp_path / "serve")["hellos_refused"] == {"busy": 1, "layout": 1, "rate": 1}


@pytest.mark.parametrize("missing", [4, 5])
def test_a_gap_is_dropped_and_five_missing_stop_the_guard(tmp_path, missing):
    """'a device stamping seq/rate that lost 5 or more in a row … HOLD + FAULT, the follower reset'."""
    serve, link = _serve(tmp_path)
    dev = Client(link.address, _layout())
    assert isinstance(dev.hello(0x61), p.Welcome)
    for k in range(3):
        dev.measure(0x61, k, Q0)
    after = 3 + missing
    reply = dev.measure(0x61, after, Q0)
    nxt = dev.measure(0x61, after + 1, Q0)
    if missing >= 5:
        assert reply.header.flags & p.HOLD and reply.header.flags & p.FAULT
        assert nxt.header.flags & p.RESET and not nxt.header.flags & p.HOLD
    else:
        assert not reply.header.flags & (p.HOLD | p.FAULT)
        assert not nxt.header.flags & p.RESET
    stop(serve)
    st = timing(tmp_path / "serve")
    assert st["dropped"] == missing and st["guard_stops"] == int(missing >= 5)


def test_timing_json_of_serve_has_the_documented_keys_at_its_top(tmp_path):
    serve, link = _serve(tmp_path)
    dev = Client(link.address, _layout())
    dev.hello(0x71)
    dev.measure(0x71, 0, Q0)
    stop(serve)
    st = timing(tmp_path / "serve")
    para = DOC.split("**timing.json**, serve, every key at the top level:")[1].split("\n\n")[0]
    kinds_text = para.split("(the packet kinds of")[1].split(")")[0]
    refused_text = para.split("`hellos_refused` {")[1].split("}")[0]
    keys_text = para.replace(kinds_text, "").replace(refused_text, "")
    documented = set(re.findall(r"`([a-z_0-9]+)`", keys_text)) - {"serve"}
    assert documented == set(st), documented ^ set(st)
    assert set(p.PACKET_FAULTS) <= set(re.findall(r"`([a-z_]+)`", kinds_text))
    assert set(re.findall(r"`([a-z_]+)`", refused_text)) == {"layout", "rate", "busy"}
    assert isinstance(st["hellos_refused"], dict) and isinstance(st["dropped"], int)


def test_a_nan_first_measurement_is_hold_fault_without_reset(tmp_path):
    serve, link = _serve(tmp_path)
    dev = Client(link.address, _layout())
    dev.hello(0x81)
    first = dev.measure(0x81, 0, [0.0, np.nan, 0.5])
    assert first.header.flags == p.HOLD | p.FAULT  # no RESET
    assert np.isnan(first.q_F).all()  # no accepted measurement yet
    second = dev.measure(0x81, 1, Q0)
    assert second.header.flags & p.RESET and not second.header.flags & p.HOLD
    stop(serve)


def test_with_qdot_the_first_answer_after_a_link_loss_steps_from_zero(tmp_path):
    """'the first answer after a reset already carries v_F = α·dt·J(q_k) q̇_k'."""
    link = Link("udp")
    serve = start_serve(link, tmp_path / "serve", "--watchdog", "0.2")
    lay = _layout()
    dev = Client(link.address, lay)
    assert isinstance(dev.ask(p.encode_hello(0x91, 0, lay, 100.0, True)), p.Welcome)
    qdot = np.array([0.05, -0.1, 0.02])
    for k in range(3):
        dev.ask(p.encode_measurement(0x91, k, k * NS, Q0, qdot))
    time.sleep(0.5)  # link lost: the follower reset
    reply = dev.ask(p.encode_measurement(0x91, 50, 50 * NS, Q0, qdot))
    assert reply.header.flags & p.RESET
    scenario = load_bridge_scenario(EXPERIMENT, SHORT[1::2], rate_hz=100.0)
    model = scenario.robot.model
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, Q0, scenario.task.frame_id, pin.LOCAL_WORLD_ALIGNED)
    expected = 40.0 * 0.01 * (J[scenario.task.axis_index] @ qdot)
    np.testing.assert_allclose(reply.v_F, expected, rtol=1e-12, atol=1e-15)
    assert np.abs(reply.v_F).max() > 0
    stop(serve)


def test_a_repeated_hello_mid_session_is_welcomed_without_a_reset(tmp_path):
    serve, link = _serve(tmp_path)
    lay = _layout()
    dev = Client(link.address, lay)
    dev.hello(0xA1)
    q = [Q0 + np.array([0.0, 1e-3 * k, 0.0]) for k in range(4)]
    for k in range(2):
        dev.measure(0xA1, k, q[k])
    again = dev.ask(p.encode_hello(0xA1, 5, lay, 333.0, False))  # another rate: not read again
    assert isinstance(again, p.Welcome) and again.rate_hz == 100.0
    r2 = dev.measure(0xA1, 2, q[2])
    assert not r2.header.flags & p.RESET and np.abs(r2.v_F).max() > 0
    stop(serve)
    assert timing(tmp_path / "serve")["sessions"] == 1


def test_a_size_field_smaller_than_the_datagram_is_wrong_size():
    lay = _layout()
    good = p.encode_measurement(1, 2, 3, Q0)
    smaller = good[:12] + struct.pack("<H", 16) + good[14:]
    with pytest.raises(p.PacketError) as err:
        p.decode(smaller, lay)
    assert err.value.kind == "wrong_size"
    assert "| payload size field smaller than the datagram | `wrong_size` |" in DOC


def test_the_guard_stop_line_speaks_to_an_operator(tmp_path):
    serve, link = _serve(tmp_path)
    dev = Client(link.address, _layout())
    dev.hello(0xB1)
    for k in range(3):
        dev.measure(0xB1, k, Q0)
    dev.measure(0xB1, 3, [0.0, -2.7, 1.2])  # a glitch: ẋ too fast, a guard stop
    _, _, err = stop(serve)
    line = next(x for x in err.splitlines() if "measurement fault" in x)
    assert "reset()" not in line
    assert line.endswith(
        "answered HOLD, the follower's estimate is reset and starts again from the next "
        "accepted measurement"
    )
    assert "starts again from the next accepted measurement" in DOC
