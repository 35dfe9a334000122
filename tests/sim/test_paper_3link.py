"""Section IV of the paper: the 3-link sagittal arm, against numpy computations of eq. 4 and 6."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_3LINK, arm_forward, arm_jacobian, read_config, set_key, weighted_pinv

import pinfollow as pf

X_D = np.array([0.5, 0.5])
GAMMA = 0.1
K = np.diag([2.0, 0.0, 0.0])
W_LF = np.diag([1.0, 0.1, 0.5])


def centralized(q, W, gamma=GAMMA, x_d=X_D):
    """Eq. 4 at q from the closed-form kinematics: J# v_L + N q̂̇ (q̂ = 0)."""
    J = arm_jacobian(q)
    Jp, N = weighted_pinv(J, W)
    v_L = -gamma * (arm_forward(q) - x_d)
    return Jp @ v_L + N @ (-K @ q)


@pytest.fixture(scope="module")
def paper_run():
    return pf.simulate(pf.load_config(PAPER_3LINK))


def test_hand_reaches_the_target(paper_run):
    traj = paper_run
    assert np.linalg.norm(traj.x[-1] - X_D) < 1e-3
    assert traj.metrics()["final_error"] < 1e-3
    np.testing.assert_allclose(traj.x[0], arm_forward(traj.q[0]), atol=1e-12)
    np.testing.assert_allclose(traj.q[0], [0.0, -7 * np.pi / 8, np.pi / 6], atol=1e-12)


