"""Targets out of reach: a sound bound, reported by check, and a run that ends with a warning."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from conftest import ARM_LENGTHS, CONFIGS, PAPER_1D, PAPER_3LINK
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinfollow as pf
from pinfollow.cli import main
from pinfollow.law.reach import reach_bound

FAR = {"task.targets": [[10.0, 10.0]], "simulation.duration": 2.0}


def test_the_bound_of_the_3link_arm_is_its_length_from_the_hip(arm):
    model = arm.model
    bound = reach_bound(
        model, model.getFrameId("hand"), ["hip", "shoulder", "elbow"], arm.neutral()
    )
    assert bound.radius == pytest.approx(ARM_LENGTHS.sum(), abs=1e-12)
    np.testing.assert_allclose(bound.center, [0.0, 0.0, 0.0], atol=1e-12)
    assert bound.first_joint == "hip" and bound.joints == ("hip", "shoulder", "elbow")
    # with the hip held, the ball is centred on the shoulder, 0.55 m
    held = reach_bound(model, model.getFrameId("hand"), ["shoulder", "elbow"], arm.neutral())
    assert held.radius == pytest.approx(0.55) and held.center[2] == pytest.approx(0.6)


def test_a_chain_that_translates_has_no_bound():
    s = pf.load_config(PAPER_1D)
    bound = reach_bound(s.robot.model, s.task.frame_id, ["q_L", "q_F"], s.q0)
    assert math.isinf(bound.radius) and bound.out_of_reach(np.array([[1e9]]), [0]) == []


SOUND_CONFIGS = [
    "paper_3link",
    "human_prosthetic_elbow",
    "human_prosthesis_attached",
    "ur5_base_leader",
]


@pytest.fixture(scope="module")
def scenarios():
    out = {}
    for name in SOUND_CONFIGS:
        try:
            out[name] = pf.load_config(CONFIGS / f"{name}.yaml")
        except pf.PinfollowError as exc:  # example-robot-data not installed
            out[name] = exc
    return out


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.sampled_from(SOUND_CONFIGS), st.integers(0, 2**32 - 1))
def test_the_bound_is_sound_no_configuration_reaches_beyond_it(scenarios, name, seed):
    s = scenarios[name]
    if isinstance(s, Exception):
        pytest.skip(str(s))
    model = s.robot.model
    active = s.partition.leader_names + s.partition.follower_names
    bound = reach_bound(model, s.task.frame_id, active, s.q0)
    rng = np.random.default_rng(seed)
    v = np.zeros(model.nv)
    v[s.partition.active_idx] = rng.uniform(-np.pi, np.pi, s.partition.n_active) * 3
    q = pin.integrate(model, s.q0, v)  # any configuration of the moving joints
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    assert (
        np.linalg.norm(data.oMf[s.task.frame_id].translation - bound.center) <= bound.radius + 1e-9
    )


def test_check_reports_a_target_out_of_reach(capsys):
    assert main(["check", str(PAPER_3LINK), "--set", "task.targets=[[0.5, 0.5], [10, 10]]"]) == 0
    out, err = capsys.readouterr()
    assert (
        "reach      frame 'hand' within 1.15 m of joint 'hip'; "
        "targets out of reach: target 1 of 2 (task.targets[1])" in out
    )
    says = "task.targets[1] = [10, 10] is out of reach: 14.14 m from the hip joint"
    assert f"warning: {PAPER_3LINK}: {says}" in err


def test_a_reachable_target_on_the_boundary_is_not_flagged():
    with warnings.catch_warnings():
        warnings.simplefilter("error", pf.PinfollowWarning)
        s = pf.load_config(PAPER_3LINK, {"task.targets": [[0.0, 1.15]], "simulation.duration": 0.1})
    assert s.out_of_reach == []


def test_a_run_to_a_target_out_of_reach_ends_with_its_files_and_a_warning(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", str(PAPER_3LINK), "--out", str(out), "--set", "task.targets=[[10, 10]]"]
    assert main([*args, "--set", "simulation.duration=3"]) == 0
    printed, err = capsys.readouterr()
    assert "task.targets[0] = [10, 10] is out of reach" in err
    assert "warning: target(s) 0 out of the chain's reach" in printed
    assert "faulty ticks: none" in printed
    assert sorted(p.name for p in out.iterdir()) == [
        "config.yaml", "metrics.json", "trajectory.csv", "trajectory.png"
    ]  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["targets_out_of_reach"] == 1.0 and "status" not in metrics
    # the hand ends stretched towards the target: 14.14 m away, at most 1.15 m from the hip
    assert metrics["final_error"] >= np.hypot(10, 10) - 1.15 - 1e-9


def test_the_simulated_leader_keeps_to_its_velocity_limits():
    s = pf.load_config(PAPER_3LINK, {"task.targets": [[10.0, 10.0]], "simulation.duration": 3.0})
    traj = pf.simulate(s)
    limit = s.leader_speed_limit
    np.testing.assert_array_equal(limit, [2.0, 4.0])  # hip and shoulder of the URDF
    qdot_L = traj.qdot[:, s.partition.leader_idx]
    assert np.all(np.abs(qdot_L) <= limit * (1 + 1e-12))
    assert traj.info["leader_speed_capped"] > 0
    assert np.max(np.abs(qdot_L) / limit) == pytest.approx(1.0)  # it runs at its limit
    assert np.all(traj.extra["fault"] == 0)


@pytest.mark.parametrize("name", sorted(p.stem for p in CONFIGS.glob("*.yaml")))
def test_bundled_configs_reach_their_targets_and_never_cap_the_leader(name):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", pf.PinfollowWarning)
            s = pf.load_config(CONFIGS / f"{name}.yaml", {"simulation.duration": 2.0})
    except pf.ModelError as exc:
        pytest.skip(str(exc))
    except pf.ConfigError as exc:  # a model of an extra (model.mjcf without MuJoCo)
        if "is not installed: pip install" not in str(exc):
            raise
        pytest.skip(str(exc))
    assert s.out_of_reach == []
    traj = pf.simulate(s)
    assert traj.info.get("leader_speed_capped", 0) == 0  # so their runs are unchanged
