"""The live source: a real pylsl outlet on this machine, read and solved sample by sample."""

from __future__ import annotations

import gc
import time
import uuid

import numpy as np
import pytest
from mocap_cases import ARM_Q0, ARM_SET, Y_UP, arm_model, arm_motion, marker_set

from pinfollow import PinfollowError
from pinfollow.mocap import IKFlag, LslMarkerSource, MarkerIK, open_mocap_outlet
from pinfollow.mocap.live import load_pylsl
from pinfollow.mocap.synthetic import world_positions, world_to_lab

pytest.importorskip("pylsl")


def _lsl_loads() -> str | None:
    try:
        load_pylsl().local_clock()
    except Exception as exc:  # noqa: BLE001 (any failure to load liblsl)
        return f"pylsl cannot load liblsl: {exc}"
    return None


_NO_LSL = _lsl_loads()
pytestmark = pytest.mark.skipif(_NO_LSL is not None, reason=_NO_LSL or "")


def unique(prefix: str) -> str:
    return f"pftest-{prefix}-{uuid.uuid4().hex[:8]}"


def test_each_sample_is_solved_with_its_time_stamp_latency_and_flags():
    pylsl = load_pylsl()
    markers = marker_set(ARM_SET, Y_UP)
    t = np.arange(0, 1.0, 0.01)
    Q = arm_motion(t)
    lab = world_to_lab(markers, world_positions(arm_model(), markers, Q))
    lab[30, 3] = np.nan  # the wrist hidden: the elbow undetermined, held
    lab[50, 2] = 0.0  # an exporter's zeros for the elbow marker: left out
    name = unique("mocap")
    outlet = open_mocap_outlet(markers.names, name=name, rate=100.0)
    ik = MarkerIK(arm_model(), markers, q0=ARM_Q0)
    with LslMarkerSource(ik, name=name, timeout=10.0) as source:
        assert source.name == name and source.markers == markers.names
        stamps = []
        for k in range(len(t)):
            stamps.append(pylsl.local_clock())
            outlet.push_sample(lab[k].reshape(-1).tolist(), stamps[-1])
        samples = []
        deadline = time.monotonic() + 30
        while len(samples) < len(t) and time.monotonic() < deadline:
            s = source.read(timeout=1.0)
            if s is not None:
                samples.append(s)
    assert len(samples) == len(t)
    got_t = np.array([s.t for s in samples])
    np.testing.assert_allclose(got_t, stamps, atol=1e-3)  # one machine: clock offset ≈ 0
    lat = np.array([s.latency for s in samples])
    assert (lat > 0).all() and (lat < 30).all()
    q = np.array([s.q for s in samples])
    solved = np.array([k for k in range(len(t)) if k != 30])
    np.testing.assert_allclose(q[solved], Q[solved], atol=2e-5)  # float32 channels: ~1e-7 m
    assert samples[30].flags == IKFlag.HELD | IKFlag.OCCLUDED
    assert samples[30].held.tolist() == [False, False, True]  # the elbow: no forearm marker
    assert samples[30].q[2] == samples[29].q[2]
    np.testing.assert_allclose(samples[30].q[:2], Q[30, :2], atol=2e-5)
    assert samples[50].flags == IKFlag.OCCLUDED and np.isnan(samples[50].errors[2])
    assert samples[10].flags == 0 and samples[10].rms < 1e-5
    del outlet


def test_iteration_ends_when_the_outlet_goes_away():
    markers = marker_set(ARM_SET)
    lab = world_to_lab(markers, world_positions(arm_model(), markers, ARM_Q0))[0]
    name = unique("lost")
    outlet = open_mocap_outlet(markers.names, name=name)
    source = LslMarkerSource(MarkerIK(arm_model(), markers, q0=ARM_Q0), name=name, timeout=10.0)
    for _ in range(5):
        outlet.push_sample(lab.reshape(-1).tolist())
    got = []
    for sample in source:  # blocks for each sample
        got.append(sample)
        if len(got) == 5:
            break
    del outlet
    gc.collect()
    started = time.monotonic()
    assert list(source) == []  # ends when liblsl reports the stream lost
    assert time.monotonic() - started < 30
    with pytest.raises(PinfollowError, match="lost"):
        source.read()
    source.close()
    with pytest.raises(PinfollowError, match="closed"):
        source.read()


def test_a_stream_without_a_marker_of_the_set_is_refused():
    markers = marker_set(ARM_SET)
    name = unique("partial")
    outlet = open_mocap_outlet(["HIP", "SHOULDER", "ELBOW"], name=name)
    with pytest.raises(
        PinfollowError, match=f"LSL stream {name}: no marker WRIST; it carries HIP, SHOULDER, ELBOW"
    ):
        LslMarkerSource(MarkerIK(arm_model(), markers), name=name, timeout=10.0)
    del outlet


def test_no_stream_says_which_streams_it_saw():
    markers = marker_set(ARM_SET)
    other = unique("eeg")
    pylsl = load_pylsl()
    outlet = pylsl.StreamOutlet(pylsl.StreamInfo(other, "EEG", 2, 100.0, pylsl.cf_float32, other))
    with pytest.raises(
        PinfollowError,
        match=r"no LSL stream named 'nothing-here' of type Mocap within 0\.5 s; streams seen:.*"
        + other,
    ):
        LslMarkerSource(MarkerIK(arm_model(), markers), name="nothing-here", timeout=0.5)
    del outlet
