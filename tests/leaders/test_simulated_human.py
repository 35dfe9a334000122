"""The simulated participant and the recorded leader."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import pinfollow as pf
from pinfollow.agents.human import Participant, draw_participants, minimum_jerk
from pinfollow.errors import ConfigError, PinfollowError
from pinfollow.leaders import SimulatedHuman

ROOT = Path(__file__).resolve().parents[2]
EXP = ROOT / "configs" / "experiment_3link.yaml"
QUIET = {"noise": 0.0, "signal_noise": 0.0, "delay": 0.0, "reaching": "proportional"}


def short(**over):
    base = {"simulation.duration": 1.0, "task.targets": [[0.4, 0.5]], "task.target_duration": 1.0}
    return {**base, **over}


def participant(**kw):
    return {**Participant().to_mapping(), "weights": {}, "posture_gains": {}, **kw}


def test_same_seed_same_participants_different_seed_different():
    a, b, c = draw_participants(4, 7), draw_participants(4, 7), draw_participants(4, 8)
    assert a == b
    assert a != c
    assert len({p.delay for p in a}) == 4  # the participants differ from each other
    assert draw_participants(2, 7) == a[:2]  # participant i does not depend on n


def test_draw_keeps_the_hip_as_unit_and_scales_around_the_base():
    base = Participant(weights={"hip": 1.0, "elbow": 0.15}, posture_gains={"hip": 2.0})
    people = draw_participants(50, 1, base)
    assert all(p.weights["hip"] == 1.0 for p in people)
    assert 0.08 < np.median([p.weights["elbow"] for p in people]) < 0.25
    with pytest.raises(PinfollowError, match="positive integer"):
        draw_participants(0, 1)


def test_same_seed_same_run_and_noise_seed_matters():
    over = short(**{"leader.participant": participant(seed=3)})
    t1 = pf.simulate(pf.load_config(EXP, over))
    t2 = pf.simulate(pf.load_config(EXP, over))
    np.testing.assert_array_equal(t1.q, t2.q)
    t3 = pf.simulate(pf.load_config(EXP, short(**{"leader.participant": participant(seed=4)})))
    assert np.abs(t3.q - t1.q).max() > 1e-6
    # reset() restarts the noise: a second simulate of the same scenario is identical
    s = pf.load_config(EXP, over)
    np.testing.assert_array_equal(pf.simulate(s).q, pf.simulate(s).q)


def test_aware_participant_with_fixed_elbow_achieves_first_order_reach():
    """FE, aware, no delay/noise: J_L q̇_L = −γ e, so ‖e‖ decays as (1 − γ dt)^k."""
    over = short(
        **{
            "follower.type": "fixed",
            "leader.assumes": "aware",
            "leader.participant": participant(**QUIET, max_speed=100.0),
        }
    )
    s = pf.load_config(EXP, over)
    tr = pf.simulate(s)
    np.testing.assert_allclose(tr.qdot[:, 2], 0.0)
    err = np.linalg.norm(tr.x - tr.x_d, axis=1)
    k = np.arange(len(tr))
    np.testing.assert_allclose(err, err[0] * (1 - 2.0 * 0.02) ** k, rtol=0.02)


def test_hc_participant_moves_every_joint_itself():
    over = short(**{"follower.type": "centralized", "leader.participant": participant(**QUIET)})
    s = pf.load_config(EXP, over)
    assert isinstance(s.leader, SimulatedHuman) and s.leader.mode == "all"
    tr = pf.simulate(s)
    assert np.abs(tr.qdot[:, 2]).max() > 0.01
    err = np.linalg.norm(tr.x - tr.x_d, axis=1)
    assert err[-1] < 0.25 * err[0]


def test_reaction_delay_and_speed_bound():
    """After a target switch the participant keeps its old goal for τ; speeds stay bounded."""
    p = participant(delay=0.1, noise=0.0, signal_noise=0.0, max_speed=0.5, reaching="proportional")
    over = {
        "task.targets": [[0.4, 0.5], [0.3, 0.7]],
        "task.target_duration": 0.5,
        "simulation.duration": 1.0,
        "follower.type": "fixed",
        "leader.assumes": "aware",
        "leader.participant": p,
    }
    s = pf.load_config(EXP, over)
    tr = pf.simulate(s)
    assert np.abs(tr.qdot[:, :2]).max() <= 0.5 + 1e-12
    # the same run with the switch removed agrees until 0.5 s + τ, not after
    same = pf.simulate(pf.load_config(EXP, {**over, "task.targets": [[0.4, 0.5], [0.4, 0.5]]}))
    k_switch, k_seen = 25, 25 + 5
    np.testing.assert_array_equal(tr.q[: k_seen + 1], same.q[: k_seen + 1])
    assert np.abs(tr.q[k_seen + 2] - same.q[k_seen + 2]).max() > 0
    assert k_switch < k_seen


def test_minimum_jerk_profile_is_bell_shaped():
    s = np.linspace(0, 1, 101)
    pos, vel = zip(*(minimum_jerk(v) for v in s), strict=True)
    assert pos[0] == 0 and math.isclose(pos[-1], 1.0)
    assert np.argmax(vel) == 50 and vel[0] == 0 and vel[-1] == 0
    assert math.isclose(minimum_jerk(0.5)[1], 1.875)


def test_participant_config_errors_name_the_key():
    with pytest.raises(ConfigError, match=r"leader\.participant.*unknown key"):
        pf.load_config(EXP, short(**{"leader.participant": {"delai": 0.1}}))
    with pytest.raises(ConfigError, match=r"leader\.participant.*delay"):
        pf.load_config(EXP, short(**{"leader.participant": {"delay": -0.1}}))
    with pytest.raises(ConfigError, match=r"leader\.participant.*reaching"):
        pf.load_config(EXP, short(**{"leader.participant": {"reaching": "fast"}}))
    with pytest.raises(ConfigError, match="leader.type"):
        pf.load_config(EXP, {"leader.type": "robot"})


def write_recording(path: Path) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, 1.2, 0.013)  # not the loop's grid
    q = np.column_stack([0.1 * np.sin(3 * t), -2.7 + 0.4 * t**2])
    with path.open("w") as fh:
        fh.write("t,shoulder,q.hip,unused\n")  # both column styles, any order
        for ti, (h, s) in zip(t, q, strict=True):
            fh.write(f"{float(ti)!r},{float(s)!r},{float(h)!r},0\n")
    return t, q


def recorded_config(tmp_path: Path, recording: str) -> dict:
    import yaml

    cfg = yaml.safe_load(EXP.read_text())
    cfg["model"]["urdf"] = str(ROOT / "urdf" / "sagittal_arm.urdf")
    cfg["leader"] = {"type": "recorded", "recording": recording}
    cfg["simulation"]["duration"] = 1.5
    return cfg


def test_recorded_leader_replays_the_recording_exactly(tmp_path):
    t, q = write_recording(tmp_path / "rec.csv")
    cfg = recorded_config(tmp_path, "rec.csv")
    s = pf.build_scenario(cfg, base_dir=tmp_path)
    tr = pf.simulate(s)
    expected = np.column_stack([np.interp(tr.t, t, q[:, i]) for i in range(2)])
    np.testing.assert_allclose(tr.q[:, :2], expected, atol=1e-12, rtol=0)
    assert np.abs(tr.qdot[:, 2]).max() > 1e-3  # the follower reacts to the replayed motion
    assert s.config["simulation"]["initial"]["hip"] == q[0, 0]


def test_recorded_leader_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"leader\.recording.*not found"):
        pf.build_scenario(recorded_config(tmp_path, "missing.csv"), base_dir=tmp_path)
    (tmp_path / "bad.csv").write_text("t,q.hip\n0,0\n0.1,0\n")
    with pytest.raises(ConfigError, match=r"leader\.recording.*shoulder"):
        pf.build_scenario(recorded_config(tmp_path, "bad.csv"), base_dir=tmp_path)


def test_bundled_example_recording_runs():
    s = pf.load_config(ROOT / "configs" / "recorded_3link.yaml", {"simulation.duration": 1.0})
    tr = pf.simulate(s)
    assert tr.metrics()["distance_error"] > 0


def _reach_behind(joint_limits: bool):
    """A participant reaching for a point behind the body, low: the shoulder must turn
    past -pi (arm down and back), outside the URDF's range [-3.14159, 1.0]."""
    over = {
        "task.targets": [[-0.3, 0.15]],
        "simulation.duration": 6.0,
        "follower.type": "fixed",
        "leader.participant.joint_limits": joint_limits,
    }
    return pf.simulate(pf.load_config(ROOT / "configs" / "experiment_3link.yaml", over))


def test_participant_stays_in_its_range_of_motion():
    """The URDF's joint limits are the participant's range of motion: it stops there."""
    free = _reach_behind(joint_limits=False)
    bounded = _reach_behind(joint_limits=True)
    hip, shoulder = free.q_names.index("q.hip"), free.q_names.index("q.shoulder")
    assert free.q[:, shoulder].min() < -3.5  # the reach needs more than the range
    assert bounded.q[:, shoulder].min() >= -3.14159 - 1e-9
    assert np.abs(bounded.q[:, hip]).max() <= 1.2 + 1e-9
    assert bounded.metrics()["final_error"] > free.metrics()["final_error"]  # it cannot get there
