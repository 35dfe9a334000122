"""Marker positions and Jacobians: Pinocchio's frames, finite differences, the compiled twin."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from mocap_cases import ARM_SET, HUMAN_SET, Y_UP, arm_model, human, marker_set

from pinfollow.mocap import compiled
from pinfollow.mocap.ik import position_bounds
from pinfollow.mocap.kinematics import MarkerKinematics

CASES = ["arm", "human"]


def random_q(model, rng):
    """A configuration within the limits of a model of one-coordinate joints."""
    lo = np.maximum(model.lowerPositionLimit, -np.pi)
    hi = np.minimum(model.upperPositionLimit, np.pi)
    return rng.uniform(lo, hi)


def case(name):
    if name == "arm":
        return arm_model(), marker_set(ARM_SET, Y_UP)
    return human()[0], marker_set(HUMAN_SET, Y_UP)


@pytest.mark.parametrize("name", CASES)
def test_positions_are_the_frame_placements_times_the_offsets(name):
    model, markers = case(name)
    kin = MarkerKinematics(model, markers)
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = random_q(model, rng)
        pin.framesForwardKinematics(model, data, q)
        expected = [
            data.oMf[model.getFrameId(m.frame)].act(np.array(m.at)) for m in markers.markers
        ]
        np.testing.assert_allclose(kin.positions(q), expected, atol=1e-12)


@pytest.mark.parametrize("name", CASES)
def test_jacobians_match_finite_differences(name):
    model, markers = case(name)
    kin = MarkerKinematics(model, markers)
    q = random_q(model, np.random.default_rng(1))
    _, J = kin.evaluate(q)
    eps = 1e-6
    for k in range(model.nv):
        dq = np.zeros(model.nv)
        dq[k] = eps
        fd = (
            kin.positions(pin.integrate(model, q, dq)) - kin.positions(pin.integrate(model, q, -dq))
        ) / (2 * eps)
        np.testing.assert_allclose(J[:, :, k], fd, atol=1e-8)


@pytest.mark.skipif(not compiled.AVAILABLE, reason="needs numba (pinfollow[fast])")
@pytest.mark.parametrize("name", CASES)
def test_the_compiled_kinematics_is_pinocchio_s(name):
    """The kernels' own forward kinematics gives Pinocchio's positions and Jacobians."""
    assert compiled.load()
    model, markers = case(name)
    kin = MarkerKinematics(model, markers)
    _, lo, hi = position_bounds(model)[1:]
    chain = compiled.build_chain(
        model, kin.joints, kin.offsets, markers.weights, kin.support, lo, hi, markers.world,
        (1e-8, 0.01, 1e-4),
    )  # fmt: skip
    nj, M = model.njoints, len(markers)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = random_q(model, rng)
        oR, op, oa = np.empty((nj, 3, 3)), np.empty((nj, 3)), np.empty((nj, 3))
        compiled.forward(
            chain.parents,
            chain.kinds,
            chain.index,
            chain.rotations,
            chain.translations,
            chain.axes,
            q,
            oR,
            op,
            oa,
        )
        data = model.createData()
        pin.forwardKinematics(model, data, q)
        for j in range(1, nj):
            np.testing.assert_allclose(oR[j], data.oMi[j].rotation, atol=1e-12)
            np.testing.assert_allclose(op[j], data.oMi[j].translation, atol=1e-12)
        P, J = np.empty((M, 3)), np.empty((3 * M, model.nv))
        compiled.markers_and_jacobian(
            chain.kinds,
            chain.index,
            chain.marker_joint,
            chain.offsets,
            chain.support,
            oR,
            op,
            oa,
            chain.joint_of,
            P,
            J,
        )
        P_ref, J_ref = kin.evaluate(q)
        np.testing.assert_allclose(P, P_ref, atol=1e-12)
        np.testing.assert_allclose(J.reshape(M, 3, -1), J_ref, atol=1e-12)


def test_models_the_kernels_do_not_know(continuous_robot, free_flyer_arm):
    assert compiled.supported(arm_model()) and compiled.supported(human()[0])
    assert not compiled.supported(continuous_robot.model)
    assert not compiled.supported(free_flyer_arm.model)
