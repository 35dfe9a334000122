"""Calibrating the offsets left out of a marker set from a static trial."""

from __future__ import annotations

import numpy as np
import pytest
from mocap_cases import ARM_Q0, ARM_SET, HUMAN_SET, Y_UP, arm_model, human, marker_set

from pinfollow import PinfollowError
from pinfollow.mocap import MarkerIK, calibrate
from pinfollow.mocap.synthetic import record, world_positions

NOISE = 5e-4


def static_trial(model, markers, q, seconds=1.0, rate=100.0, sway=0.0, seed=1, occluded=None):
    """Standing at q, with an optional sway of the first joint [rad, amplitude]."""
    t = np.arange(0, seconds, 1 / rate)
    Q = np.tile(q, (t.size, 1))
    Q[:, 0] += sway * np.sin(2 * np.pi * t / seconds)
    return record(model, markers, t, Q, noise=NOISE, seed=seed, occluded=occluded)


@pytest.mark.parametrize("case", ["arm", "human"])
def test_offsets_left_out_are_found_to_what_the_noise_allows(case):
    if case == "arm":
        model, q, spec, drop = arm_model(), ARM_Q0, ARM_SET, ("ELBOW", "WRIST")
    else:
        (model, q), spec, drop = human(), HUMAN_SET, ("EL", "EM", "RS", "MCP2")
    truth = marker_set(spec, Y_UP)
    trial = static_trial(model, truth, q)
    calibrated, report = calibrate(model, marker_set(spec, Y_UP, drop=drop), trial, q)
    assert calibrated.uncalibrated == () and set(report.calibrated) == set(drop)
    # the mean of N frames: σ/√N per coordinate; 5 σ/√N bounds the error
    bound = 5 * NOISE / np.sqrt(len(trial))
    for name in drop:
        np.testing.assert_allclose(calibrated.marker(name).at, truth.marker(name).at, atol=bound)
    assert max(report.spread.values()) < 5 * NOISE  # noise only: no marker moved
    assert max(report.residual.values()) < bound * np.sqrt(3)
    # the calibrated set solves a frame as the true one does
    lab = trial.positions[0]
    a = MarkerIK(model, calibrated, q0=q).solve(lab).q
    b = MarkerIK(model, truth, q0=q).solve(lab).q
    np.testing.assert_allclose(a, b, atol=5e-3)


def test_a_static_trial_that_moves_is_refused_saying_how_much():
    model = arm_model()
    markers = marker_set(ARM_SET, drop=("WRIST",))
    sway = 0.05  # the hip sways ±0.05 rad
    trial = static_trial(model, marker_set(ARM_SET), ARM_Q0, sway=sway)
    with pytest.raises(PinfollowError) as err:
        calibrate(model, markers, trial, ARM_Q0)
    message = str(err.value)
    assert message.startswith("synthetic: the static trial moves: SHOULDER by ")
    assert "at most 10.0 mm allowed" in message
    # a marker at distance r from the hip's axis swings on an arc of ±sway·r about its mean
    r = np.hypot(*world_positions(model, marker_set(ARM_SET), ARM_Q0)[0, 1, [0, 2]])
    moved = float(message.split("SHOULDER by ")[1].split(" mm")[0])
    assert moved == pytest.approx(1e3 * sway * r, rel=0.1)
    calibrated, report = calibrate(
        model, markers, trial, ARM_Q0, tolerance=0.1
    )  # a wider tolerance
    assert report.spread["SHOULDER"] == pytest.approx(moved * 1e-3, abs=1e-4)


def test_a_marker_to_calibrate_must_be_seen():
    model = arm_model()
    trial = static_trial(model, marker_set(ARM_SET), ARM_Q0, occluded={"WRIST": (0.0, 10.0)})
    with pytest.raises(PinfollowError, match="marker WRIST is never seen in the static trial"):
        calibrate(model, marker_set(ARM_SET, drop=("WRIST",)), trial, ARM_Q0)
    # a marker whose offset is known may be missing
    calibrated, _ = calibrate(model, marker_set(ARM_SET, drop=("ELBOW",)), trial, ARM_Q0)
    assert calibrated.marker("ELBOW").at is not None


def test_a_wrong_posture_shows_in_the_residual_of_the_known_markers():
    model = arm_model()
    trial = static_trial(model, marker_set(ARM_SET), ARM_Q0)
    wrong = ARM_Q0 + np.array([0.0, 0.2, 0.0])
    _, report = calibrate(model, marker_set(ARM_SET, drop=("HIP",)), trial, wrong)
    assert report.residual["WRIST"] > 0.05 and report.residual["SHOULDER"] < 2e-3
