"""JointPartition: names to tangent indices, nq != nv, and its errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import pinfollow as pf
from pinfollow.models.robot import joint_configuration


def test_arm_partition(arm):
    part = pf.JointPartition(arm.model, ["hip", "shoulder"], ["elbow"])
    np.testing.assert_array_equal(part.leader_idx, [0, 1])
    np.testing.assert_array_equal(part.follower_idx, [2])
    np.testing.assert_array_equal(part.active_idx, [0, 1, 2])
    assert (part.n_leader, part.n_follower, part.n_active, part.nv) == (2, 1, 3, 3)


def test_order_is_kept_and_joints_can_stay_still(arm):
    part = pf.JointPartition(arm.model, ["elbow"], ["hip"])
    np.testing.assert_array_equal(part.leader_idx, [2])
    np.testing.assert_array_equal(part.follower_idx, [0])
    v = part.assemble(np.array([3.0]), np.array([1.0]))
    np.testing.assert_array_equal(v, [1.0, 0.0, 3.0])  # shoulder in neither: still


def test_continuous_joints_index_the_tangent_space(continuous_robot):
    model = continuous_robot.model
    assert (model.nq, model.nv) == (6, 4)
    # j1 (q 0, v 0), wheel (q 1-2, v 1), slide (q 3, v 2), roll (q 4-5, v 3)
    part = pf.JointPartition(model, ["roll", "slide"], ["wheel", "j1"])
    np.testing.assert_array_equal(part.leader_idx, [3, 2])
    np.testing.assert_array_equal(part.follower_idx, [1, 0])
    J = np.arange(12.0).reshape(3, 4)
    J_L, J_F = part.split(J)
    np.testing.assert_array_equal(J_L, J[:, [3, 2]])
    np.testing.assert_array_equal(J_F, J[:, [1, 0]])
    with pytest.raises(pf.PartitionError):
        part.split(np.zeros((3, 6)))  # nq columns are not the tangent space


def test_free_flyer_contributes_all_six_coordinates(free_flyer_arm):
    model = free_flyer_arm.model
    part = pf.JointPartition(model, ["root_joint", "shoulder"], ["elbow"])
    np.testing.assert_array_equal(part.leader_idx, [0, 1, 2, 3, 4, 5, 7])
    np.testing.assert_array_equal(part.follower_idx, [8])
    assert part.nv == 9
    v = part.assemble(np.arange(1.0, 8.0), np.array([9.0]))
    np.testing.assert_array_equal(v, [1, 2, 3, 4, 5, 6, 0, 7, 9])


def test_index_arrays_are_read_only(arm):
    part = pf.JointPartition(arm.model, ["hip"], ["elbow"])
    with pytest.raises(ValueError):
        part.leader_idx[0] = 2


def test_unknown_joint_with_suggestion(arm):
    with pytest.raises(pf.UnknownJointError, match="Did you mean 'elbow'") as info:
        pf.JointPartition(arm.model, ["hip"], ["elbw"])
    assert info.value.name == "elbw"
    assert "shoulder" in str(info.value)  # lists the valid joints


def test_joint_in_both_lists(arm):
    with pytest.raises(pf.PartitionError, match="shoulder.*both"):
        pf.JointPartition(arm.model, ["hip", "shoulder"], ["shoulder"])


@pytest.mark.parametrize(("leader", "follower"), [([], ["elbow"]), (["hip"], [])])
def test_empty_side(arm, leader, follower):
    with pytest.raises(pf.PartitionError, match="no joints"):
        pf.JointPartition(arm.model, leader, follower)


def test_joint_listed_twice(arm):
    with pytest.raises(pf.PartitionError, match="twice"):
        pf.JointPartition(arm.model, ["hip", "hip"], ["elbow"])


def test_tangent_vector(continuous_robot, free_flyer_arm):
    model = continuous_robot.model
    v = pf.tangent_vector(model, {"wheel": 2.0, "roll": 3.0}, default=-1.0)
    np.testing.assert_array_equal(v, [-1.0, 2.0, -1.0, 3.0])
    v = pf.tangent_vector(model, {"slide": 5.0}, ["slide", "j1"])
    np.testing.assert_array_equal(v, [5.0, 0.0])
    ff = free_flyer_arm.model
    v = pf.tangent_vector(ff, {"root_joint": [1, 2, 3, 4, 5, 6], "elbow": 7})
    np.testing.assert_array_equal(v, [1, 2, 3, 4, 5, 6, 0, 0, 7])
    with pytest.raises(pf.PartitionError):
        pf.tangent_vector(ff, {"root_joint": [1, 2]})
    with pytest.raises(pf.UnknownJointError, match="Did you mean 'roll'"):
        pf.tangent_vector(model, {"rol": 1.0})


def test_joint_configuration_of_a_continuous_joint(continuous_robot):
    model = continuous_robot.model
    jid = model.getJointId("wheel")
    np.testing.assert_allclose(joint_configuration(model, jid, 0.3), [np.cos(0.3), np.sin(0.3)])
    np.testing.assert_allclose(joint_configuration(model, jid, [0.0, 1.0]), [0.0, 1.0])
    with pytest.raises(pf.ModelError):
        joint_configuration(model, jid, [1.0, 2.0, 3.0])


def test_locked_joints_are_removed(tmp_path):
    robot = pf.load_robot("sagittal_arm", locked={"hip": 0.2})
    assert robot.joint_names == ["shoulder", "elbow"]
    task = pf.FrameTask(robot.model, "hand", ["x", "z"])
    x = task.position(robot.model, robot.model.createData(), np.zeros(2))
    full = pf.load_robot("sagittal_arm").model
    x_full = pf.FrameTask(full, "hand", ["x", "z"]).position(
        full, full.createData(), np.array([0.2, 0.0, 0.0])
    )
    np.testing.assert_allclose(x, x_full, atol=1e-14)
    with pytest.raises(pf.UnknownJointError):
        pf.load_robot("sagittal_arm", locked={"hipp": 0.0})


def test_frame_task_errors(arm):
    with pytest.raises(pf.UnknownFrameError, match="Did you mean 'hand'"):
        pf.FrameTask(arm.model, "hnd", ["x"])
    for axes in (["x", "w"], ["x", "x"], [], ["xz"]):
        with pytest.raises(pf.PinfollowError, match="axes"):
            pf.FrameTask(arm.model, "hand", axes)
    assert pf.FrameTask(arm.model, "hand", "xz").axes == ["x", "z"]


def test_load_robot_errors(tmp_path):
    with pytest.raises(pf.ModelError, match="nothing.urdf"):
        pf.load_robot(tmp_path / "nothing.urdf")
    bad = tmp_path / "broken.urdf"
    bad.write_text('<robot name="x"><link name="a">')
    with pytest.raises(pf.ModelError, match="broken.urdf"):
        pf.load_robot(bad)
    nolimit = tmp_path / "nolimit.urdf"
    nolimit.write_text(
        '<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>'
    )
    with pytest.raises(pf.ModelError, match="nolimit.urdf.*limits"):
        pf.load_robot(nolimit)


def test_step_measurement_errors(arm):
    model = arm.model
    part = pf.JointPartition(model, ["hip", "shoulder"], ["elbow"])
    task = pf.FrameTask(model, "hand", ["x", "z"])
    post = pf.posture_from_names(model)
    f = pf.IntentFilterFollower(model, part, task, post, np.ones(3), alpha=10.0)
    q = pin.neutral(model)
    assert f.step(q, None, 0.01).shape == (1,)
    for args in [
        (np.zeros(2), None, 0.01),
        (np.array([np.nan, 0, 0]), None, 0.01),
        (q, np.zeros(3), 0.01),
        (q, np.array([np.inf, 0.0]), 0.01),
        (q, np.zeros(2), 0.0),
        (q, np.zeros(2), -0.01),
    ]:
        with pytest.raises(pf.MeasurementError):
            f.step(*args)
    with pytest.raises(pf.PinfollowError, match="alpha"):
        pf.IntentFilterFollower(model, part, task, post, np.ones(3), alpha=0.0)
    with pytest.raises(pf.PinfollowError, match="gain"):
        pf.PaperLeader(model, part, task, post, np.ones(3), gain=-1.0)
    with pytest.raises(pf.PinfollowError, match="synergy"):
        pf.LinearSynergyFollower(model, part, task, post, np.ones((2, 2)))
    with pytest.raises(pf.PinfollowError, match="gains"):
        pf.Posture(model, pin.neutral(model), -np.ones(3))
