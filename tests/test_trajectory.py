"""The trajectory record and its CSV contract."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CONTINUOUS_URDF, PAPER_3LINK, read_config, set_key

import pinfollow as pf
from pinfollow.trajectory import coordinate_names


def test_csv_round_trip_is_exact(tmp_path):
    traj = pf.simulate(pf.load_config(PAPER_3LINK, {"simulation.duration": 0.3}))
    traj.extra["cond"] = np.linspace(0, 1, len(traj)) / 3.0
    path = traj.write_csv(tmp_path / "out" / "trajectory.csv")
    back = pf.Trajectory.read_csv(path)
    for name in ("t", "q", "qdot", "x", "xdot", "v_F", "x_d"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert back.q_names == traj.q_names and back.qdot_names == traj.qdot_names
    assert back.axes == ["x", "z"]
    np.testing.assert_array_equal(back.extra["cond"], traj.extra["cond"])
    assert back.columns() == traj.columns()
    assert not list(path.parent.glob(".trajectory.csv.*"))  # no temporary file left


def test_columns_follow_the_contract():
    traj = pf.simulate(pf.load_config(PAPER_3LINK, {"simulation.duration": 0.02}))
    assert traj.columns()[:15] == [
        "t",
        "q.hip",
        "q.shoulder",
        "q.elbow",
        "qdot.hip",
        "qdot.shoulder",
        "qdot.elbow",
        "x.x",
        "x.z",
        "xdot.x",
        "xdot.z",
        "vF.x",
        "vF.z",
        "xd.x",
        "xd.z",
    ]
    assert traj.table().shape == (3, len(traj.columns()))
    assert traj.columns()[15:] == list(traj.extra)  # further columns come after the contract


def test_joints_with_several_coordinates_are_numbered(continuous_robot, free_flyer_arm):
    names = coordinate_names(continuous_robot.model, "q", tangent=False)
    assert names == ["q.j1", "q.wheel.0", "q.wheel.1", "q.slide", "q.roll.0", "q.roll.1"]
    assert coordinate_names(continuous_robot.model, "qdot", tangent=True) == [
        "qdot.j1",
        "qdot.wheel",
        "qdot.slide",
        "qdot.roll",
    ]
    ff = coordinate_names(free_flyer_arm.model, "qdot", tangent=True)
    assert ff[:6] == [f"qdot.root_joint.{i}" for i in range(6)] and ff[6] == "qdot.hip"


def test_continuous_joint_run_round_trips(tmp_path):
    cfg = set_key(read_config(PAPER_3LINK), "model.urdf", str(CONTINUOUS_URDF))
    cfg = set_key(cfg, "partition", {"leader": ["j1", "wheel"], "follower": ["roll"]})
    cfg = set_key(cfg, "task.frame", "tip")
    cfg = set_key(cfg, "task.axes", ["x", "y", "z"])
    cfg = set_key(cfg, "task.targets", [[0.3, 0.2, 0.6]])
    cfg = set_key(cfg, "posture", {"gains": {"j1": 1.0}})
    cfg = set_key(cfg, "weights", {})
    cfg = set_key(cfg, "simulation.initial", {"wheel": 0.5})
    cfg = set_key(cfg, "simulation.duration", 0.2)
    traj = pf.simulate(pf.build_scenario(cfg))
    assert traj.q.shape == (21, 6) and traj.qdot.shape == (21, 4)
    # the continuous joints stay on the unit circle
    np.testing.assert_allclose(np.linalg.norm(traj.q[:, 1:3], axis=1), 1.0, atol=1e-12)
    back = pf.Trajectory.read_csv(traj.write_csv(tmp_path / "c.csv"))
    np.testing.assert_array_equal(back.q, traj.q)
    assert back.q_names[1:3] == ["q.wheel.0", "q.wheel.1"]


def test_read_csv_errors(tmp_path):
    with pytest.raises(pf.PinfollowError, match="not found"):
        pf.Trajectory.read_csv(tmp_path / "none.csv")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(pf.PinfollowError, match="empty"):
        pf.Trajectory.read_csv(empty)
    missing = tmp_path / "missing.csv"
    missing.write_text("t,q.a,x.x,xdot.x,vF.x\n0,1,2,3,4\n")
    with pytest.raises(pf.PinfollowError, match="xd.x"):
        pf.Trajectory.read_csv(missing)
    text = tmp_path / "text.csv"
    text.write_text("t,x.x,xdot.x,vF.x,xd.x\n0,a,2,3,4\n")
    with pytest.raises(pf.PinfollowError, match="line 2, column 2: not a number"):
        pf.Trajectory.read_csv(text)
    no_t = tmp_path / "no_t.csv"
    no_t.write_text("x.x,xdot.x,vF.x,xd.x\n1,2,3,4\n")
    with pytest.raises(pf.PinfollowError, match="'t'"):
        pf.Trajectory.read_csv(no_t)


def test_head():
    traj = pf.simulate(pf.load_config(PAPER_3LINK, {"simulation.duration": 0.1}))
    h = traj.head(4)
    assert len(h) == 4 and h.dt == pytest.approx(0.01)
    np.testing.assert_array_equal(h.q, traj.q[:4])
