"""The marker IK: exact recovery, accuracy as the noise allows, limits, flags, rank, paths."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from mocap_cases import (
    ARM_Q0,
    ARM_SET,
    HUMAN_SET,
    Y_UP,
    arm_model,
    arm_motion,
    human,
    human_motion,
    marker_set,
)

from pinfollow import PinfollowError, UnknownFrameError
from pinfollow.mocap import IKFlag, IKSettings, Marker, MarkerIK, MarkerSet, compiled
from pinfollow.mocap.kinematics import MarkerKinematics
from pinfollow.mocap.synthetic import record, world_positions, world_to_lab

NOISE = 5e-4
needs_numba = pytest.mark.skipif(
    not compiled.AVAILABLE, reason="the compiled IK needs numba (pinfollow[fast])"
)
PATHS = [False, pytest.param(None, marks=needs_numba)]


def predicted_joint_rms(kin: MarkerKinematics, Q: np.ndarray, noise: float) -> np.ndarray:
    """Per-joint RMS error the noise allows: ``√ mean_k diag(σ² (J_kᵀ J_k)⁻¹)`` (linearised LS)."""
    acc = np.zeros(Q.shape[1])
    for q in Q:
        _, J = kin.evaluate(q)
        rows = J.reshape(-1, Q.shape[1])
        acc += np.diag(np.linalg.inv(rows.T @ rows))
    return noise * np.sqrt(acc / len(Q))


@pytest.mark.parametrize("fast", PATHS)
def test_exact_markers_give_the_exact_angles(fast):
    model = arm_model()
    markers = marker_set(ARM_SET, Y_UP)
    t = np.arange(0, 2, 0.01)
    Q = arm_motion(t)
    lab = world_to_lab(markers, world_positions(model, markers, Q))
    ik = MarkerIK(model, markers, q0=ARM_Q0, fast=fast)
    res = ik.solve_trial(lab, t)
    np.testing.assert_allclose(res.q, Q, atol=1e-7)
    assert np.nanmax(res.errors) < 1e-8
    assert (res.flags == 0).all()


@pytest.mark.parametrize("fast", PATHS)
def test_arm_angles_are_as_accurate_as_the_noise_allows(fast):
    model = arm_model()
    markers = marker_set(ARM_SET)
    t = np.arange(0, 10 if fast is None else 3, 1 / 200)
    Q = arm_motion(t)
    trial = record(model, markers, t, Q, noise=NOISE, seed=3)
    ik = MarkerIK(model, markers, q0=ARM_Q0, fast=fast)
    res = ik.solve_trial(trial.positions, trial.t)
    measured = np.sqrt(((res.q - Q) ** 2).mean(axis=0))
    allowed = predicted_joint_rms(ik.kinematics, Q[::10], NOISE)
    ratio = measured / allowed
    assert ((ratio > 0.8) & (ratio < 1.25)).all(), ratio
    # the residual: 4 markers × 2 in-plane coordinates − 3 joints leave 5 of 8 noise terms,
    # and the 4 out-of-plane coordinates keep their noise: E‖e‖² = (5 + 4) σ² over 4 markers
    expected_rms = NOISE * np.sqrt(9 / 4)
    assert np.nanmean(res.rms**2) == pytest.approx(expected_rms**2, rel=0.1)
    assert res.iterations[1:].mean() <= 5  # warm-started


@needs_numba
def test_human_angles_in_a_y_up_lab_are_as_accurate_as_the_noise_allows():
    model, q0 = human()
    markers = marker_set(HUMAN_SET, Y_UP)
    t = np.arange(0, 6, 1 / 200)
    Q = human_motion(t)
    trial = record(model, markers, t, Q, noise=NOISE, seed=4)
    assert np.ptp(trial.positions[:, :, 1]) < 0.8  # the lab's y is up: heights in a small band
    ik = MarkerIK(model, markers, q0=q0)
    res = ik.solve_trial(trial.positions, trial.t)
    measured = np.sqrt(((res.q - Q) ** 2).mean(axis=0))
    allowed = predicted_joint_rms(ik.kinematics, Q[::20], NOISE)
    ratio = measured / allowed
    assert ((ratio > 0.8) & (ratio < 1.25)).all(), ratio
    assert (res.flags == 0).all()


@needs_numba
def test_the_plain_and_compiled_paths_take_the_same_steps():
    model, q0 = human()
    markers = marker_set(HUMAN_SET, Y_UP)
    t = np.arange(0, 1.5, 1 / 100)
    trial = record(
        model, markers, t, human_motion(t), occluded={"EL": (0.3, 0.6), "UA": (0.5, 0.7)}
    )
    positions = trial.positions.copy()
    positions[40, :] = np.nan  # a frame with no marker
    positions[60:63, 7:] = 0.0  # exporter zeros on the forearm and hand markers
    plain = MarkerIK(model, markers, q0=q0, fast=False).solve_trial(positions, t)
    fast = MarkerIK(model, markers, q0=q0, fast=True).solve_trial(positions, t)
    np.testing.assert_array_equal(plain.flags, fast.flags)
    np.testing.assert_array_equal(plain.iterations, fast.iterations)
    # the same steps in another order of sums: equal to rounding, and to the tolerance where a
    # last step of about the tolerance is taken
    tol = IKSettings().tolerance
    np.testing.assert_allclose(plain.q, fast.q, rtol=0, atol=tol)
    np.testing.assert_allclose(plain.errors, fast.errors, rtol=0, atol=tol)


@pytest.mark.parametrize("fast", PATHS)
def test_the_solution_is_a_minimum_of_the_weighted_sum(fast):
    """First-order optimality: the cost's finite-difference gradient vanishes at the solution."""
    model = arm_model()
    weights = {"HIP": 1.0, "SHOULDER": 3.0, "ELBOW": 0.5, "WRIST": 2.0}
    markers = MarkerSet(tuple(Marker(n, f, a, weights[n]) for n, (f, a) in ARM_SET.items()))
    rng = np.random.default_rng(0)
    lab = world_positions(model, markers, ARM_Q0)[0] + rng.normal(scale=0.01, size=(4, 3))
    ik = MarkerIK(model, markers, q0=ARM_Q0 + 0.1, fast=fast)
    q = ik.solve(lab).q
    kin = MarkerKinematics(model, markers)
    w = markers.weights

    def cost(qq):
        return float((w * ((kin.positions(qq) - lab) ** 2).sum(axis=1)).sum())

    eps = 1e-6
    grad = [(cost(q + eps * e) - cost(q - eps * e)) / (2 * eps) for e in np.eye(3)]
    np.testing.assert_allclose(grad, 0.0, atol=1e-7)
    assert cost(q) < cost(ARM_Q0)


