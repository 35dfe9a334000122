"""Sessions driven by markers: a real LSL ``Mocap`` outlet on this machine, and replayed files."""

from __future__ import annotations

import os

import numpy as np
import pytest
import yaml
from study_helpers import (
    ARM_MARKERS,
    read_session,
    run_study,
    short_config,
    start_mocap_outlet,
    stop,
)

import pinfollow as pf
from pinfollow.mocap import MarkerIK, MarkerSet
from pinfollow.mocap.readers import read_trial
from pinfollow.mocap.synthetic import reaching, record
from pinfollow.mocap.trial import MarkerTrial
from pinfollow.mocap.writers import write_c3d
from pinfollow.sim.trajectory import Trajectory
from pinfollow.study.markers import even_frames

pytest.importorskip("pylsl")
pytest.importorskip("ezc3d")

LIVE = ["--unattended", "--rest", "0.5", "--display", "127.0.0.1:0", "--no-lsl", "--training", "0",
        "--no-personalise"]  # fmt: skip
RATE = 100.0


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    return short_config(tmp_path_factory.mktemp("cfg"), targets=2, hold=1.0, markers=ARM_MARKERS)


def _outlet(config, name, *args):
    return start_mocap_outlet(config, name, RATE, *args)


def _stop(proc):
    stop(proc)


def _solved(config, trial: MarkerTrial) -> np.ndarray:
    sc = pf.load_config(config)
    ik = MarkerIK(sc.robot.model, MarkerSet.from_config(sc.config), q0=sc.q0)
    return ik.solve_trial(trial.select(ik.markers.names)).q


def _on_the_motion(config, q: np.ndarray) -> float:
    """The largest distance of the poses ``q`` from the outlet's motion [rad]."""
    sc = pf.load_config(config)
    s = np.arange(0.0, 120.0, 0.002)
    path = reaching(sc.robot.model, sc.q0, s)
    return max(float(np.min(np.linalg.norm(path - qk, axis=1))) for qk in q)


@pytest.mark.slow
def test_a_session_on_a_live_mocap_stream(config, tmp_path):
    name = f"study-mocap-{os.getpid()}"
    # WRIST not seen for 0.4 s of every 2 s: the elbow is then undetermined (pose held)
    outlet = _outlet(config, name, "--period", "2", "--occlude", "WRIST:1.2:1.6")
    try:
        out = tmp_path / "study"
        run = run_study(config, out, "P01", "--input", "lsl", "--lsl-input", name,
                        "--conditions", "HC,PC", "--order", "fixed", *LIVE)  # fmt: skip
    finally:
        _stop(outlet)
    assert run.returncode == 0, run.stderr
    rec = read_session(out, "P01")
    assert rec["input"] == "lsl" and rec["status"] == "done"
    for b in rec["blocks"]:
        assert b["status"] == "done" and b["rows"] == 101
        received = b["input_samples"]["received"]
        # 100 Hz for the block's 2 s, less the occluded samples (sent, NaN: received too)
        assert 180 <= received <= 240, received
        # 0.4 s in every 2 s without WRIST: about a fifth of the rows, flagged and held
        assert 12 <= b["occluded_rows"] <= 30, b["occluded_rows"]
        assert b["pose_held_rows"] == b["occluded_rows"]
        events = [e["event"] for e in b["events"]]
        assert "markers not seen: WRIST (pose held)" in events
        assert "every marker seen again" in events

    for cond in ("HC", "PC"):
        folder = out / "P01" / cond
        assert {"markers.c3d", "markers.csv", "trajectory.csv"} <= {
            p.name for p in folder.iterdir()
        }
        traj = Trajectory.read_csv(folder / "trajectory.csv")
        occl, held = traj.extra["input.occluded"], traj.extra["input.held"]
        np.testing.assert_array_equal(occl, held)
        recorded = read_trial(folder / "markers.csv")
        solved = _solved(config, recorded)
        # every pose the IK solved lies on the outlet's motion (float32 on the wire)
        seen = np.isfinite(recorded.positions).all(axis=(1, 2))
        assert _on_the_motion(config, solved[seen][::10]) < 1e-3
        # each row's person is the IK of one of the samples received (the first rows' may
        # predate the block's record)
        person = [0, 1, 2] if cond == "HC" else [0, 1]  # in PC the elbow is the follower's
        for row in np.flatnonzero(held == 0)[3::5]:
            gap = np.min(np.abs(solved[:, person] - traj.q[row, person]).max(axis=1))
            assert gap < 1e-5, (cond, row, gap)
        # the raw markers as C3D: the CSV's samples on the stream's rate
        c3d = read_trial(folder / "markers.c3d")
        assert c3d.labels == recorded.labels
        assert c3d.rate == pytest.approx(RATE, rel=0.02)
        grid = even_frames(recorded, RATE)
        both = np.isfinite(grid.positions) & np.isfinite(c3d.positions)
        assert both.sum() > 0.5 * grid.positions.size
        np.testing.assert_allclose(c3d.positions[both], grid.positions[both], atol=1e-6)
        w = c3d.labels.index("WRIST")
        wrist = np.isnan(c3d.positions[:, w, 0])
        np.testing.assert_array_equal(wrist, np.isnan(grid.positions[:, w, 0]))
        assert 0.1 < wrist.mean() < 0.4


