"""The MyoSuite configs' marker sets: the IK solves the independent coordinates through the couplings.

MyoSuite's ``myotorso_arm_r`` moves 31 joints by 7 coordinates (the lumbar vertebrae follow
the trunk's three, the clavicle and scapula the shoulder elevation: Pinocchio mimic
joints). The thorax and shoulder-girdle markers sit on coupled joints, so the markers'
Jacobian must be the one on the independent coordinates (``J_r = J C``); checked here
against finite differences, and the solution against the posture the markers were
placed from.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import yaml
from mocap_cases import REPO

from pinfollow import load_config
from pinfollow.cli import main
from pinfollow.mocap import MarkerIK, MarkerSet
from pinfollow.mocap.kinematics import MarkerKinematics
from pinfollow.mocap.synthetic import reaching, record, world_positions, world_to_lab
from pinfollow.mocap.writers import write_csv
from pinfollow.models.coupling import joint_values, mimic_of
from pinfollow.sim.loop import simulate

pytest.importorskip("mujoco", reason="needs the biomech extra (mujoco)")
pytest.importorskip("myo_sim", reason="needs the biomech extra (myo-sim)")

ELBOW = REPO / "configs" / "myo_prosthetic_elbow.yaml"
SUPERNUMERARY = REPO / "configs" / "myo_supernumerary_arm.yaml"
CONFIGS = {"elbow": ELBOW, "supernumerary": SUPERNUMERARY}
#: the markers on coupled joints: thorax (lumbar couplings), clavicle and scapula (rhythm);
#: with the arm locked (the supernumerary config) every marker on the person, and the
#: robot's base plate on the torso
ON_COUPLED = {
    "elbow": ("C7", "T8", "PX", "SC", "AC"),
    "supernumerary": ("C7", "T8", "PX", "SC", "AC", "UA", "EL", "EM", "FA", "RS", "US", "Z1_BASE"),
}


def scenario_of(name):
    s = load_config(CONFIGS[name])
    return s, s.robot.model, MarkerSet.from_config(s.config)


def postures(model, q0, n, seed):
    """``n`` postures about ``q0`` (±0.35 rad on every coordinate), inside the limits."""
    rng = np.random.default_rng(seed)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    return [
        np.clip(q0 + rng.uniform(-0.35, 0.35, model.nq), lo + 1e-3, hi - 1e-3) for _ in range(n)
    ]


@pytest.mark.parametrize("name", CONFIGS)
def test_the_markers_ride_on_coupled_joints(name):
    """Not a vacuous check: the thorax and girdle markers' joints are mimic joints."""
    _, model, markers = scenario_of(name)
    kin = MarkerKinematics(model, markers)
    for m, joint in zip(markers.names, kin.joints, strict=True):
        coupled = mimic_of(model, int(joint)) is not None
        assert coupled == (m in ON_COUPLED[name]), m
    assert model.nvExtended > model.nv


@pytest.mark.parametrize("name", CONFIGS)
def test_the_marker_jacobian_on_the_independent_coordinates_is_the_finite_difference(name):
    s, model, markers = scenario_of(name)
    kin = MarkerKinematics(model, markers)
    h = 1e-6
    for q in postures(model, s.q0, 3, seed=1):
        _, J = kin.evaluate(q)
        assert J.shape == (len(markers), 3, model.nv)
        for k in range(model.nv):
            dq = np.zeros(model.nv)
            dq[k] = h
            fd = (
                kin.positions(pin.integrate(model, q, dq))
                - kin.positions(pin.integrate(model, q, -dq))
            ) / (2 * h)
            np.testing.assert_allclose(J[:, :, k], fd, atol=1e-8)
        # the shoulder elevation moves the acromion through the rhythm (column nonzero)
    if name == "elbow":
        k = model.joints[model.getJointId("shoulder_elv_r")].idx_v
        assert np.linalg.norm(J[markers.names.index("AC"), :, k]) > 0.02


@pytest.mark.parametrize("name", CONFIGS)
def test_synthetic_markers_solve_back_to_the_true_independent_coordinates(name):
    """Markers placed from known postures (no noise, Y-up lab) → the IK from simulation.initial."""
    s, model, markers = scenario_of(name)
    truth = postures(model, s.q0, 6, seed=2)
    assert all(np.abs(q - s.q0).max() > 0.2 for q in truth)
    for q in truth:
        ik = MarkerIK(model, markers, q0=s.q0)
        lab = world_to_lab(markers, world_positions(model, markers, q))[0]
        frame = ik.solve(lab)
        assert frame.flags == 0 and not frame.held.any()
        np.testing.assert_allclose(frame.q, q, atol=1e-7)
        assert frame.rms < 1e-9
        # through the couplings: every coupled joint (31 of them moved) at its true value
        got, want = joint_values(model, frame.q), joint_values(model, q)
        assert got.keys() == want.keys() and len(got) > model.nq
        for joint, value in want.items():
            assert math.isclose(got[joint], value, abs_tol=1e-7), joint


