"""The trajectory record and its CSV contract."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CONTINUOUS_URDF, DELETE, PAPER_3LINK, read_config, set_key

import pinfollow as pf
from pinfollow.sim.trajectory import coordinate_names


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


def continuous_config(duration: float = 0.2) -> dict:
    """The continuous-joint arm: j1 and wheel (continuous) lead, roll (continuous) follows."""
    cfg = set_key(read_config(PAPER_3LINK), "model.urdf", str(CONTINUOUS_URDF))
    cfg = set_key(cfg, "markers", DELETE)  # the paper's marker set is on the 3-link arm's frames
    cfg = set_key(cfg, "partition", {"leader": ["j1", "wheel"], "follower": ["roll"]})
    cfg = set_key(cfg, "task.frame", "tip")
    cfg = set_key(cfg, "task.axes", ["x", "y", "z"])
    cfg = set_key(cfg, "task.targets", [[0.3, 0.2, 0.6]])
    cfg = set_key(cfg, "posture", {"gains": {"j1": 1.0}})
    cfg = set_key(cfg, "weights", {})
    cfg = set_key(cfg, "simulation.initial", {"wheel": 0.5, "roll": -3.0})
    return set_key(cfg, "simulation.duration", duration)


def test_continuous_joint_run_round_trips(tmp_path):
    traj = pf.simulate(pf.build_scenario(continuous_config()))
    assert traj.q.shape == (21, 6) and traj.qdot.shape == (21, 4)
    # the continuous joints stay on the unit circle
    np.testing.assert_allclose(np.linalg.norm(traj.q[:, 1:3], axis=1), 1.0, atol=1e-12)
    back = pf.Trajectory.read_csv(traj.write_csv(tmp_path / "c.csv"))
    np.testing.assert_array_equal(back.q, traj.q)
    assert back.q_names == traj.q_names
    assert back.q_names[1:3] == ["q.wheel.0", "q.wheel.1"]
    assert back.columns() == traj.columns()


def test_a_continuous_joint_is_shown_by_its_angle(tmp_path):
    traj = pf.simulate(pf.build_scenario(continuous_config()))
    # the CSV: the angle as the joint's column, then the coordinates a replay needs
    assert traj.columns()[1:9] == [
        "q.j1", "q.wheel", "q.wheel.0", "q.wheel.1", "q.slide", "q.roll", "q.roll.0", "q.roll.1",
    ]  # fmt: skip
    table = traj.table()
    theta = np.arctan2(traj.q[:, 2], traj.q[:, 1])
    np.testing.assert_array_equal(table[:, 2], theta)
    assert theta[0] == pytest.approx(0.5, abs=1e-15)  # the initial angle, as configured
    names, positions = traj.positions()
    assert names == ["q.j1", "q.wheel", "q.slide", "q.roll"]
    np.testing.assert_allclose(np.cos(positions[:, 1]), traj.q[:, 1], atol=1e-15)
    np.testing.assert_allclose(np.sin(positions[:, 3]), traj.q[:, 5], atol=1e-15)
    # metrics by angle: (1/T)∫|θ| dt as a left Riemann sum, one figure per joint
    m = traj.metrics()
    assert m["mean_abs_q.wheel"] == pytest.approx(np.abs(theta[:-1]).mean(), rel=1e-12)
    assert "mean_abs_q.wheel.0" not in m and "mean_abs_q.roll.1" not in m
    assert m["mean_abs_q.roll"] == pytest.approx(3.0, abs=0.1)


def test_an_angle_is_unwrapped_for_a_plot_only():
    t = np.arange(5.0)
    theta = np.array([3.0, 3.1, 3.2, 3.3, 3.4])  # past pi
    traj = pf.Trajectory(
        t=t, q=np.column_stack([np.cos(theta), np.sin(theta)]), qdot=np.full((5, 1), 0.1),
        x=np.zeros((5, 1)), xdot=np.zeros((5, 1)), v_F=np.zeros((5, 1)), x_d=np.zeros((5, 1)),
        q_names=["q.c.0", "q.c.1"], qdot_names=["qdot.c"], axes=["x"],
    )  # fmt: skip
    wrapped = traj.positions()[1][:, 0]
    assert wrapped.max() <= np.pi and wrapped[-1] == pytest.approx(3.4 - 2 * np.pi)
    np.testing.assert_allclose(traj.positions(unwrap=True)[1][:, 0], theta, atol=1e-12)


def test_old_files_without_the_angle_column_read_the_same(tmp_path):
    traj = pf.simulate(pf.build_scenario(continuous_config()))
    new = traj.write_csv(tmp_path / "new.csv")
    lines = new.read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, h in enumerate(header) if h not in ("q.wheel", "q.roll")]
    old = tmp_path / "old.csv"
    old.write_text("\n".join(",".join(line.split(",")[i] for i in keep) for line in lines) + "\n")
    a, b = pf.Trajectory.read_csv(new), pf.Trajectory.read_csv(old)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.q_names == b.q_names and a.columns() == b.columns()


def test_a_revolute_joint_named_like_a_coordinate_is_not_an_angle():
    """``q.a.0`` / ``q.a.1`` of two revolute joints named ``a.0`` and ``a.1``: no ``qdot.a``."""
    names = ["q.a.0", "q.a.1"]
    assert pf.sim.trajectory.angle_joints(names, ["qdot.a.0", "qdot.a.1"]) == {}
    assert pf.sim.trajectory.angle_joints(names, ["qdot.a"]) == {"a": (0, 1)}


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


def test_a_continuous_run_through_the_command_line_and_its_replay(tmp_path, capsys):
    import yaml

    from pinfollow.cli import main

    config = tmp_path / "continuous.yaml"
    config.write_text(yaml.safe_dump(continuous_config(duration=0.5)))
    out = tmp_path / "run"
    assert main(["run", str(config), "--out", str(out)]) == 0  # the plot too
    lines = capsys.readouterr().out.splitlines()
    assert any(line.split()[:1] == ["mean_abs_q.roll"] and line.endswith("(follower)")
               for line in lines)  # fmt: skip
    assert not any("mean_abs_q.roll.0" in line for line in lines)
    assert (out / "trajectory.png").stat().st_size > 0
    pytest.importorskip("meshcat")
    html = tmp_path / "replay.html"
    assert main(["view", str(out), "--html", str(html)]) == 0
    assert html.stat().st_size > 0