@pytest.mark.slow
def test_a_stream_that_stops_holds_the_follower_and_the_session_goes_on(config, tmp_path):
    name = f"study-mocap-gap-{os.getpid()}"
    outlet = _outlet(config, name, "--period", "3", "--gap", "1.0:2.2")  # 1.2 s of silence
    try:
        out = tmp_path / "study"
        run = run_study(config, out, "P02", "--input", "lsl", "--lsl-input", name,
                        "--conditions", "PC", *LIVE)  # fmt: skip
    finally:
        _stop(outlet)
    assert run.returncode == 0, run.stderr
    block = read_session(out, "P02")["blocks"][0]
    assert block["status"] == "done" and block["rows"] == 101
    events = [e["event"] for e in block["events"]]
    assert "input stopped: follower held" in events
    assert any(e.startswith("input back after") for e in events)
    # held: the block's clock stood still (0.7 s = 1.2 s less the 0.5 s timeout, per gap)
    assert block["held_ticks"] >= 20
    assert block["ticks"] >= 101 + block["held_ticks"]


def test_even_frames_keeps_the_samples_and_marks_what_was_dropped():
    t = np.array([0.0, 0.01, 0.02, 0.04, 0.05])  # the sample at 0.03 s was dropped
    pos = np.arange(5 * 2 * 3, dtype=float).reshape(5, 2, 3) + 1.0
    trial = even_frames(MarkerTrial(t, ("A", "B"), pos))
    np.testing.assert_allclose(trial.t, [0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    np.testing.assert_array_equal(trial.positions[[0, 1, 2, 4, 5]], pos)
    assert np.isnan(trial.positions[3]).all()


@pytest.mark.slow
def test_a_recorded_c3d_replayed_in_real_time(config, tmp_path):
    sc = pf.load_config(config)
    markers = MarkerSet.from_config(sc.config)
    t = np.arange(0.0, 4.0, 1.0 / RATE)
    q = reaching(sc.robot.model, sc.q0, t)
    trial = record(sc.robot.model, markers, t, q, noise=0.0, occluded={"ELBOW": (0.5, 0.8)})
    path = tmp_path / "reach.c3d"
    write_c3d(path, trial)
    out = tmp_path / "study"
    run = run_study(config, out, "P03", "--input", str(path), "--conditions", "HC", *LIVE)
    assert run.returncode == 0, run.stderr
    block = read_session(out, "P03")["blocks"][0]
    assert block["status"] == "done" and block["rows"] == 101
    # ELBOW missing 0.3 s: flagged, but the wrist still fixes the elbow (nothing held)
    assert 10 <= block["occluded_rows"] <= 20 and block["pose_held_rows"] == 0
    traj = Trajectory.read_csv(out / "P03" / "HC" / "trajectory.csv")
    # row k shows the newest frame at its tick: the motion at t_k, a frame or two behind
    lag = [np.min(np.abs(q[(t <= tk + 1e-9) & (t >= tk - 0.06)] - qk).max(axis=1))
           for tk, qk in zip(traj.t, traj.q, strict=True)]  # fmt: skip
    assert np.max(lag) < 1e-4, np.max(lag)
    # the frames replayed, kept as the block's raw input
    kept = read_trial(out / "P03" / "HC" / "markers.c3d")
    n = len(kept)
    assert 195 <= n <= 215
    np.testing.assert_allclose(kept.positions, trial.positions[:n], atol=1e-6, equal_nan=True)


def test_markers_without_a_marker_set_are_refused(tmp_path):
    plain = short_config(tmp_path, targets=2, hold=1.0)
    cfg = yaml.safe_load(plain.read_text())
    cfg.pop("markers", None)  # the bundled experiment has the paper's clusters: not here
    plain.write_text(yaml.safe_dump(cfg, sort_keys=False))
    sc = pf.load_config(plain)
    t = np.arange(0.0, 1.0, 0.01)
    markers = MarkerSet.from_mapping(ARM_MARKERS)
    path = tmp_path / "reach.c3d"
    write_c3d(
        path, record(sc.robot.model, markers, t, reaching(sc.robot.model, sc.q0, t), noise=0.0)
    )
    run = run_study(plain, tmp_path / "o", "P04", "--input", str(path), *LIVE)
    assert run.returncode != 0
    assert "markers need the config's marker set" in run.stderr
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "o").exists()


def test_a_file_without_a_marker_of_the_set(config, tmp_path):
    path = tmp_path / "three.csv"
    path.write_text("t,HIP.x,HIP.y,HIP.z\n0,0.1,0.2,0.3\n0.01,0.1,0.2,0.3\n")
    run = run_study(config, tmp_path / "o", "P05", "--input", str(path), *LIVE)
    assert run.returncode != 0
    assert "no marker SHOULDER, ELBOW, WRIST" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.slow  # waits for the LSL resolver to give up
def test_no_stream_names_the_streams_seen(config, tmp_path):
    run = run_study(config, tmp_path / "o", "P06", "--input", "lsl", "--lsl-input",
                    f"nothing-{os.getpid()}", *LIVE, timeout=60)  # fmt: skip
    assert run.returncode != 0
    assert "--input lsl: no LSL stream named" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.slow
def test_a_session_on_joint_angles_over_lsl(config, tmp_path):
    """An IMU suit's stream: channel labels q.<joint>, the newest sample each tick."""
    import threading
    import time

    from pinfollow.bridge.lsl import load_pylsl

    lsl = load_pylsl("the test")
    name = f"study-imu-{os.getpid()}"
    info = lsl.StreamInfo(name, "MoCap-angles", 3, 100.0, lsl.cf_double64, name)
    chans = info.desc().append_child("channels")
    for joint in ("hip", "shoulder", "elbow"):
        chans.append_child("channel").append_child_value("label", f"q.{joint}")
    outlet = lsl.StreamOutlet(info)
    sc = pf.load_config(config)
    stop = threading.Event()

    def push():
        start, k = time.perf_counter(), 0
        while not stop.is_set():
            time.sleep(max(0.0, start + k / 100.0 - time.perf_counter()))
            outlet.push_sample(reaching(sc.robot.model, sc.q0, np.array([k / 100.0]))[0].tolist())
            k += 1

    thread = threading.Thread(target=push, daemon=True)
    thread.start()
    try:
        out = tmp_path / "study"
        run = run_study(config, out, "P07", "--input", "lsl", "--lsl-input", name,
                        "--conditions", "HC", *LIVE)  # fmt: skip
    finally:
        stop.set()
        thread.join()
    assert run.returncode == 0, run.stderr
    block = read_session(out, "P07")["blocks"][0]
    assert block["status"] == "done" and block["rows"] == 101
    assert 150 <= block["input_samples"]["received"] <= 260
    traj = Trajectory.read_csv(out / "P07" / "HC" / "trajectory.csv")
    raw = np.loadtxt(out / "P07" / "HC" / "input.csv", delimiter=",", skiprows=1)
    # every row is one of the samples received, as sent (float64 on the wire)
    for qk in traj.q[3::7]:
        assert np.min(np.abs(raw[:, 1:] - qk).max(axis=1)) < 1e-12
    assert _on_the_motion(config, raw[::20, 1:]) < 1e-6