@pytest.mark.parametrize("fast", PATHS)
def test_a_posture_beyond_a_limit_stops_at_the_limit(fast):
    model = arm_model()
    markers = marker_set(ARM_SET)
    beyond = np.array([0.2, -2.0, -0.4])  # the elbow's lower limit is -0.1
    lab = world_positions(model, markers, beyond)[0]
    ik = MarkerIK(model, markers, q0=np.array([0.2, -2.0, 0.3]), fast=fast)
    frame = ik.solve(lab)
    assert frame.q[2] == model.lowerPositionLimit[2]
    assert frame.flags & IKFlag.AT_LIMIT
    assert not frame.flags & IKFlag.NOT_CONVERGED
    # KKT: at the limit, the cost would fall by going further (the gradient points inward)
    kin = MarkerKinematics(model, markers)

    def cost(qq):
        return float(((kin.positions(qq) - lab) ** 2).sum())

    e = np.array([0.0, 0.0, 1e-6])
    assert cost(frame.q + e) > cost(frame.q)  # inward costs more: the optimum lies beyond


@pytest.mark.parametrize("fast", PATHS)
def test_an_occluded_wrist_holds_the_elbow_and_the_rest_follows(fast):
    """No forearm marker seen: the elbow moves no seen marker, so it is held; the hip and
    shoulder are still determined by the trunk and upper-arm markers, and solved."""
    model = arm_model()
    markers = marker_set(ARM_SET)
    t = np.arange(0, 2, 1 / 100)
    Q = arm_motion(t)
    trial = record(model, markers, t, Q, noise=0.0, occluded={"WRIST": (0.5, 0.8)})
    ik = MarkerIK(model, markers, q0=ARM_Q0, fast=fast)
    res = ik.solve_trial(trial.positions, trial.t)
    gap = (t >= 0.5) & (t <= 0.8)
    assert (res.flags[gap] == IKFlag.HELD | IKFlag.OCCLUDED).all()
    np.testing.assert_array_equal(res.held[gap], np.tile([False, False, True], (gap.sum(), 1)))
    assert not res.held[~gap].any()
    last = np.flatnonzero(t < 0.5)[-1]
    np.testing.assert_array_equal(res.q[gap, 2], res.q[last, 2])  # the elbow, held
    np.testing.assert_allclose(res.q[gap, :2], Q[gap, :2], atol=1e-6)  # hip, shoulder: solved
    after = t > 0.85
    assert (res.flags[after] == 0).all()
    np.testing.assert_allclose(res.q[after], Q[after], atol=1e-6)
    assert res.frame(int(np.flatnonzero(gap)[0])).used.tolist() == [True, True, True, False]


