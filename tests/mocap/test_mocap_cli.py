"""``pinfollow ik``: the folder it writes, its replay as a recording, every bad input (exit 2)."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import yaml
from mocap_cases import ARM_Q0, ARM_SET, HUMAN_SET, REPO, Y_UP, arm_model, arm_motion

from pinfollow import load_config
from pinfollow.cli import main
from pinfollow.mocap import MarkerIK, MarkerSet, MarkerTrial
from pinfollow.mocap.synthetic import main as synthetic_main
from pinfollow.mocap.synthetic import record
from pinfollow.mocap.writers import write_c3d, write_csv, write_xdf_trial
from pinfollow.mocap.xdf import XdfStream, write_xdf
from pinfollow.sim.loop import simulate

pytest.importorskip("ezc3d")
pytest.importorskip("pyxdf")

CONFIG = REPO / "configs" / "experiment_3link.yaml"
RATE = 200.0


def set_of(config=CONFIG) -> MarkerSet:
    return MarkerSet.from_config(load_config(config).config)


def trial_of(duration=2.0, q=None, **kwargs) -> MarkerTrial:
    t = np.arange(0, duration, 1 / RATE)
    Q = arm_motion(t) if q is None else np.tile(q, (t.size, 1))
    return record(arm_model(), set_of(), t, Q, **kwargs)


def config_with(tmp_path, change) -> str:
    cfg = yaml.safe_load(CONFIG.read_text())
    cfg["model"]["urdf"] = str(REPO / "urdf" / "sagittal_arm.urdf")
    change(cfg)
    path = tmp_path / "lab.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return str(path)


def fails(capsys, *argv) -> str:
    """Run ``pinfollow`` expecting exit 2; the one-paragraph message it printed."""
    assert main(list(argv)) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
    return err


def test_ik_writes_angles_a_recording_replays(tmp_path, capsys):
    t = np.arange(0, 3.0, 1 / RATE)
    Q = arm_motion(t)
    trial = record(arm_model(), set_of(), t, Q, occluded={"ELBOW": (1.0, 1.2)})
    write_c3d(tmp_path / "reach.c3d", trial)
    out = tmp_path / "ik"
    assert main(["ik", str(CONFIG), str(tmp_path / "reach.c3d"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "600 frames at 200 Hz, 4 markers; RMS error" in printed
    assert sorted(p.name for p in out.iterdir()) == [
        "ik.json", "markers.yaml", "residual.png", "trajectory.csv",
    ]  # fmt: skip
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header == "t,q.hip,q.shoulder,q.elbow"
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 0], t, atol=1e-9)
    assert np.sqrt(((rows[:, 1:] - Q) ** 2).mean()) < 0.005
    report = json.loads((out / "ik.json").read_text())
    assert report["frames"] == 600 and report["markers"] == ["HIP", "SHOULDER", "ELBOW", "WRIST"]
    assert report["flagged"]["occluded"] == 41 and report["flagged"]["held"] == 0
    assert report["gaps"]["ELBOW"] == [[1.0, 1.2]] and report["gaps"]["HIP"] == []
    assert report["flagged_spans"]["occluded"] == [[1.0, 1.2]]
    assert report["flagged_spans"]["held"] == []
    assert 0.4e-3 < report["rms_m"] < 1.2e-3
    assert (out / "residual.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = MarkerSet.from_mapping(yaml.safe_load((out / "markers.yaml").read_text())["markers"])
    assert again == set_of()
    # replayed as the leader of a run: the leader joints pass through the angles exactly
    s = load_config(
        CONFIG,
        {
            "leader.type": "recorded",
            "leader.recording": str(out / "trajectory.csv"),
            "simulation.dt": 1 / RATE,
            "simulation.duration": 2.9,
            "guard.enabled": False,
        },
    )
    traj = simulate(s)
    n = len(traj)
    np.testing.assert_allclose(traj.q[:, :2], rows[:n, 1:3], atol=1e-12)


def test_static_calibration_and_pose(tmp_path, capsys):
    def drop_wrist(cfg):
        del cfg["markers"]["set"]["WRIST"]["at"]

    config = config_with(tmp_path, drop_wrist)
    pose = ARM_Q0 + np.array([0.1, 0.3, 0.2])
    write_c3d(tmp_path / "static.c3d", trial_of(1.0, q=pose, seed=5))
    write_c3d(tmp_path / "reach.c3d", trial_of(1.0))
    out = tmp_path / "ik"
    argv = ["ik", config, str(tmp_path / "reach.c3d"), "--static", str(tmp_path / "static.c3d")]
    poses = [
        f"--pose={j}={float(v)!r}" for j, v in zip(("hip", "shoulder", "elbow"), pose, strict=True)
    ]
    assert main([*argv, *poses, "--out", str(out)]) == 0
    capsys.readouterr()
    calibrated = yaml.safe_load((out / "markers.yaml").read_text())["markers"]["set"]["WRIST"]["at"]
    np.testing.assert_allclose(calibrated, set_of().marker("WRIST").at, atol=2e-4)
    report = json.loads((out / "ik.json").read_text())
    assert report["static"]["calibrated"] == ["WRIST"] and report["static"]["frames"] == 200
    assert report["posture"]["shoulder"] == pytest.approx(pose[1])
    # without --static the offset left out is refused
    err = fails(capsys, "ik", config, str(tmp_path / "reach.c3d"), "--out", str(tmp_path / "x"))
    assert "lab.yaml: markers.set: marker(s) WRIST have no `at`, and no static trial" in err
    # calibrated at the config's own posture, which is not the one the static trial held:
    # the markers whose offsets are known then disagree with the model, and ik.json says so
    assert main([*argv, "--out", str(tmp_path / "wrong")]) == 0
    capsys.readouterr()
    wrong = json.loads((tmp_path / "wrong" / "ik.json").read_text())["static"]["residual_m"]
    assert wrong["ELBOW"] > 0.05 > report["static"]["residual_m"]["ELBOW"]


def test_bad_inputs_exit_2_naming_the_file_and_writing_nothing(tmp_path, capsys, monkeypatch):
    good = tmp_path / "reach.c3d"
    write_c3d(good, trial_of(0.5))
    out = tmp_path / "out"

    def ik(*argv):
        message = fails(capsys, "ik", *argv, "--out", str(out))
        assert not out.exists()  # nothing half written
        return message

    # a C3D without a marker the set names: the labels it has
    partial = trial_of(0.5)
    keep = [0, 1, 2]
    write_c3d(
        tmp_path / "three.c3d",
        MarkerTrial(partial.t, partial.labels[:3], partial.positions[:, keep]),
    )
    err = ik(str(CONFIG), str(tmp_path / "three.c3d"))
    assert "three.c3d: no marker WRIST in the trial. It has HIP, SHOULDER, ELBOW" in err
    # no units
    write_c3d(tmp_path / "nounit.c3d", trial_of(0.5), unit="")
    assert "nounit.c3d: POINT:UNITS is missing or empty" in ik(
        str(CONFIG), str(tmp_path / "nounit.c3d")
    )
    # a marker on an unknown frame
    config = config_with(tmp_path, lambda c: c["markers"]["set"]["WRIST"].update(frame="forarm"))
    err = ik(config, str(good))
    assert (
        "lab.yaml: markers.set.WRIST.frame: unknown frame 'forarm'. Did you mean 'forearm'" in err
    )
    assert "a marker set belongs to its model" in err and "--set markers=null" in err
    # every marker missing in a frame
    gap = trial_of(0.5)
    positions = gap.positions.copy()
    positions[10:13] = np.nan
    write_csv(tmp_path / "gap.csv", MarkerTrial(gap.t, gap.labels, positions))
    err = ik(str(CONFIG), str(tmp_path / "gap.csv"))
    assert "gap.csv: no marker of the set is seen in 3 frame(s): 10-12 (t = 0.05-0.06 s)" in err
    # NaN is a marker not seen; inf is refused
    text = (tmp_path / "gap.csv").read_text().splitlines()
    cells = text[20].split(",")  # frame 19
    cells[2] = "inf"  # HIP.y
    text[20] = ",".join(cells)
    (tmp_path / "inf.csv").write_text("\n".join(text) + "\n")
    assert "inf.csv: marker HIP is infinite in frame 19" in ik(
        str(CONFIG), str(tmp_path / "inf.csv")
    )
    # a file that is not what its suffix says
    (tmp_path / "text.c3d").write_text("t,HIP.x\n")
    assert "text.c3d: not a C3D file" in ik(str(CONFIG), str(tmp_path / "text.c3d"))
    (tmp_path / "c3d.xdf").write_bytes(good.read_bytes())
    assert "c3d.xdf: not an XDF file" in ik(str(CONFIG), str(tmp_path / "c3d.xdf"))
    # a static trial that moves: how much
    write_c3d(tmp_path / "moving.c3d", trial_of(1.0))
    err = ik(str(CONFIG), str(good), "--static", str(tmp_path / "moving.c3d"))
    assert "moving.c3d: the static trial moves: " in err and " mm from its mean position" in err
    # markers that cannot determine the joints at all
    config = config_with(
        tmp_path, lambda c: [c["markers"]["set"].pop(k) for k in ("ELBOW", "WRIST")]
    )
    err = ik(config, str(good))
    assert "lab.yaml: markers.set: the markers cannot determine the joints" in err
    assert "shoulder, elbow" in err or "elbow, shoulder" in err
    # an XDF without a Mocap stream: its streams
    write_xdf(tmp_path / "eeg.xdf", [XdfStream("amp", "EEG", np.zeros((3, 2)), np.arange(3.0))])
    assert "eeg.xdf: no stream of type Mocap; its streams: amp (type EEG)" in ik(
        str(CONFIG), str(tmp_path / "eeg.xdf")
    )
    # a config without markers:
    err = ik(str(REPO / "configs" / "sagittal_reach.yaml"), str(good))
    assert "sagittal_reach.yaml: markers: missing section" in err
    # an unknown joint in --pose
    assert "--pose elbw: unknown joint 'elbw'. Did you mean 'elbow'" in ik(
        str(CONFIG), str(good), "--pose", "elbw=0.3"
    )
    # a --pose beyond the joint's limits, or of the wrong size
    assert "--pose elbow: 9 is beyond the joint's limits [-0.1, 2.6]" in ik(
        str(CONFIG), str(good), "--pose", "elbow=9"
    )
    assert "--pose elbow: joint 'elbow' has 1 configuration coordinates" in ik(
        str(CONFIG), str(good), "--pose", "elbow=[1, 2]"
    )
    # a trial that is not there, or of another kind
    assert "missing.c3d: no such file" in ik(str(CONFIG), str(tmp_path / "missing.c3d"))
    assert "got the suffix '.txt'" in ik(str(CONFIG), str(tmp_path / "reach.txt"))
    # the extra missing: what to install
    monkeypatch.setitem(sys.modules, "ezc3d", None)
    err = ik(str(CONFIG), str(good))
    assert "reach.c3d: reading a .c3d file needs ezc3d, which is not installed" in err
    assert "install it with: pip install 'pinfollow[mocap]'" in err


def test_an_xdf_trial_with_its_stream_named(tmp_path, capsys):
    trial = trial_of(1.0)
    other = XdfStream("amp", "EEG", np.zeros((3, 2)), np.arange(3.0))
    write_xdf_trial(tmp_path / "session.xdf", trial, name="Motive", others=[other])
    out = tmp_path / "ik"
    assert (
        main(
            [
                "ik",
                str(CONFIG),
                str(tmp_path / "session.xdf"),
                "--stream",
                "Motive",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    capsys.readouterr()
    report = json.loads((out / "ik.json").read_text())
    assert report["stream"] == "Motive" and report["frames"] == 200


BUNDLED = ("paper_3link", "experiment_3link", "human_prosthetic_elbow", "human_participant_elbow")


@pytest.mark.parametrize("name", BUNDLED)
def test_the_bundled_marker_sets_are_the_documented_ones_and_determine_the_joints(name):
    scenario = load_config(REPO / "configs" / f"{name}.yaml")
    markers = MarkerSet.from_config(scenario.config)
    spec = HUMAN_SET if name.startswith("human") else ARM_SET
    assert markers.names == tuple(spec)
    for marker in markers.markers:
        assert (marker.frame, tuple(marker.at)) == spec[marker.name]
    np.testing.assert_allclose(markers.world.rotation, Y_UP.rotation, atol=1e-15)
    ik = MarkerIK(scenario.robot.model, markers, q0=scenario.q0)
    assert ik.undetermined(scenario.q0) == []
    assert ik.sensitivity(scenario.q0) > ik.settings.min_sensitivity


@pytest.mark.parametrize("suffix", [".c3d", ".xdf", ".csv"])
def test_the_3d_human_from_each_format_written_by_the_synthetic_recorder(tmp_path, capsys, suffix):
    """The recorder's CLI writes a reach of the human's 12 markers (0.5 mm noise, Motive's
    Y-up lab, the elbow marker hidden for 0.2 s) and its true angles; `pinfollow ik` gets
    them back within what the noise allows."""
    config = str(REPO / "configs" / "human_prosthetic_elbow.yaml")
    trial = tmp_path / f"reach{suffix}"
    truth = tmp_path / "truth.csv"
    argv = [config, str(trial), "--duration", "2", "--hide", "EL:0.5:0.701", "--truth", str(truth)]
    assert synthetic_main(argv) == 0
    assert main(["ik", config, str(trial), "--out", str(tmp_path / "ik")]) == 0
    capsys.readouterr()
    got = np.loadtxt(tmp_path / "ik" / "trajectory.csv", delimiter=",", skiprows=1)
    want = np.loadtxt(truth, delimiter=",", skiprows=1)
    assert got.shape == want.shape == (400, 11)
    np.testing.assert_allclose(got[:, 0], want[:, 0], atol=1e-6)  # float32 time stamps (XDF)
    rms = np.sqrt(((got[:, 1:] - want[:, 1:]) ** 2).mean(axis=0))
    assert rms.max() < 0.02, rms  # [rad]: 0.5 mm on markers 5-30 cm from the joints
    report = json.loads((tmp_path / "ik" / "ik.json").read_text())
    assert np.allclose(report["gaps"]["EL"], [[0.5, 0.7]], atol=1e-9)
    assert report["flagged"]["held"] == 0 and report["flagged"]["occluded"] == 41
    assert 0.3e-3 < report["rms_m"] < 1e-3
