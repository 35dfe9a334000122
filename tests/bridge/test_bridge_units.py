"""The bridge's parts in one process: wire format, histogram, streamed metrics, the plant."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from conftest import CONFIGS, PAPER_3LINK
from hypothesis import given
from hypothesis import strategies as st

import pinfollow as pf
from pinfollow.bridge import protocol as p
from pinfollow.bridge.config import controller_of, layout_of, load_bridge_scenario
from pinfollow.bridge.device import Plant
from pinfollow.bridge.log import TrajectoryLog
from pinfollow.bridge.metrics import StreamMetrics
from pinfollow.bridge.timing import LatencyHistogram, NoCyclicGC, RateMeter
from pinfollow.errors import ConfigError

EXPERIMENT = CONFIGS / "experiment_3link.yaml"


@pytest.fixture(scope="module")
def layout() -> p.Layout:
    return layout_of(load_bridge_scenario(EXPERIMENT, []))


def test_header_is_32_bytes_little_endian_as_documented(layout):
    data = p.encode_measurement(0x01020304, 7, -5, np.array([1.0, 2.0, 3.0]))
    assert p.HEADER_SIZE == 32 and len(data) == 32 + 3 * 8
    assert data[:4] == b"PFBR" and data[4] == 1 and data[5] == p.MessageType.MEASUREMENT
    assert data[8:12] == bytes([4, 3, 2, 1])  # session, little-endian
    assert struct.unpack_from("<H", data, 12)[0] == 24  # payload size
    assert struct.unpack_from("<Qq", data, 16) == (7, -5)
    assert struct.unpack_from("<3d", data, 32) == (1.0, 2.0, 3.0)


def test_layout_hash_is_sha256_of_the_documented_signature(layout):
    import hashlib

    assert layout.signature == "hip 1 1 L\nshoulder 1 1 L\nelbow 1 1 F"
    assert layout.hash == hashlib.sha256(layout.signature.encode()).digest()[:8]
    assert (layout.nq, layout.nv, layout.n_fv, layout.n_fq, layout.m) == (3, 3, 1, 1, 2)


@given(
    q=st.lists(st.floats(allow_nan=False, width=64), min_size=3, max_size=3),
    seq=st.integers(0, 2**64 - 1),
    stamp=st.integers(-(2**63), 2**63 - 1),
    session=st.integers(0, 2**32 - 1),
    with_qdot=st.booleans(),
)
def test_measurement_round_trips(q, seq, stamp, session, with_qdot):
    lay = _LAYOUT
    qdot = np.array(q[::-1]) if with_qdot else None
    msg = p.decode(p.encode_measurement(session, seq, stamp, np.array(q), qdot), lay)
    assert isinstance(msg, p.Measurement)
    assert (msg.header.session, msg.header.seq, msg.header.stamp_ns) == (session, seq, stamp)
    assert msg.q.tolist() == q
    assert (msg.qdot is None) == (not with_qdot)


_LAYOUT = layout_of(load_bridge_scenario(EXPERIMENT, []))


def test_every_message_round_trips(layout):
    hello = p.decode(p.encode_hello(9, 11, layout, 1000.0, True))
    assert isinstance(hello, p.Hello) and hello.header.flags == p.HAS_QDOT
    assert (hello.nq, hello.nv, hello.rate_hz, hello.layout_hash) == (3, 3, 1000.0, layout.hash)
    welcome = p.decode(p.encode_welcome(9, 11, layout, 1000.0, 0.25))
    assert isinstance(welcome, p.Welcome)
    assert (welcome.n_fv, welcome.n_fq, welcome.m, welcome.watchdog_s) == (1, 1, 2, 0.25)
    reject = p.decode(p.encode_reject(9, 3, 11, p.RejectReason.BUSY, "busy é"))
    assert isinstance(reject, p.Reject) and (reject.reason, reject.text) == (4, "busy é")
    cmd = p.decode(
        p.encode_command(
            9, 3, 11, p.HOLD | p.FAULT, np.array([0.5]), np.array([0.1]), np.array([1.0, 2.0])
        ),
        layout,
    )
    assert isinstance(cmd, p.Command) and cmd.header.flags == p.HOLD | p.FAULT
    assert (cmd.qdot_F.tolist(), cmd.q_F.tolist(), cmd.v_F.tolist()) == ([0.5], [0.1], [1.0, 2.0])
    assert isinstance(p.decode(p.encode_bye(9, 3, 11)), p.Bye)


def test_each_kind_of_bad_datagram_is_named(layout):
    good = p.encode_measurement(1, 2, 3, np.zeros(3))
    cases = {
        "truncated": [good[:10], good[:-8] + b"", b""],
        "oversized": [good + bytes(p.MAX_PACKET)],
        "bad_magic": [b"XXXX" + good[4:]],
        "version": [good[:4] + bytes([2]) + good[5:]],
        "unknown_type": [good[:5] + bytes([99]) + good[6:]],
        "wrong_size": [
            p.encode_measurement(1, 2, 3, np.zeros(4)),  # 4 values for nq = 3
            p.encode_measurement(1, 2, 3, np.zeros(3), np.zeros(2)),  # qdot of 2 for nv = 3
            good[:12] + struct.pack("<H", 16) + good[14:-8],  # consistent but too short
        ],
    }
    for kind, datagrams in cases.items():
        for data in datagrams:
            with pytest.raises(p.PacketError) as err:
                p.decode(data, layout)
            assert err.value.kind == kind, (kind, data)


@given(st.binary(max_size=200))
def test_random_bytes_never_raise_anything_but_packet_error(data):
    try:
        p.decode(data, _LAYOUT)
    except p.PacketError as exc:
        assert exc.kind in p.PACKET_FAULTS


def test_histogram_percentiles_within_one_percent_of_numpy():
    rng = np.random.default_rng(0)
    values = rng.lognormal(mean=5.0, sigma=1.0, size=20_000)
    hist = LatencyHistogram()
    for v in values:
        hist.add(float(v))
    for q in (50, 99, 99.9):
        exact = float(np.percentile(values, q, method="inverted_cdf"))
        assert exact <= hist.percentile(q) <= exact * 1.0101
    assert hist.summary()["max"] == values.max()
    assert LatencyHistogram().summary()["p50"] != LatencyHistogram().summary()["p50"]  # nan


def test_rate_meter_of_a_perfect_clock():
    meter = RateMeter()
    for k in range(10_001):
        meter.tick(k * 1e-3)
    assert meter.rate() == pytest.approx(1000.0, rel=1e-9)
    drift = meter.drift()
    assert drift["first_hz"] == pytest.approx(1000.0, rel=1e-6)
    assert abs(drift["relative"]) < 1e-6


@pytest.mark.parametrize("config", [PAPER_3LINK, CONFIGS / "leader_singularity.yaml"])
def test_streamed_metrics_equal_the_runs(config):
    scenario = pf.load_config(config, {"simulation.duration": 20.0})
    traj = pf.simulate(scenario)
    expected = traj.metrics()
    s = StreamMetrics(
        traj.q_names,
        traj.qdot_names,
        len(scenario.targets),
        scenario.dt,
        singular_threshold=traj.info["singular_threshold"],
        stall_window=traj.info["stall_window"],
    )
    for k in range(len(traj)):
        s.add(
            traj.t[k], traj.q[k], traj.qdot[k], traj.x[k], traj.xdot[k], traj.x_d[k],
            sigma_leader=traj.extra["sigma_leader"][k], sigma_task=traj.extra["sigma_task"][k],
        )  # fmt: skip
    got = s.result()
    assert set(got) == set(expected)
    for key, value in expected.items():
        assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_the_plant_is_the_simulation_loop():
    """The device's plant driven by the follower in-process gives simulate()'s rows exactly."""
    scenario = pf.load_config(EXPERIMENT, {"simulation.duration": 6.0})
    expected = pf.simulate(scenario)
    plant = Plant(scenario)
    c = controller_of(scenario)
    c.reset()
    plant.reset()
    m, nq, nv = scenario.task.dim, scenario.robot.model.nq, scenario.robot.model.nv
    rows, xdot = [], None
    for _ in range(len(expected)):
        plant.lead()
        qdot_F = c.step(plant.q, xdot, scenario.dt, plant.qdot)
        row = plant.follow(qdot_F, c.v_F)
        a = 1 + nq + nv
        xdot = row[a + m : a + 2 * m]
        rows.append(row)
    table = expected.table()[:, : len(plant.columns())]
    assert plant.columns() == expected.columns()[: len(plant.columns())]
    np.testing.assert_array_equal(np.array(rows), table)


def test_streamed_log_is_the_rows_and_survives_a_kill_as_partial(tmp_path):
    log = TrajectoryLog(tmp_path / "trajectory.csv", ["t", "a"], chunk_rows=7)
    values = np.column_stack([np.arange(50) * 0.1, np.sin(np.arange(50))])
    for row in values[:30]:
        log.append(row)
    log._hand_over()  # what a process killed here has on disk: the chunks handed over
    assert not (tmp_path / "trajectory.csv").exists() and log.partial.exists()
    for row in values[30:]:
        log.append(row)
    log.close()
    back = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(back, values)
    assert not log.partial.exists()


def test_bridge_refuses_what_a_device_cannot_run(tmp_path):
    with pytest.raises(ConfigError, match="follower.type"):
        load_bridge_scenario(PAPER_3LINK, ["follower.type=centralized"])
    with pytest.raises(ConfigError, match="guard.enabled"):
        load_bridge_scenario(PAPER_3LINK, ["guard.enabled=false"])
    scenario = load_bridge_scenario(PAPER_3LINK, [], rate_hz=1000.0)
    assert scenario.dt == 0.001 and math.isclose(scenario.duration, 80.0)


def test_a_simulated_participant_keeps_a_bounded_memory_of_what_it_saw():
    """Its delay line drops samples no later query can ask for: same commands, bounded size."""
    from pinfollow.leaders.simulated_human import _DelayLine

    scenario = pf.load_config(EXPERIMENT, {"simulation.dt": 0.001})
    plant = Plant(scenario)
    leader = scenario.leader
    n = 5000  # 5 s at 1 kHz
    commands = []
    for _ in range(n):
        plant.lead()
        commands.append(plant.qdot.copy())
        plant.follow(np.zeros(1), np.zeros(2))
    assert len(leader._x.times) <= _DelayLine.PRUNE + round(0.15 / 0.001) + 1
    # the same run with nothing dropped
    _DelayLine.PRUNE = 10**9
    try:
        plant.reset()
        for k in range(n):
            plant.lead()
            np.testing.assert_array_equal(plant.qdot, commands[k])
            plant.follow(np.zeros(1), np.zeros(2))
    finally:
        _DelayLine.PRUNE = 1024
    assert len(leader._x.times) == n


def test_no_cyclic_gc_holds_the_collector_off_inside_and_collects_the_cycles_after():
    """A real-time block runs without cyclic collections; what it left is collected after."""
    import gc
    import weakref

    class Node:
        other: object = None

    assert gc.isenabled()
    with NoCyclicGC():
        assert not gc.isenabled()
        assert gc.get_freeze_count() > 0  # the session's objects are out of the collector's sight
        a, b = Node(), Node()
        a.other, b.other = b, a  # a reference cycle: only the cyclic collector frees it
        alive = weakref.ref(a)
        del a, b
        for _ in range(10_000):  # allocations that would trigger a collection with it on
            Node().other = []
        assert alive() is not None  # not collected inside
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert alive() is None