def test_follower_converges_to_the_centralized_velocity(paper_run):
    traj = paper_run
    rel = []
    for k in (10, len(traj) // 2, len(traj) - 1):
        star = centralized(traj.q[k], W_LF)[2]
        rel.append(abs(traj.qdot[k, 2] - star) / abs(star))
    assert rel[0] > 0.1  # the filter lags at the onset (0.1 s) ...
    assert rel[1] < 1e-2  # ... and has caught up
    assert rel[2] < 1e-3
    k = len(traj) - 1
    assert traj.qdot[k, 2] == pytest.approx(centralized(traj.q[k], W_LF)[2], rel=1e-3, abs=1e-7)


def test_leader_is_eq6_line1(paper_run):
    traj = paper_run
    for k in (0, 7, 300, len(traj) - 1):
        np.testing.assert_allclose(
            traj.qdot[k, :2], centralized(traj.q[k], W_LF)[:2], rtol=0, atol=1e-12
        )


def test_loop_records_the_discretisation(paper_run):
    """Row k holds the velocities used from t_k to t_k+1 (docs/method.md, "Discretisation")."""
    traj = paper_run
    dt = 0.01
    assert len(traj) == 8001
    np.testing.assert_allclose(traj.t[-1], 80.0, atol=1e-9)
    np.testing.assert_allclose(traj.q[1:], traj.q[:-1] + dt * traj.qdot[:-1], atol=1e-12)
    for k in (0, 1, 500):
        np.testing.assert_allclose(traj.xdot[k], arm_jacobian(traj.q[k]) @ traj.qdot[k], atol=1e-12)
    alpha = 10.0
    np.testing.assert_allclose(
        traj.v_F[1:], traj.v_F[:-1] - dt * alpha * (traj.v_F[:-1] - traj.xdot[:-1]), atol=1e-12
    )
    np.testing.assert_array_equal(traj.v_F[0], 0.0)


def short_scenario(**keys):
    cfg = read_config(PAPER_3LINK)
    cfg = set_key(cfg, "simulation.duration", 2.0)
    for k, v in keys.items():
        cfg = set_key(cfg, k.replace("__", "."), v)
    return pf.build_scenario(cfg)


def test_centralized_follower_equals_eq4_every_step():
    W = {"hip": 1.0, "shoulder": 0.1, "elbow": 0.05}  # the paper's centralized W
    traj = pf.simulate(short_scenario(follower__type="centralized", weights=W))
    Wm = np.diag(list(W.values()))
    for k in range(len(traj)):
        np.testing.assert_allclose(traj.qdot[k], centralized(traj.q[k], Wm), rtol=0, atol=1e-12)
    # v_F reports the v_L the centralized follower used
    np.testing.assert_allclose(traj.v_F, -GAMMA * (traj.x - X_D), atol=1e-12)


def test_aware_leader_with_fixed_follower_solves_with_its_own_joints():
    traj = pf.simulate(short_scenario(follower__type="fixed", leader__assumes="aware"))
    np.testing.assert_array_equal(traj.qdot[:, 2], 0.0)
    np.testing.assert_array_equal(traj.q[:, 2], traj.q[0, 2])
    W_L = np.diag([1.0, 0.1])
    for k in (0, 50, len(traj) - 1):
        q = traj.q[k]
        J_L = arm_jacobian(q)[:, :2]
        Jp, N = weighted_pinv(J_L, W_L)
        v_L = -GAMMA * (arm_forward(q) - X_D)
        expect = Jp @ v_L + N @ (-K[:2, :2] @ q[:2])
        np.testing.assert_allclose(traj.qdot[k, :2], expect, rtol=0, atol=1e-12)
        # the leader alone now achieves v_L on the task
        np.testing.assert_allclose(traj.xdot[k], v_L, atol=1e-12)


def test_paper_leader_with_fixed_follower_keeps_its_share_only():
    traj = pf.simulate(short_scenario(follower__type="fixed"))
    q = traj.q[0]
    np.testing.assert_allclose(traj.qdot[0, :2], centralized(q, W_LF)[:2], atol=1e-12)
    v_L = -GAMMA * (arm_forward(q) - X_D)
    assert np.linalg.norm(traj.xdot[0] - v_L) > 1e-3  # the follower's share is missing


def test_aware_leader_with_linear_synergy_plans_with_J_L_plus_J_F_S():
    traj = pf.simulate(
        short_scenario(
            follower__type="linear-synergy",
            follower__synergy={"elbow": {"shoulder": 1.0}},
            leader__assumes="aware",
        )
    )
    S = np.array([[0.0, 1.0]])
    W_L = np.diag([1.0, 0.1])
    for k in (0, 1, 100):
        q = traj.q[k]
        J = arm_jacobian(q)
        J_seen = J[:, :2] + J[:, 2:] @ S
        Jp, N = weighted_pinv(J_seen, W_L)
        v_L = -GAMMA * (arm_forward(q) - X_D)
        expect = Jp @ v_L + N @ (-K[:2, :2] @ q[:2])
        np.testing.assert_allclose(traj.qdot[k, :2], expect, rtol=0, atol=1e-12)
    # the synergy q̇_3 = q̇_2, measured by the loop
    np.testing.assert_allclose(traj.qdot[:, 2], traj.qdot[:, 1], atol=1e-12)


@pytest.mark.parametrize(
    ("ftype", "check"),
    [
        ("synergy-only", "no_nullspace"),
        ("nullspace-only", "no_synergy"),
    ],
)
def test_paper_variants(ftype, check):
    scenario = short_scenario(follower__type=ftype)
    traj = pf.simulate(scenario)
    k = 100
    q = traj.q[k]
    J = arm_jacobian(q)
    Jp, N = weighted_pinv(J, W_LF)
    if check == "no_nullspace":
        expect = (Jp @ traj.v_F[k])[2]
    else:
        np.testing.assert_array_equal(traj.v_F, 0.0)
        expect = (N @ (-K @ q))[2]
    assert traj.qdot[k, 2] == pytest.approx(expect, abs=1e-12)


def test_free_flyer_root_runs_and_keeps_a_valid_configuration():
    traj = pf.simulate(
        short_scenario(
            model__free_flyer=True,
            partition__leader=["root_joint", "hip", "shoulder"],
            weights={"root_joint": 10.0},
            task__axes=["x", "y", "z"],
            task__targets=[[0.5, 0.0, 0.5]],
        )
    )
    quat = traj.q[:, 3:7]
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-9)
    model = pf.load_robot(PAPER_3LINK.parent / "../urdf/sagittal_arm.urdf", free_flyer=True).model
    for k in (0, 50):
        np.testing.assert_allclose(
            traj.q[k + 1], pin.integrate(model, traj.q[k], traj.qdot[k] * 0.01), atol=1e-12
        )
    assert np.linalg.norm(traj.x[-1] - [0.5, 0.0, 0.5]) < np.linalg.norm(
        traj.x[0] - [0.5, 0.0, 0.5]
    )


@pytest.mark.parametrize("ftype", ["intent-filter", "synergy-only", "nullspace-only"])
def test_compiled_and_plain_follower_ticks_agree(paper_run, ftype):
    s = short_scenario(follower__type=ftype)
    plain = pf.IntentFilterFollower(
        s.robot.model,
        s.partition,
        s.task,
        s.posture,
        W_LF.diagonal(),
        10.0,
        use_synergy=ftype != "nullspace-only",
        use_nullspace=ftype != "synergy-only",
        fast=False,
    )
    default = s.follower
    default.reset()
    xdot = None
    for k in range(0, 400):
        q = paper_run.q[k]
        a = plain.step(q, xdot, 0.01)
        b = default.step(q, xdot, 0.01)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
        np.testing.assert_allclose(default.v_F, plain.v_F, rtol=0, atol=1e-12)
        xdot = paper_run.xdot[k]
