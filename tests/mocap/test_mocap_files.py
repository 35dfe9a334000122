"""Trials in files: C3D (ezc3d), XDF (our writer, read back by pyxdf), CSV; and bad files."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from mocap_cases import ARM_Q0, ARM_SET, Y_UP, arm_model, arm_motion, marker_set

from pinfollow import PinfollowError
from pinfollow.mocap import MarkerIK, MarkerTrial, read_trial
from pinfollow.mocap.synthetic import record, window
from pinfollow.mocap.writers import mocap_stream, write_c3d, write_csv, write_xdf_trial
from pinfollow.mocap.xdf import XdfStream, write_xdf

ezc3d = pytest.importorskip("ezc3d")
pyxdf = pytest.importorskip("pyxdf")

RATE = 200.0


def arm_trial(duration: float = 1.0, **kwargs) -> MarkerTrial:
    """The arm's four clusters in a Y-up lab, 0.5 mm noise, the elbow cluster hidden a while."""
    t = np.arange(0, duration, 1 / RATE)
    kwargs.setdefault("occluded", {"ELBOW": (0.2, 0.3)})
    return record(arm_model(), marker_set(ARM_SET, Y_UP), t, arm_motion(t), **kwargs)


def same(a: MarkerTrial, b: MarkerTrial, atol: float) -> None:
    assert a.labels == b.labels
    np.testing.assert_allclose(a.t, b.t, atol=1e-9)
    np.testing.assert_array_equal(np.isnan(a.positions), np.isnan(b.positions))
    np.testing.assert_allclose(a.positions, b.positions, atol=atol, equal_nan=True)


# -- C3D --------------------------------------------------------------------------------------


@pytest.mark.parametrize("unit", ["mm", "m"])
def test_c3d_round_trip_with_residuals_and_exporter_zeros(tmp_path, unit):
    trial = arm_trial()
    zeros = window(trial.t, trial.labels, {"WRIST": (0.5, 0.55)})
    path = tmp_path / "trial.c3d"
    write_c3d(path, trial, unit=unit, zeros=zeros)
    raw = ezc3d.c3d(str(path))  # what the file holds, read by ezc3d itself
    assert raw["parameters"]["POINT"]["UNITS"]["value"] == [unit]
    residuals = raw["data"]["meta_points"]["residuals"][0]
    assert (residuals[2][(trial.t >= 0.2) & (trial.t <= 0.3)] == -1).all()  # ELBOW
    wrist = raw["data"]["points"][:3, 3][:, zeros[:, 3]]
    assert (wrist == 0).all()  # exact zeros with a valid residual
    back = read_trial(path)
    expected = trial.positions.copy()
    expected[zeros] = np.nan
    # float32 in the file: 1e-7 relative, about 0.3 µm at 3 m
    np.testing.assert_allclose(back.positions, expected, atol=5e-6, equal_nan=True)
    np.testing.assert_allclose(back.t, trial.t, atol=1e-9)
    assert back.labels == trial.labels and back.rate == pytest.approx(RATE)


def test_c3d_gives_the_angles(tmp_path):
    trial = arm_trial(duration=2.0)
    write_c3d(tmp_path / "trial.c3d", trial)
    back = read_trial(tmp_path / "trial.c3d")
    markers = marker_set(ARM_SET, Y_UP)
    ik = MarkerIK(arm_model(), markers, q0=ARM_Q0)
    res = ik.solve_trial(back.select(markers.names), back.t)
    assert np.sqrt(((res.q - arm_motion(back.t)) ** 2).mean()) < 0.01


def test_c3d_errors(tmp_path):
    trial = arm_trial(duration=0.1)
    path = tmp_path / "trial.c3d"
    write_c3d(path, trial)
    with pytest.raises(PinfollowError, match=r"no marker WRST in the trial\. Did you mean 'WRIST'"):
        read_trial(path).select(["HIP", "WRST"])
    with pytest.raises(PinfollowError, match="It has HIP, SHOULDER, ELBOW, WRIST"):
        read_trial(path).select(["HEAD"])
    write_c3d(tmp_path / "nounit.c3d", trial, unit="")
    with pytest.raises(PinfollowError, match=r"nounit\.c3d: POINT:UNITS is missing"):
        read_trial(tmp_path / "nounit.c3d")
    (tmp_path / "text.c3d").write_text("t,HIP.x\n0,1\n")
    with pytest.raises(PinfollowError, match=r"text\.c3d: not a C3D file"):
        read_trial(tmp_path / "text.c3d")
    damaged = tmp_path / "cut.c3d"
    damaged.write_bytes(path.read_bytes()[:600])
    with pytest.raises(PinfollowError, match=r"cut\.c3d: not a readable C3D file"):
        read_trial(damaged)


# -- XDF --------------------------------------------------------------------------------------


