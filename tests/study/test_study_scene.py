"""What the participant's page is told to draw: the plane of a planar task, a camera otherwise.

And the operator's marker quality as the loop sends it (JSON without NaN).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest
from study_helpers import REPO, short_config

import pinfollow as pf
from pinfollow.study.engine import _marker_quality
from pinfollow.study.inputs import Reading
from pinfollow.study.scene import CAMERA_ELEVATION, ChainView, moves_in_plane

HUMAN = REPO / "configs" / "human_participant_elbow.yaml"


def _scene(config):
    sc = pf.load_config(config)
    view = ChainView(sc.robot.model, sc.task.frame_id, sc.task.axis_index)
    targets = np.asarray(sc.config["task"]["targets"], dtype=float)
    return sc, view, view.scene(np.asarray(sc.q0), targets, sc.task.axis_index), targets


def _seen(camera, p):
    """(u, v) of a point on the camera's image plane at unit distance (u right, v up)."""
    eye = np.asarray(camera["eye"])
    fwd = np.asarray(camera["center"]) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, camera["up"])
    right /= np.linalg.norm(right)
    d = np.asarray(p) - eye
    return np.array([d @ right, d @ np.cross(right, fwd)]) / (d @ fwd)


@pytest.fixture(scope="module")
def human():
    return _scene(HUMAN)


def test_a_planar_task_is_drawn_in_its_plane(tmp_path):
    _, view, scene, targets = _scene(short_config(tmp_path, targets=2))
    assert view.dims == 2 and scene["dims"] == 2 and scene["axes"] == ["x", "z"]
    assert "camera" not in scene
    lo, hi = np.array(scene["bounds"]["min"]), np.array(scene["bounds"]["max"])
    assert np.all(targets >= lo) and np.all(targets <= hi)


def test_a_task_on_two_axes_of_a_chain_that_leaves_their_plane_is_drawn_in_3d(human):
    # the 3-D human's hand on x and z only: its trunk and shoulder turn out of that plane
    sc, _, _, _ = human
    view = ChainView(sc.robot.model, sc.task.frame_id, np.array([0, 2]))
    assert view.dims == 3 and view.axes == [0, 1, 2]


def _arm(*joints):
    """A chain of joints (kind, axis) 0.3 m apart along x, with a hand at its end."""
    model = pin.Model()
    parent = 0
    for i, (kind, axis) in enumerate(joints):
        place = pin.SE3(np.eye(3), np.array([0.3 if i else 0.0, 0.0, 0.0]))
        joint = pin.JointModelRevoluteUnaligned(*axis) if kind == "R" else (
            pin.JointModelPrismaticUnaligned(*axis))  # fmt: skip
        parent = model.addJoint(parent, joint, place, f"j{i}")
    frame = model.addFrame(
        pin.Frame(
            "hand", parent, 0, pin.SE3(np.eye(3), np.array([0.3, 0, 0])), pin.FrameType.OP_FRAME
        )
    )
    return model, frame


@pytest.mark.parametrize(
    ("joints", "planar"),
    [
        ([("R", (0, 1, 0)), ("R", (0, 1, 0)), ("R", (0, 1, 0))], True),  # the paper's arm
        ([("R", (0, -1, 0)), ("P", (1, 0, 1)), ("R", (0, 1, 0))], True),  # slides in x-z
        ([("R", (0, 1, 0)), ("R", (1, 0, 0)), ("R", (0, 1, 0))], False),  # turns about x
        ([("R", (0, 1, 0)), ("P", (0, 1, 0))], False),  # slides along y
        ([("R", (0, 1, 0)), ("R", (0, 1, 1e-3))], False),  # an axis off by a milliradian
    ],
)
def test_a_chain_is_planar_when_every_joint_keeps_it_in_the_plane(joints, planar):
    model, frame = _arm(*[(k, np.array(a) / np.linalg.norm(a)) for k, a in joints])
    joint = int(model.frames[frame].parentJoint)
    assert moves_in_plane(model, model.createData(), joint, [0, 2]) is planar
    assert ChainView(model, frame, np.array([0, 2])).dims == (2 if planar else 3)
    # and a check of the claim at a configuration away from the neutral one: the points
    # keep their y (planar) or not
    data = model.createData()
    ys = []
    for q in (pin.neutral(model), np.linspace(0.4, 1.1, model.nq)):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        ys.append(data.oMf[frame].translation[1])
    assert bool(abs(ys[1] - ys[0]) < 1e-12) is planar


