"""The ISB mapping of the bundled human (docs/mocap.md): Euler sequences, signs, zeros."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from mocap_cases import arm_model, human

from pinfollow.errors import UnknownFrameError
from pinfollow.mocap.isb import sagittal_flexion, thoracohumeral, yxy, zxy


def rot(axis: str, angle: float) -> np.ndarray:
    return pin.utils.rotate(axis, angle)


def test_the_sequences_invert_their_rotations():
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, c = rng.uniform(-math.pi, math.pi, 2)
        b = rng.uniform(-math.pi + 0.01, -0.01)
        np.testing.assert_allclose(
            yxy(rot("y", a) @ rot("x", b) @ rot("y", c)), (a, b, c), atol=1e-9
        )
        b = rng.uniform(-1.5, 1.5)
        np.testing.assert_allclose(
            zxy(rot("z", a) @ rot("x", b) @ rot("y", c)), (a, b, c), atol=1e-9
        )
    # gimbal lock of Y-X'-Y'' (the arm hanging): the whole rotation about y in γ
    assert yxy(rot("y", 0.4)) == pytest.approx((0.0, 0.0, 0.4))


def posture(**values: float) -> np.ndarray:
    model, _ = human()
    q = pin.neutral(model)
    for name, value in values.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    return q


def angles(**values: float):
    model, _ = human()
    return thoracohumeral(model, model.createData(), posture(**values))


def test_the_documented_mapping_of_the_bundled_human():
    """docs/mocap.md's table: each model joint alone, and what the ISB calls it."""
    a = angles(right_elbow_Z=0.7)
    assert a.elbow_flexion == pytest.approx(0.7) and a.elevation == pytest.approx(0.0)
    a = angles(right_shoulder_Z=0.5)  # flexion: plane of elevation 90°
    assert (a.plane_of_elevation, a.elevation) == pytest.approx((math.pi / 2, -0.5))
    a = angles(right_shoulder_X=0.5, right_shoulder_Y=0.3)  # abduction: plane 0
    assert (a.plane_of_elevation, a.elevation, a.axial_rotation) == pytest.approx(
        (0.0, -0.5, 0.3), abs=1e-12
    )
    a = angles(right_clavicle_joint_X=0.2)  # the clavicle raises the arm as well
    assert a.elevation == pytest.approx(-0.2)
    assert angles().elevation == 0.0 and angles().elbow_flexion == 0.0  # the same zeros


def test_the_elevation_is_the_angle_between_thorax_and_humerus():
    """An independent fact: |elevation| is the angle between the two long (y) axes."""
    model, _ = human()
    data = model.createData()
    pin.seed(1)  # randomConfiguration draws from Pinocchio's generator
    for _ in range(50):
        q = pin.randomConfiguration(model)
        a = thoracohumeral(model, data, q)
        y_thorax = data.oMf[model.getFrameId("middle_thorax")].rotation[:, 1]
        y_humerus = data.oMf[model.getFrameId("right_upperarm")].rotation[:, 1]
        between = math.acos(np.clip(y_thorax @ y_humerus, -1, 1))
        assert -a.elevation == pytest.approx(between, abs=1e-9)
        elbow = model.joints[model.getJointId("right_elbow_Z")].idx_q
        assert a.elbow_flexion == pytest.approx(q[elbow], abs=1e-9)  # a hinge: no carrying
        assert a.carrying_angle == pytest.approx(0.0, abs=1e-9)


def test_a_model_without_the_frames_is_refused():
    model = pin.buildSampleModelManipulator()
    with pytest.raises(UnknownFrameError, match="unknown frame 'middle_thorax'"):
        thoracohumeral(model, model.createData(), pin.neutral(model))


def test_the_arm_s_flexions_are_the_segments_angles():
    """From the joint positions alone: each segment's angle in the sagittal plane,
    ``atan2(−dx, dz)`` (from +z, turning about −y: docs/mocap.md), then the trunk's lean
    forward, the upper arm's swing forward from hanging along the trunk, the forearm's
    from the upper arm."""
    model = arm_model()
    data = model.createData()
    pin.seed(2)

    def angle(v: np.ndarray) -> float:
        return math.atan2(-v[0], v[2])

    for _ in range(50):
        q = pin.randomConfiguration(model)
        pin.framesForwardKinematics(model, data, q)
        hip, shoulder, elbow = (data.oMi[j].translation for j in (1, 2, 3))
        hand = data.oMf[model.getFrameId("hand")].translation
        trunk, upper, fore = angle(shoulder - hip), angle(elbow - shoulder), angle(hand - elbow)
        want = (-trunk, upper - trunk + math.pi, fore - upper)
        for a, b in zip(sagittal_flexion(q), want, strict=True):
            assert math.remainder(a - b, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