def test_our_xdf_files_read_back_with_pyxdf(tmp_path):
    """The container: headers, more than 255 samples a stream (4-byte counts), two streams
    interleaved, clock offsets, footers — as pyxdf reads them without any processing."""
    rng = np.random.default_rng(0)
    a = XdfStream("EEG-amp", "EEG", rng.normal(size=(1200, 4)), 100.0 + np.arange(1200) / 500, 500.0,
                  "float32", [{"label": f"C{i}", "unit": "microvolts"} for i in range(4)], "amp-1",
                  clock_offsets=[(100.0, 0.25), (102.0, 0.25)])  # fmt: skip
    b = XdfStream("trigger", "Markers", np.arange(7, dtype=float)[:, None], 100.5 + np.arange(7.0), 0.0,
                  "double64", source_id="t")  # fmt: skip
    path = tmp_path / "two.xdf"
    write_xdf(path, [a, b])
    streams, header = pyxdf.load_xdf(str(path), synchronize_clocks=False, dejitter_timestamps=False)
    assert header["info"]["version"] == ["1.0"]
    by_name = {s["info"]["name"][0]: s for s in streams}
    eeg, trig = by_name["EEG-amp"], by_name["trigger"]
    np.testing.assert_array_equal(eeg["time_series"], a.samples.astype(np.float32))
    np.testing.assert_array_equal(eeg["time_stamps"], a.time_stamps)
    assert eeg["info"]["type"] == ["EEG"] and eeg["info"]["nominal_srate"] == ["500.0"]
    assert eeg["info"]["desc"][0]["channels"][0]["channel"][3]["label"] == ["C3"]
    assert eeg["footer"]["info"]["sample_count"] == ["1200"]
    np.testing.assert_array_equal(trig["time_series"], b.samples)
    assert trig["time_series"].dtype == np.float64
    # with clock synchronisation, pyxdf adds the recorded offset to every time stamp
    synced, _ = pyxdf.load_xdf(str(path), dejitter_timestamps=False)
    eeg = next(s for s in synced if s["info"]["name"][0] == "EEG-amp")
    np.testing.assert_allclose(eeg["time_stamps"], a.time_stamps + 0.25, atol=1e-9)


@pytest.mark.parametrize("unit, describe", [("meters", True), ("millimeters", True)])
def test_xdf_mocap_round_trip(tmp_path, unit, describe):
    trial = arm_trial()
    eeg = XdfStream("amp", "EEG", np.zeros((3, 2)), np.arange(3.0), 0.0, "float32")
    zeros = window(trial.t, trial.labels, {"HIP": (0.6, 0.62)})
    write_xdf_trial(tmp_path / "t.xdf", trial, unit=unit, others=[eeg], zeros=zeros)
    back = read_trial(tmp_path / "t.xdf")
    expected = trial.positions.copy()
    expected[zeros] = np.nan
    assert back.stream == "Mocap" and back.labels == trial.labels
    np.testing.assert_allclose(back.positions, expected, atol=5e-6, equal_nan=True)
    np.testing.assert_allclose(back.t, trial.t, atol=1e-6)  # pyxdf removes jitter


def test_xdf_channels_found_by_label_or_by_metadata(tmp_path):
    trial = arm_trial(duration=0.2, occluded={})
    n = len(trial)
    values = trial.positions.reshape(n, -1)
    # labels only, with a rigid body's quaternion channels mixed in and units in mm
    labels = [f"{m}_{a}" for m in trial.labels for a in "XYZ"]
    extra = np.zeros((n, 4))
    channels = [{"label": lab, "unit": "mm"} for lab in labels] + [
        {"label": f"body_Q{a}", "unit": "normalized"} for a in "XYZW"
    ]
    s = XdfStream(
        "Optitrack", "MoCap", np.hstack([values * 1e3, extra]), trial.t, RATE, "float32", channels
    )
    write_xdf(tmp_path / "labels.xdf", [s])
    back = read_trial(tmp_path / "labels.xdf")
    assert back.labels == trial.labels  # the quaternion is no marker
    np.testing.assert_allclose(back.positions, trial.positions, atol=5e-6)
    # metadata: the marker's name is its `marker`, whatever the label says
    meta = [
        {"label": f"ch{3 * i + k}", "marker": m, "type": f"Position{a}", "unit": "meters"}
        for i, m in enumerate(trial.labels)
        for k, a in enumerate("XYZ")
    ]
    write_xdf(
        tmp_path / "meta.xdf", [XdfStream("Vicon", "Mocap", values, trial.t, RATE, "float32", meta)]
    )
    np.testing.assert_allclose(
        read_trial(tmp_path / "meta.xdf").positions, trial.positions, atol=5e-6
    )