def test_a_noisy_reach_is_within_what_the_noise_allows():
    """0.5 mm of noise on 11 markers: the angles within a few milliradians, none held."""
    s, model, markers = scenario_of("elbow")
    t = np.arange(0.0, 1.0, 0.01)
    Q = reaching(model, s.q0, t, amplitude=0.25)
    trial = record(model, markers, t, Q, noise=5e-4, seed=3)
    result = MarkerIK(model, markers, q0=s.q0).solve_trial(trial.select(markers.names), t)
    assert not result.held.any()
    rms = np.sqrt(((result.q - Q) ** 2).mean(axis=0))
    assert rms.max() < 0.01, rms
    assert 3e-4 < np.nanmean(result.rms) < 8e-4


@pytest.mark.parametrize("name", CONFIGS)
def test_check_passes_and_checks_the_marker_set(tmp_path, capsys, name):
    assert main(["check", str(CONFIGS[name])]) == 0
    assert f"{CONFIGS[name].name}: valid" in capsys.readouterr().out
    cfg = yaml.safe_load(CONFIGS[name].read_text())
    cfg["markers"]["set"]["AC"]["frame"] = "Shoulder_marker"
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(cfg, sort_keys=False))
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "markers.set.AC.frame" in err and "'Shoulder_marker_r'" in err
    assert "Traceback" not in err


def test_ik_on_a_synthetic_trial_writes_angles_a_recording_replays(tmp_path, capsys):
    s, model, markers = scenario_of("elbow")
    rate = 100.0
    t = np.arange(0.0, 1.5, 1 / rate)
    Q = reaching(model, s.q0, t, amplitude=0.25)
    write_csv(tmp_path / "reach.csv", record(model, markers, t, Q, noise=0.0))
    out = tmp_path / "ik"
    assert main(["ik", str(ELBOW), str(tmp_path / "reach.csv"), "--out", str(out)]) == 0
    assert "150 frames at 100 Hz, 11 markers" in capsys.readouterr().out
    lines = (out / "trajectory.csv").read_text().splitlines()
    names = [str(n) for n in model.names[1:] if mimic_of(model, model.getJointId(str(n))) is None]
    assert lines[0] == "t," + ",".join(f"q.{n}" for n in names)
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 0], t, atol=1e-9)
    np.testing.assert_allclose(rows[:, 1:], Q, atol=1e-6)
    # replayed as the leader: the six leader coordinates pass through the angles exactly
    replay = load_config(
        ELBOW,
        {
            "leader.type": "recorded",
            "leader.recording": str(out / "trajectory.csv"),
            "simulation.dt": 1 / rate,
            "simulation.duration": 1.4,
            "guard.enabled": False,
        },
    )
    traj = simulate(replay)
    leader = [model.joints[model.getJointId(j)].idx_q for j in s.config["partition"]["leader"]]
    n = len(traj)
    assert n == 141
    np.testing.assert_allclose(traj.q[:, leader], rows[:n, 1:][:, leader], atol=1e-12)


def test_the_forearm_hidden_holds_the_elbow_and_solves_the_rest():
    """The rank test on the coupled model: no forearm marker seen → the elbow (only) is held."""
    s, model, markers = scenario_of("elbow")
    q = postures(model, s.q0, 1, seed=4)[0]
    lab = world_to_lab(markers, world_positions(model, markers, q))[0]
    for name in ("FA", "RS", "US"):
        lab[markers.names.index(name)] = np.nan
    frame = MarkerIK(model, markers, q0=s.q0).solve(lab)
    elbow = model.joints[model.getJointId("elbow_flexion_r")].idx_v
    assert frame.held.tolist() == [k == elbow for k in range(model.nv)]
    assert frame.q[elbow] == s.q0[elbow]
    others = [k for k in range(model.nq) if k != elbow]
    np.testing.assert_allclose(frame.q[others], q[others], atol=1e-7)
    # and a set without them cannot determine the elbow at all: named by its coordinate
    upper = MarkerSet(
        tuple(m for m in markers.markers if m.name not in ("FA", "RS", "US")), markers.world
    )
    assert "elbow_flexion_r" in MarkerIK(model, upper, q0=s.q0).undetermined(s.q0)
