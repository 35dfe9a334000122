"""Task Jacobians (LOCAL_WORLD_ALIGNED rows) against finite differences through pin.integrate."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import ARM_URDF, arm_forward, arm_jacobian, random_configuration

import pinfollow as pf
from pinfollow.law.kinematics import TaskKinematics

H = 1e-6


def fd_jacobian(model, task, q):
    """Central differences of the task position along each tangent direction."""
    data = model.createData()
    J = np.empty((task.dim, model.nv))
    for i in range(model.nv):
        e = np.zeros(model.nv)
        e[i] = H
        xp = task.position(model, data, pin.integrate(model, q, e))
        xm = task.position(model, data, pin.integrate(model, q, -e))
        J[:, i] = (xp - xm) / (2 * H)
    return J


CASES = [
    ("arm", "hand", ["x", "z"], ["hip", "shoulder"], ["elbow"]),
    ("arm", "hand", ["x", "y", "z"], ["hip"], ["elbow", "shoulder"]),
    ("continuous", "tip", ["x", "y", "z"], ["wheel", "slide"], ["roll"]),
    ("continuous", "tip", ["z", "x"], ["roll", "j1"], ["wheel"]),
    ("free_flyer", "hand", ["x", "y", "z"], ["root_joint", "hip"], ["shoulder", "elbow"]),
    ("free_flyer", "forearm", ["y", "x"], ["shoulder"], ["root_joint"]),
]


@pytest.mark.parametrize(("which", "frame", "axes", "leader", "follower"), CASES)
def test_jacobian_blocks_match_finite_differences(request, which, frame, axes, leader, follower):
    robot = request.getfixturevalue(
        {"arm": "arm", "continuous": "continuous_robot", "free_flyer": "free_flyer_arm"}[which]
    )
    model = robot.model
    task = pf.FrameTask(model, frame, axes)
    part = pf.JointPartition(model, leader, follower)
    kin = TaskKinematics(model, part, task)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = random_configuration(model, rng)
        x, J = kin.evaluate(q)
        J_fd = fd_jacobian(model, task, q)
        np.testing.assert_allclose(x, task.position(model, model.createData(), q), atol=1e-14)
        assert J.shape == (len(axes), part.n_active)
        np.testing.assert_allclose(J, J_fd[:, part.active_idx], atol=1e-6)
        J_L, J_F = part.split(J_fd)
        np.testing.assert_allclose(J[:, part.leader_slice], J_L, atol=1e-6)
        np.testing.assert_allclose(J[:, part.follower_slice], J_F, atol=1e-6)
        # the full-width Jacobian of the task itself, too
        x2, J_full = task.evaluate(model, model.createData(), q)
        np.testing.assert_allclose(x2, x, atol=1e-14)
        np.testing.assert_allclose(J_full, J_fd, atol=1e-6)


def test_evaluate_returns_copies_not_views(arm):
    model = arm.model
    kin = TaskKinematics(
        model, pf.JointPartition(model, ["hip"], ["elbow"]), pf.FrameTask(model, "hand", ["x", "z"])
    )
    x1, J1 = kin.evaluate(np.array([0.1, 0.2, 0.3]))
    x1c, J1c = x1.copy(), J1.copy()
    kin.evaluate(np.array([-1.0, 0.5, 2.0]))
    np.testing.assert_array_equal(x1, x1c)
    np.testing.assert_array_equal(J1, J1c)


def test_sagittal_arm_follows_the_spec_convention(arm):
    """x = -sum l sin(phi), z = sum l cos(phi); the paper's start hangs down and forward."""
    model = arm.model
    task = pf.FrameTask(model, "hand", ["x", "z"])
    part = pf.JointPartition(model, ["hip", "shoulder"], ["elbow"])
    kin = TaskKinematics(model, part, task)
    rng = np.random.default_rng(0)
    for q in [np.zeros(3), np.array([0.0, -7 * np.pi / 8, np.pi / 6]), *rng.uniform(-3, 3, (5, 3))]:
        x, J = kin.evaluate(q)
        np.testing.assert_allclose(x, arm_forward(q), atol=1e-12)
        np.testing.assert_allclose(J, arm_jacobian(q), atol=1e-12)
    np.testing.assert_allclose(kin.evaluate(np.zeros(3))[0], [0.0, 1.15], atol=1e-12)
    x0 = kin.evaluate(np.array([0.0, -7 * np.pi / 8, np.pi / 6]))[0]
    assert x0[0] > 0 and x0[1] < 0.6  # forward, below the shoulder
    # y never moves: every joint turns about -y
    y = pf.FrameTask(model, "hand", ["y"])
    assert np.allclose(y.evaluate(model, model.createData(), rng.uniform(-3, 3, 3))[1], 0.0)


def test_prismatic_1d_is_x_equals_qL_plus_qF():
    robot = pf.load_robot("prismatic_1d")
    model = robot.model
    task = pf.FrameTask(model, "tip", ["x"])
    x, J = task.evaluate(model, model.createData(), np.array([0.5, 0.1]))
    np.testing.assert_allclose(x, [0.6], atol=1e-15)
    np.testing.assert_allclose(J, [[1.0, 1.0]], atol=1e-15)


def test_posture_velocity_on_continuous_and_free_flyer(continuous_robot, free_flyer_arm):
    """q̂̇ = -K difference(q̂, q) on Lie-group joints (eq. 3)."""
    for robot in (continuous_robot, free_flyer_arm):
        model = robot.model
        rng = np.random.default_rng(1)
        q_hat = random_configuration(model, rng)
        q = random_configuration(model, rng)
        gains = rng.uniform(0, 2, model.nv)
        post = pf.Posture(model, q_hat, gains)
        np.testing.assert_allclose(
            post.velocity(q), -gains * pin.difference(model, q_hat, q), atol=1e-14
        )
        np.testing.assert_allclose(post.velocity(q_hat), 0.0, atol=1e-14)


def test_posture_from_names_continuous_angle(continuous_robot):
    model = continuous_robot.model
    post = pf.posture_from_names(model, {"wheel": 0.7}, {"wheel": 2.0})
    idx_q = model.joints[model.getJointId("wheel")].idx_q
    idx_v = model.joints[model.getJointId("wheel")].idx_v
    np.testing.assert_allclose(post.reference[idx_q : idx_q + 2], [np.cos(0.7), np.sin(0.7)])
    q = pin.neutral(model)  # wheel at angle 0
    v = post.velocity(q)
    assert v[idx_v] == pytest.approx(2.0 * 0.7)
    assert np.count_nonzero(v) == 1


def test_free_flyer_model_sizes():
    robot = pf.load_robot(ARM_URDF, free_flyer=True)
    assert robot.model.nq == 10 and robot.model.nv == 9
    assert robot.joint_names[0] == "root_joint"