def test_a_3d_task_is_seen_from_behind_the_person_over_the_reaching_arm(human):
    sc, view, scene, targets = human
    assert view.dims == 3 and scene["dims"] == 3 and scene["axes"] == ["x", "y", "z"]
    cam = scene["camera"]
    eye, centre = np.asarray(cam["eye"]), np.asarray(cam["center"])
    chain, hand = view.points(np.asarray(sc.q0))
    base = np.asarray(chain[0])
    ahead = targets.mean(axis=0)[:2] - base[:2]  # the person faces the targets (+x, right)
    back = (eye - centre)[:2]
    # behind the person (against the way to the targets) and raised by the elevation
    assert back @ ahead < 0
    assert math.atan2(eye[2] - centre[2], np.linalg.norm(back)) == pytest.approx(CAMERA_ELEVATION)
    # on the reaching hand's side (the right arm: y < 0)
    assert eye[1] < base[1] and hand[1] < base[1]
    # the person's right is the screen's right, up is up, a target ahead is farther away
    right_of_base = base + np.array([0.0, -0.3, 0.0])
    assert _seen(cam, right_of_base)[0] > _seen(cam, base)[0]
    assert _seen(cam, base + [0.0, 0.0, 0.3])[1] > _seen(cam, base)[1]
    fwd = (centre - eye) / np.linalg.norm(centre - eye)
    assert (targets[0] - eye) @ fwd > (base - eye) @ fwd
    # every corner of the view, the chain and every target fall in the camera's window
    lo, hi = scene["bounds"]["min"], scene["bounds"]["max"]
    a, b = np.asarray(cam["window"]["min"]), np.asarray(cam["window"]["max"])
    corners = [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    uv = np.array([_seen(cam, c) for c in corners])
    np.testing.assert_allclose(uv.min(axis=0), a, atol=1e-12)
    np.testing.assert_allclose(uv.max(axis=0), b, atol=1e-12)
    for p in [*chain, *targets]:
        assert np.all(_seen(cam, p) > a) and np.all(_seen(cam, p) < b)
    json.dumps(scene, allow_nan=False)  # what the page receives


def test_a_left_arm_is_seen_over_the_left_shoulder(human):
    from pinfollow.study.scene import camera

    sc, view, scene, targets = human
    chain = np.asarray(view.points(np.asarray(sc.q0))[0])
    lo, hi = np.array(scene["bounds"]["min"]), np.array(scene["bounds"]["max"])
    assert camera(chain, targets, lo, hi) == scene["camera"]
    # the mirror image of the person (y -> -y): a left arm reaching to the left
    flip = np.array([1.0, -1.0, 1.0])
    left = camera(chain * flip, targets * flip, np.minimum(lo * flip, hi * flip),
                  np.maximum(lo * flip, hi * flip))["eye"]  # fmt: skip
    np.testing.assert_allclose(left, np.asarray(scene["camera"]["eye"]) * flip, atol=1e-12)


def test_the_marker_quality_the_operator_gets():
    q = np.zeros(3)
    seen = _marker_quality(Reading(q, 0.0, 0.0, 1, ("WRIST",), 2e-7, held=True))
    assert seen == {"occluded": ["WRIST"], "residual_mm": pytest.approx(2e-4), "held": True}
    # no marker seen: every name, the pose held, no residual (not NaN: strict JSON)
    names = ("HIP", "SHOULDER", "ELBOW", "WRIST")
    none = _marker_quality(Reading(q, 0.0, 0.0, 2, names, math.nan, held=True))
    assert none == {"occluded": list(names), "residual_mm": None, "held": True}
    json.dumps(none, allow_nan=False)
    assert _marker_quality(None) is None  # before the first sample