def test_xdf_errors(tmp_path):
    trial = arm_trial(duration=0.1)
    eeg = XdfStream("amp", "EEG", np.zeros((3, 2)), np.arange(3.0), 0.0, "float32")
    audio = XdfStream("mic", "Audio", np.zeros((3, 1)), np.arange(3.0), 0.0, "float32")
    write_xdf(tmp_path / "none.xdf", [eeg, audio])
    with pytest.raises(
        PinfollowError,
        match=r"none\.xdf: no stream of type Mocap; its streams: amp \(type EEG\), mic \(type Audio\)",
    ):
        read_trial(tmp_path / "none.xdf")
    write_xdf(tmp_path / "two.xdf", [mocap_stream(trial, name="A"), mocap_stream(trial, name="B")])
    with pytest.raises(PinfollowError, match=r"2 Mocap streams \(A, B\)"):
        read_trial(tmp_path / "two.xdf")
    assert read_trial(tmp_path / "two.xdf", stream="B").stream == "B"
    with pytest.raises(PinfollowError, match="no Mocap stream named 'C'"):
        read_trial(tmp_path / "two.xdf", stream="C")
    bare = mocap_stream(trial)
    no_unit = XdfStream(bare.name, bare.type, bare.samples, bare.time_stamps, RATE, "float32",
                        [dict(ch, unit="") for ch in bare.channels])  # fmt: skip
    write_xdf(tmp_path / "nounit.xdf", [no_unit])
    with pytest.raises(PinfollowError, match=r"channel 0 \(HIP x\): no unit is given"):
        read_trial(tmp_path / "nounit.xdf")
    unlabelled = XdfStream("Mocap", "Mocap", bare.samples, bare.time_stamps, RATE, "float32")
    write_xdf(tmp_path / "bare.xdf", [unlabelled])
    with pytest.raises(PinfollowError, match="no marker positions found among its 12 channels"):
        read_trial(tmp_path / "bare.xdf")
    (tmp_path / "fake.xdf").write_bytes(b"\x00" * 64)
    with pytest.raises(PinfollowError, match=r"fake\.xdf: not an XDF file"):
        read_trial(tmp_path / "fake.xdf")


# -- CSV and what every format shares ------------------------------------------------------------


def test_csv_round_trip(tmp_path):
    trial = arm_trial()
    write_csv(tmp_path / "t.csv", trial)
    same(read_trial(tmp_path / "t.csv"), trial, atol=0)
    text = (tmp_path / "t.csv").read_text().splitlines()
    columns = [f"{m}.{a}" for m in ("HIP", "SHOULDER", "ELBOW", "WRIST") for a in "xyz"]
    assert text[0] == ",".join(["t", *columns])


def test_csv_errors(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("time,HIP.x,HIP.y,HIP.z\n0,1,2,3\n")
    with pytest.raises(PinfollowError, match="no column t"):
        read_trial(p)
    p.write_text("t,HIP.x,HIP.y,HIP.z\n0,1,2,3\n0.01,1,two,3\n")
    with pytest.raises(PinfollowError, match=r"line 3, column 3: not a number"):
        read_trial(p)
    p.write_text("t,HIP.x,HIP.y,HIP.z\n0,1,2,3\n0.01,1,inf,3\n")
    with pytest.raises(PinfollowError, match=r"marker HIP is infinite in frame 1 \(t = 0\.01 s\)"):
        read_trial(p)
    p.write_text("t,HIP.x,HIP.y,HIP.z\n0,1,2,3\n0,1,2,3\n")
    with pytest.raises(PinfollowError, match="times must increase; frame 1"):
        read_trial(p)
    p.write_text("t,HIP.x,HIP.y,HIP.z\n,1,2,3\n")
    with pytest.raises(PinfollowError, match="the time of frame 0 is nan"):
        read_trial(p)
    p.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    with pytest.raises(PinfollowError, match=r"t\.csv: (a binary file|not a text file)"):
        read_trial(p)
    with pytest.raises(PinfollowError, match=r"a trial is a \.c3d, \.xdf, \.csv file"):
        read_trial(tmp_path / "t.trc")
    with pytest.raises(PinfollowError, match="no such file"):
        read_trial(tmp_path / "missing.c3d")


def test_nan_and_exact_zeros_are_not_seen_inf_is_refused():
    t = np.arange(3.0)
    pos = np.ones((3, 2, 3))
    pos[0, 0] = np.nan
    pos[1, 1] = 0.0
    trial = MarkerTrial(t, ("A", "B"), pos)
    assert np.isnan(trial.positions[0, 0]).all() and np.isnan(trial.positions[1, 1]).all()
    pos[2, 0, 1] = -np.inf
    with pytest.raises(PinfollowError, match="marker A is infinite in frame 2"):
        MarkerTrial(t, ("A", "B"), pos)
    with pytest.raises(PinfollowError, match="the time of frame 1 is nan"):
        MarkerTrial(np.array([0.0, np.nan, 2.0]), ("A", "B"), np.ones((3, 2, 3)))


def test_samples_chunk_layout_is_the_specification():
    """One sample of one float32 channel, byte by byte (the XDF 1.0 Samples chunk)."""
    from pinfollow.mocap.xdf import _samples

    body = _samples(3, np.array([1.5]), np.array([[2.0]]), "float32")
    assert body == struct.pack("<I", 3) + bytes([1, 1]) + bytes([8]) + struct.pack(
        "<d", 1.5
    ) + struct.pack("<f", 2.0)
