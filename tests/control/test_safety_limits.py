"""Joint limits: from the URDF, overridable, never exceeded; saturation redistributed and reported."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pinfollow as pf
from pinfollow.control.guard import Guard, GuardSettings
from pinfollow.law.inverse import Damping, WeightedInverse
from pinfollow.law.limits import joint_limits

ROOT = Path(__file__).resolve().parents[2]
PAPER_3LINK = ROOT / "configs" / "paper_3link.yaml"
DEFAULT = ROOT / "configs" / "sagittal_reach.yaml"


def test_limits_come_from_the_urdf():
    s = pf.load_config(PAPER_3LINK)
    lim = joint_limits(s.robot.model, ["hip", "shoulder", "elbow"])
    assert lim.names == ("hip", "shoulder", "elbow")
    np.testing.assert_allclose(lim.lower, [-1.2, -3.14159, -0.1])
    np.testing.assert_allclose(lim.upper, [1.2, 1.0, 2.6])
    np.testing.assert_allclose(lim.velocity, [2.0, 4.0, 3.0])
    assert s.controller.limits.names == ("elbow",)


def test_yaml_overrides_the_urdf_limits():
    s = pf.load_config(
        PAPER_3LINK,
        {"limits.position": {"elbow": [0.0, 1.0]}, "limits.velocity": {"elbow": 0.5}},
    )
    assert s.controller.limits.upper[0] == 1.0
    assert s.controller.limits.velocity[0] == 0.5
    assert s.config["limits"]["velocity"] == {"elbow": 0.5}


def test_velocity_bounds_contain_zero_and_respect_position_limits():
    s = pf.load_config(PAPER_3LINK)
    lim = s.controller.limits
    q = np.array([0.0, 0.0, 2.59])
    lo, hi = lim.velocity_bounds(q, 0.01)
    assert lo[0] == -3.0 and hi[0] == pytest.approx(1.0)  # 0.01 rad left over 0.01 s
    q_out = np.array([0.0, 0.0, 2.7])  # already past the upper limit: may stop or go back
    lo, hi = lim.velocity_bounds(q_out, 0.01)
    assert hi[0] == 0.0 and lo[0] == -3.0


def test_default_runs_are_unchanged_by_the_guard():
    for path in (PAPER_3LINK, DEFAULT):
        guarded = pf.load_config(path)
        a = pf.simulate(guarded)
        b = pf.simulate(pf.load_config(path, {"guard.enabled": False}))
        if guarded.controller.backend == "compiled":  # one kernel holds both
            np.testing.assert_array_equal(a.qdot, b.qdot)
        else:  # the guarded tick on floats, the bare one on the reference: to rounding
            np.testing.assert_allclose(a.qdot, b.qdot, rtol=1e-12, atol=1e-15)
        assert a.extra["sat.elbow"].sum() == 0


@pytest.mark.parametrize("strategy", ["redistribute", "scale", "clamp"])
def test_command_never_exceeds_velocity_or_position_limits(strategy):
    over = {
        "limits.velocity": {"elbow": 0.3},
        "limits.position": {"elbow": [-0.1, 1.2]},
        "limits.saturation": strategy,
    }
    s = pf.load_config(DEFAULT, over)
    traj = pf.simulate(s)
    elbow = traj.qdot[:, 2]
    assert np.all(np.abs(elbow) <= 0.3 + 1e-12)
    assert np.all(traj.q[:, 2] <= 1.2 + 1e-12)
    assert traj.extra["sat.elbow"].sum() > 0  # the run did saturate, and says so
    assert traj.info["guard"]["saturated"] == int(traj.extra["sat.elbow"].sum())
    assert np.all(traj.extra["sat.deficit"][traj.extra["sat.elbow"] == 0] == 0)


def two_joint_follower(**limits):
    """The 3-link arm with the hip as leader and shoulder + elbow as the follower."""
    over = {
        "partition.leader": ["hip"],
        "partition.follower": ["shoulder", "elbow"],
        "posture.gains": {"hip": 2.0},
        "guard.max_consecutive_faults": 5,
        **limits,
    }
    return pf.load_config(DEFAULT, over)


def test_redistribution_keeps_the_task_velocity_the_free_joint_can_give():
    s = two_joint_follower(**{"limits.velocity": {"elbow": 0.05}})
    g = s.controller
    q = np.array([0.0, -2.2, 1.2])
    g.reset()
    g.step(q, None, s.dt)
    g.v_F[:] = [0.2, 0.1]  # a strong intent estimate
    free = g.follower.step(q, None, s.dt).copy()
    assert abs(free[1]) > 0.05  # unlimited, the elbow would exceed
    u = g.step(q, None, s.dt)
    assert u[1] == pytest.approx(np.sign(free[1]) * 0.05)
    _, J = g.kinematics.evaluate(q)
    # with the elbow held, the shoulder solves the rest of eq. 4: closer to the intended
    # follower contribution than clipping the elbow alone
    clipped = np.array([free[0], u[1]])
    JF = J[:, 1:]
    target = JF @ free
    assert np.linalg.norm(JF @ u - target) < np.linalg.norm(JF @ clipped - target)
    assert g.last_record[g.diagnostic_names.index("sat.elbow")] == 1.0
    assert g.last_record[g.diagnostic_names.index("sat.shoulder")] == 0.0


def test_redistribution_matches_eq4_with_the_held_joint_frozen():
    s = two_joint_follower(**{"limits.velocity": {"elbow": 0.05}})
    g = s.controller
    q = np.array([0.0, -2.2, 1.2])
    g.reset()
    g.step(q, None, s.dt)
    g.v_F[:] = [0.2, 0.1]
    u = g.step(q, None, s.dt)
    _, J = g.kinematics.evaluate(q)
    w = g.follower.inverse.weights.copy()
    w[2] = np.inf
    hat = g.follower.posture.velocity(q)
    expected = WeightedInverse(w).solve(J, g.v_F - J[:, 2] * u[1], hat)
    assert u[0] == pytest.approx(expected[1], abs=1e-12)


def test_scale_keeps_the_direction_of_the_follower_command():
    s = two_joint_follower(**{"limits.velocity": {"elbow": 0.05}, "limits.saturation": "scale"})
    g = s.controller
    q = np.array([0.0, -2.2, 1.2])
    g.reset()
    g.step(q, None, s.dt)
    g.v_F[:] = [0.2, 0.1]
    free = g.follower.step(q, None, s.dt).copy()
    u = g.step(q, None, s.dt)
    assert abs(u[1]) == pytest.approx(0.05)
    assert u[0] / u[1] == pytest.approx(free[0] / free[1])


def test_guard_without_limits_only_checks_measurements():
    s = pf.load_config(PAPER_3LINK, {"limits.enabled": False})
    assert s.controller.limits is None and s.controller.observed is None


def test_nullspace_is_exact_away_from_singularities():
    """Damping acts only below the threshold: J N = 0 to machine precision above it."""
    rng = np.random.default_rng(1)
    inv = WeightedInverse(np.array([1.0, 0.1, 0.5]), Damping(1e-4, 1e-4))
    s = pf.load_config(PAPER_3LINK)
    for _ in range(50):
        q = rng.uniform([-1, -3, -0.1], [1, 1, 2.6])
        _, J = s.controller.kinematics.evaluate(q)
        Jp, N = inv.matrices(J)
        if inv.last_sigma >= 1e-4:
            assert inv.last_damping == 0.0
            np.testing.assert_allclose(J @ N, 0.0, atol=1e-12)
            np.testing.assert_allclose(J @ Jp, np.eye(2), atol=1e-10)


def test_damping_is_smooth_and_bounded_near_a_singularity():
    d = Damping(1e-3, 1e-4)
    sig = np.linspace(0, 2e-3, 201)
    lam = np.array([d.factor(x) for x in sig])
    assert lam[0] == 1e-4 and lam[-1] == 0.0
    assert np.all(np.diff(lam) <= 0)
    assert np.max(np.abs(np.diff(lam))) < 1e-5  # no jump


def test_guard_refuses_to_wrap_twice():
    s = pf.load_config(PAPER_3LINK)
    with pytest.raises(pf.PinfollowError, match="already guarded"):
        Guard(s.controller, GuardSettings(nominal_dt=0.01))


def test_margin_keeps_the_command_away_from_the_limit():
    s = pf.load_config(PAPER_3LINK, {"limits.margin": 0.05})
    lim = s.controller.limits
    lo, hi = lim.velocity_bounds(np.array([0.0, 0.0, 2.54]), 0.01)
    assert hi[0] == pytest.approx(1.0)  # 2.6 − 0.05 − 2.54 = 0.01 rad in 0.01 s
    lo, hi = lim.velocity_bounds(np.array([0.0, 0.0, 2.57]), 0.01)
    assert hi[0] == 0.0  # inside the margin: may only move back


def test_config_paths_are_relative_to_the_config_file(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "arm.urdf").write_text((ROOT / "urdf" / "sagittal_arm.urdf").read_text())
    text = PAPER_3LINK.read_text().replace("../urdf/sagittal_arm.urdf", "arm.urdf")
    (folder / "run.yaml").write_text(text)
    monkeypatch.chdir(tmp_path)  # not the config's folder
    s = pf.load_config(Path("study") / "run.yaml")
    assert s.robot.urdf_path == (folder / "arm.urdf").resolve()