@pytest.mark.parametrize("fast", PATHS)
def test_a_frame_the_seen_markers_cannot_determine_is_held_whole(fast):
    """The wrist alone moves with every joint but gives two in-plane equations for three
    joints: the rank test fails on all of them together, so nothing is solved."""
    model = arm_model()
    markers = marker_set(ARM_SET)
    lab = world_positions(model, markers, ARM_Q0)[0]
    ik = MarkerIK(model, markers, q0=ARM_Q0, fast=fast)
    before = ik.solve(lab)
    wrist_only = np.full_like(lab, np.nan)
    wrist_only[3] = world_positions(model, markers, ARM_Q0 + 0.1)[0, 3]
    frame = ik.solve(wrist_only)
    assert frame.flags == IKFlag.HELD | IKFlag.OCCLUDED and frame.held.all()
    assert frame.iterations == 0 and not frame.used.any()
    np.testing.assert_array_equal(frame.q, before.q)
    assert np.isfinite(frame.errors[3]) and np.isnan(frame.errors[:3]).all()


@pytest.mark.parametrize("fast", PATHS)
def test_an_occluded_elbow_marker_is_left_out_and_the_angles_still_follow(fast):
    model = arm_model()
    markers = marker_set(ARM_SET)
    t = np.arange(0, 2, 1 / 100)
    Q = arm_motion(t)
    trial = record(model, markers, t, Q, noise=0.0, occluded={"ELBOW": (0.5, 0.8)})
    res = MarkerIK(model, markers, q0=ARM_Q0, fast=fast).solve_trial(trial.positions, trial.t)
    gap = (t >= 0.5) & (t <= 0.8)
    assert (res.flags[gap] == IKFlag.OCCLUDED).all()
    assert np.isnan(res.errors[gap, 2]).all() and not np.isnan(res.errors[~gap]).any()
    np.testing.assert_allclose(res.q, Q, atol=1e-6)


@pytest.mark.parametrize("fast", PATHS)
def test_a_frame_without_markers_is_held_and_flagged(fast):
    model = arm_model()
    markers = marker_set(ARM_SET)
    lab = world_positions(model, markers, ARM_Q0)[0]
    ik = MarkerIK(model, markers, q0=ARM_Q0 + 0.05, fast=fast)
    first = ik.solve(lab)
    none = ik.solve(np.full((4, 3), np.nan))
    assert none.flags == IKFlag.NO_MARKERS | IKFlag.HELD | IKFlag.OCCLUDED
    assert none.iterations == 0 and none.held.all()
    np.testing.assert_array_equal(none.q, first.q)
    assert np.isnan(none.rms) and not none.used.any()
    zeros = ik.solve(np.zeros((4, 3)))  # an exporter's zeros: nothing seen either
    assert zeros.flags & IKFlag.NO_MARKERS


def test_the_set_says_which_joints_it_cannot_determine():
    model = arm_model()
    spec = {k: v for k, v in ARM_SET.items() if k != "WRIST"}
    ik = MarkerIK(model, marker_set(spec), q0=ARM_Q0)
    assert ik.undetermined() == ["elbow"]
    assert ik.sensitivity() < 1e-12
    full = MarkerIK(model, marker_set(ARM_SET), q0=ARM_Q0)
    assert full.undetermined() == [] and full.sensitivity() > IKSettings().min_sensitivity


@pytest.mark.parametrize("fast", PATHS)
def test_models_with_other_joints_take_the_plain_path(fast, free_flyer_arm):
    """A free-flyer arm (nq ≠ nv): markers on the trunk and arm fix its base and joints."""
    model = free_flyer_arm.model
    base = [(0.1, 0.1, 0.0), (-0.1, -0.1, 0.02), (0.1, -0.1, -0.02)]
    pelvis = {f"B{i}": ("base", at) for i, at in enumerate(base)}
    spec = dict(ARM_SET, **pelvis)
    markers = marker_set(spec)
    ik = MarkerIK(model, markers, fast=False if fast is False else None)
    assert not ik.compiled
    v = np.array([0.1, -0.2, 0.3, 0.1, 0.2, -0.1, 0.1, -0.5, 0.4])
    q_true = pin.integrate(model, pin.neutral(model), v)
    lab = world_positions(model, markers, q_true)[0]
    frame = ik.solve(lab)
    np.testing.assert_allclose(pin.difference(model, frame.q, q_true), 0.0, atol=1e-7)


def test_bad_calls_are_refused():
    model = arm_model()
    with pytest.raises(UnknownFrameError, match="Did you mean 'forearm'"):
        MarkerIK(model, MarkerSet((Marker("W", "forarm", (0, 0, 0)),)))
    with pytest.raises(PinfollowError, match="have no `at`"):
        MarkerIK(model, marker_set(ARM_SET, drop=("WRIST",)))
    ik = MarkerIK(model, marker_set(ARM_SET))
    with pytest.raises(PinfollowError, match="4 markers"):
        ik.solve(np.zeros((3, 3)))
    with pytest.raises(PinfollowError, match="3 finite numbers"):
        ik.reset(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(PinfollowError, match="positive"):
        IKSettings(tolerance=0)
