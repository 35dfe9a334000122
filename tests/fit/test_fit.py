"""pinfollow fit: identification from synthetic recordings, tuning, outputs, bad recordings.

The recordings are made here by ``pinfollow run`` of a known participant (short runs,
few targets), so what the fit finds can be compared with the truth.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

pytest.importorskip("scipy")

from conftest import CONFIGS  # noqa: E402

from pinfollow.cli import main  # noqa: E402
from pinfollow.config import apply_overrides, build_scenario, read_yaml  # noqa: E402
from pinfollow.fit.executor import InProcessExecutor, open_executor  # noqa: E402
from pinfollow.fit.identify import base_participant, identification_space, identify, policy_data
from pinfollow.fit.policy import delayed_rows, lag_of, predict  # noqa: E402
from pinfollow.fit.recording import read_run_folder  # noqa: E402
from pinfollow.fit.space import config_bounds  # noqa: E402
from pinfollow.fit.tune import held_out_targets  # noqa: E402
from pinfollow.leaders.simulated_human import _DelayLine  # noqa: E402

#: The person of the synthetic recordings (far from the config's median participant).
TRUTH = {
    "weights": {"hip": 1.0, "shoulder": 0.7, "elbow": 0.25},
    "posture_gains": {"hip": 1.2, "shoulder": 0.35},
    "delay": 0.22,
    "movement_time": 0.8,
    "noise": 0.012,
    "signal_noise": 0.06,
    "seed": 7,
}
TARGETS = [[0.33, 0.7], [0.25, 0.4], [0.49, 0.6], [0.41, 0.3], [0.33, 0.5]]


def _participant_flags() -> list[str]:
    flags = []
    for key, value in TRUTH.items():
        if isinstance(value, dict):
            for name, v in value.items():
                flags += ["--set", f"leader.participant.{key}.{name}={v}"]
        else:
            flags += ["--set", f"leader.participant.{key}={value}"]
    return flags


@pytest.fixture(scope="session")
def fit_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fit config (delay bounds narrowed) and recordings HC, PC and FE of the person."""
    root = tmp_path_factory.mktemp("fit")
    cfg = read_yaml(CONFIGS / "experiment_3link.yaml")
    cfg["model"]["urdf"] = str((CONFIGS / cfg["model"]["urdf"]).resolve())
    cfg["task"].update(targets=TARGETS, target_duration=3.0)
    cfg["fit"] = {"bounds": {"leader.participant.delay": [0.1, 0.32]}}
    (root / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    for name, ftype, assumes in (
        ("hc", "centralized", "paper"),
        ("pc", "intent-filter", "paper"),
        ("fe", "fixed", "aware"),
    ):
        args = ["run", str(root / "config.yaml"), "--out", str(root / name)]
        args += ["--set", f"follower.type={ftype}", "--set", f"leader.assumes={assumes}"]
        assert main([*args, *_participant_flags(), "--no-plot"]) == 0
    return root


def _config(fit_dir: Path) -> dict:
    return read_yaml(fit_dir / "config.yaml")


def test_prediction_is_the_participants_command(fit_dir: Path) -> None:
    """The vectorised one-step prediction equals SimulatedHuman.command row by row."""
    cfg = _config(fit_dir)
    for name, mode in (("hc", "all"), ("pc", "paper"), ("fe", "aware")):
        rec = read_run_folder(fit_dir / name, cfg, str(fit_dir))
        data = policy_data(rec, str(fit_dir))
        assert data.mode == mode
        quiet = {**TRUTH, "noise": 0.0, "signal_noise": 0.0}
        over = {"leader.participant": quiet}
        human = build_scenario(apply_overrides(rec.config, over), base_dir=str(fit_dir)).leader
        human.reset()
        params = base_participant(apply_overrides(cfg, {"leader.participant": TRUTH}), str(fit_dir))
        mu, sd, lo, hi = predict(data, params.params)
        ref = []
        for k in range(data.rows):
            out = human.command(rec.q[k], rec.x_d[k], rec.t[k])
            ref.append(human.last_plan if mode == "all" else out)
        np.testing.assert_allclose(np.clip(mu, lo, hi), np.array(ref), rtol=0, atol=1e-12)
        np.testing.assert_allclose(sd, TRUTH["noise"] + TRUTH["signal_noise"] * np.abs(mu))


@given(delay=st.floats(0.0, 0.5), dt=st.sampled_from([0.01, 0.02, 0.005]))
def test_delayed_rows_are_the_delay_lines(delay: float, dt: float) -> None:
    t = np.arange(60) * dt
    line = _DelayLine()
    expect = []
    for k in range(t.size):
        line.push(t[k], np.array([float(k)]))
        expect.append(int(line.at(t[k] - delay)[0]))
    np.testing.assert_array_equal(delayed_rows(t, delay), expect)
    lag = lag_of(delay, dt)
    assert all(e == max(k - lag, 0) for k, e in enumerate(expect))


def test_identify_recovers_the_known_participant(fit_dir: Path) -> None:
    cfg = _config(fit_dir)
    recs = [read_run_folder(fit_dir / n, cfg, str(fit_dir)) for n in ("hc", "pc")]
    data = [policy_data(r, str(fit_dir)) for r in recs]
    base = base_participant(cfg, str(fit_dir))
    space = identification_space(base, config_bounds(cfg, None))
    res = identify(data, base, space, InProcessExecutor(), restarts=1)
    v = res.values
    p = "leader.participant."
    assert abs(v[p + "delay"] - TRUTH["delay"]) <= 0.02
    assert res.delay_interval[0] <= TRUTH["delay"] <= res.delay_interval[1] + 1e-9
    for key, truth in (
        ("posture_gains.hip", 1.2),
        ("posture_gains.shoulder", 0.35),
        ("weights.shoulder", 0.7),
        ("weights.elbow", 0.25),
        ("movement_time", 0.8),
        ("gain", 2.0),
        ("noise", 0.012),
        ("signal_noise", 0.06),
    ):
        assert v[p + key] == pytest.approx(truth, rel=0.15), key
    # the 95 % intervals of the Hessian cover the truth for most parameters (5 of 8 at least)
    covered = sum(
        abs(np.log(v[p + k] / t)) <= 3 * res.std[p + k]
        for k, t in (("posture_gains.hip", 1.2), ("weights.elbow", 0.25), ("noise", 0.012),
                     ("movement_time", 0.8), ("weights.shoulder", 0.7),
                     ("posture_gains.shoulder", 0.35), ("gain", 2.0), ("signal_noise", 0.06))
    )  # fmt: skip
    assert covered >= 5
    # restarts end at the optimum or above it, never below
    assert all(r["nll"] >= res.nll - 1e-6 for r in res.restarts)


def test_minimal_lab_recording_reads_like_a_run_folder(fit_dir: Path, tmp_path: Path) -> None:
    """A trajectory.csv of t, q.*, xd.* only, beside a config.yaml naming only the condition."""
    cfg = _config(fit_dir)
    lab = tmp_path / "lab"
    lab.mkdir()
    with (fit_dir / "hc" / "trajectory.csv").open() as fh:
        rows = list(csv.reader(fh))
    keep = [i for i, h in enumerate(rows[0]) if h == "t" or h.startswith(("q.", "xd."))]
    with (lab / "trajectory.csv").open("w", newline="") as fh:
        csv.writer(fh).writerows([[r[i] for i in keep] for r in rows])
    (lab / "config.yaml").write_text("follower:\n  type: centralized\n")
    a = policy_data(read_run_folder(lab, cfg, str(fit_dir)), str(fit_dir))
    b = policy_data(read_run_folder(fit_dir / "hc", cfg, str(fit_dir)), str(fit_dir))
    assert a.condition == b.condition == "HC"
    for field in ("y", "x", "x_d", "J", "offset", "lower", "upper"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    # saved by a spreadsheet as "CSV UTF-8" (a byte-order mark first, CRLF line ends)
    text = (lab / "trajectory.csv").read_text().replace("\r\n", "\n")
    (lab / "trajectory.csv").write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    c = policy_data(read_run_folder(lab, cfg, str(fit_dir)), str(fit_dir))
    for field in ("y", "x", "x_d", "J", "offset", "lower", "upper"):
        np.testing.assert_array_equal(getattr(c, field), getattr(b, field))


def test_fit_cli_writes_a_runnable_personal_config(fit_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    args = ["fit", str(fit_dir / "config.yaml"), str(fit_dir / "hc"), str(fit_dir / "pc")]
    args += ["--out", str(out), "--jobs", "2", "--held-out", "3", "--generations", "2"]
    args += ["--population", "8", "--restarts", "0", "--tune-seeds", "1", "--test-seeds", "1"]
    assert main(args) == 0
    printed = capsys.readouterr()
    assert "identify:" in printed.err and "tune:" in printed.err
    # the tuning's cost is said before it runs, from one candidate timed in the same fit
    assert re.search(
        r"tune: .*; about \d+(\.\d)? (s|min|h) \(one candidate, the default follower, took \d+\.\d s\)",
        printed.err,
    )
    assert "held-out test targets" in printed.out
    report = json.loads((out / "report.json").read_text())
    for key in ("participant", "follower", "fit_error", "objective", "uncertainty"):
        assert key in report
    assert abs(report["participant"]["leader.participant.delay"] - TRUTH["delay"]) <= 0.02
    obj = report["objective"]
    if obj["accepted"]:
        assert obj["personal"] <= obj["default"]
        for k in ("distance_error", "time_to_reach"):
            assert obj["personal_metrics"][k] <= (1 + obj["margin"]) * obj["default_metrics"][k]
    else:
        assert obj["personal"] == obj["default"]
        assert report["follower"] == report["follower_default"]
    # held out: none of the recorded targets, in their hull, at least the separation apart
    test_targets = np.array(obj["targets"])
    rec = np.array(TARGETS)
    assert test_targets.shape == (3, 2)
    assert np.min(np.linalg.norm(test_targets[:, None] - rec[None], axis=2)) > 0.02
    for name in ("personal.yaml", "fit_trajectories.png", "tradeoff.png"):
        assert (out / name).stat().st_size > 0
    # personal.yaml runs from another folder, and reproduces the reported test metrics
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    shutil.move(str(out), str(elsewhere / "out"))
    personal = elsewhere / "out" / "personal.yaml"
    run_out = tmp_path / "rerun"
    rerun = ["run", str(personal), "--out", str(run_out), "--no-plot"]
    rerun += ["--set", f"task.targets={json.dumps(obj['targets'])}"]
    rerun += ["--set", "leader.participant.seed=101"]  # the first test seed of --seed 0
    assert main(rerun) == 0
    metrics = json.loads((run_out / "metrics.json").read_text())
    for k, v in obj["personal_metrics"].items():
        assert metrics[k] == pytest.approx(v, rel=1e-12, abs=1e-15), k
    exp = ["experiment", str(personal), "--participants", "1", "--jobs", "1", "--no-progress"]
    exp += ["--set", "task.targets=[[0.33, 0.6], [0.41, 0.5]]", "--out", str(tmp_path / "exp")]
    assert main(exp) == 0


def test_held_out_targets_stay_in_the_region_and_apart() -> None:
    from scipy.spatial import Delaunay

    rec = np.array(TARGETS)
    a = held_out_targets(rec, 10, seed=3)
    assert a.shape == (10, 2)
    np.testing.assert_array_equal(a, held_out_targets(rec, 10, seed=3))
    assert not np.array_equal(a, held_out_targets(rec, 10, seed=4))
    assert np.all(Delaunay(rec).find_simplex(a) >= 0)
    d = np.linalg.norm(rec[:, None] - rec[None], axis=2)
    np.fill_diagonal(d, np.inf)
    sep = 0.5 * np.median(d.min(axis=1))
    assert np.min(np.linalg.norm(a[:, None] - rec[None], axis=2)) >= sep
    assert np.all(np.linalg.norm(np.diff(a, axis=0), axis=1) >= 2 * sep)


def test_open_executor_rejects_bad_jobs() -> None:
    from pinfollow.errors import ConfigError

    with pytest.raises(ConfigError, match="--jobs"), open_executor(0):
        pass
    with open_executor(1) as ex:
        assert ex.submit(sum, [1, 2]).result() == 3
        fut = ex.submit(int, "x")
        assert isinstance(fut.exception(), ValueError)


# --- bad recordings: exit 2, the file and the problem named -------------------------------


def _copy_run(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _rewrite_csv(path: Path, edit) -> None:  # noqa: ANN001
    with path.open() as fh:
        rows = list(csv.reader(fh))
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows(edit(rows))


def _drop(rows, name):  # noqa: ANN001, ANN202
    i = rows[0].index(name)
    return [r[:i] + r[i + 1 :] for r in rows]


def _rename(rows, old, new):  # noqa: ANN001, ANN202
    rows[0] = [new if h == old else h for h in rows[0]]
    return rows


def _nan(rows):  # noqa: ANN001, ANN202
    rows[40][rows[0].index("q.hip")] = "nan"
    return rows


def _short(rows):  # noqa: ANN001, ANN202
    return rows[:60]


def _half_dt(rows):  # noqa: ANN001, ANN202
    i = rows[0].index("t")
    for r in rows[1:]:
        r[i] = repr(float(r[i]) / 2)
    return rows


def _moved_x(rows):  # noqa: ANN001, ANN202
    i = rows[0].index("x.x")
    for r in rows[1:]:
        r[i] = repr(float(r[i]) + 0.05)
    return rows


def _huge_line(rows):  # noqa: ANN001, ANN202
    rows[2][-1] = "0" * 2_000_000  # a 2 MB line
    return rows


def _huge_field(rows):  # noqa: ANN001, ANN202
    rows[1][-1] = "1" * 200_000  # inside the line bound, beyond the csv module's field bound
    return rows


def _letters(rows):  # noqa: ANN001, ANN202
    rows[4][0] = "t=0.03"
    return rows


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda r: _drop(r, "q.elbow"), "missing column(s) q.elbow"),
        (lambda r: _rename(r, "q.elbow", "q.knee"), "'q.knee': a joint the config does not have"),
        (_short, "too short"),
        (_nan, "row 41, column 'q.hip': not a finite number"),
        (_half_dt, "time step is 0.01 s, the config's simulation.dt is 0.02 s"),
        (_moved_x, "a recording of another model"),
        (lambda r: _drop(r, "xd.z"), "missing column(s) xd.z"),
        (_huge_line, "line 3 is longer than 1048576 characters; not a recording written as CSV"),
        (_huge_field, "line 2 is not a CSV line"),
        (_letters, "line 5, column 1: not a number"),
    ],
)
def test_bad_trajectory_exits_2(fit_dir: Path, tmp_path: Path, capsys, edit, message) -> None:  # noqa: ANN001
    bad = _copy_run(fit_dir / "hc", tmp_path / "bad")
    _rewrite_csv(bad / "trajectory.csv", edit)
    code = main(["fit", str(fit_dir / "config.yaml"), str(bad), str(fit_dir / "pc"), "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert str(bad / "trajectory.csv") in err
    assert "Traceback" not in err


def test_config_yaml_without_condition_exits_2(fit_dir: Path, tmp_path: Path, capsys) -> None:
    bad = _copy_run(fit_dir / "pc", tmp_path / "bad")
    cfg = read_yaml(bad / "config.yaml")
    del cfg["follower"]["type"]
    (bad / "config.yaml").write_text(yaml.safe_dump(cfg))
    code = main(["fit", str(fit_dir / "config.yaml"), str(fit_dir / "hc"), str(bad), "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "does not name the condition: it needs follower.type" in err
    assert str(bad / "config.yaml") in err


def test_recording_of_another_model_exits_2(fit_dir: Path, tmp_path: Path, capsys) -> None:
    """A config.yaml naming a model whose upper arm is 5 cm longer."""
    bad = _copy_run(fit_dir / "pc", tmp_path / "bad")
    cfg = read_yaml(bad / "config.yaml")
    urdf = Path(cfg["model"]["urdf"]).read_text()
    elbow = '<origin xyz="0 0 0.3" rpy="0 0 0"/>\n    <axis'
    assert elbow in urdf
    (bad / "arm.urdf").write_text(urdf.replace(elbow, elbow.replace("0.3", "0.35")))
    cfg["model"]["urdf"] = "arm.urdf"
    (bad / "config.yaml").write_text(yaml.safe_dump(cfg))
    code = main(["fit", str(fit_dir / "config.yaml"), str(fit_dir / "hc"), str(bad), "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "a recording of another model" in err and str(bad) in err


def test_missing_condition_and_missing_folder_exit_2(fit_dir: Path, tmp_path: Path, capsys) -> None:
    cfg = str(fit_dir / "config.yaml")
    assert main(["fit", cfg, str(fit_dir / "pc"), str(fit_dir / "fe"), "--jobs", "1"]) == 2
    assert "missing HC" in capsys.readouterr().err
    assert main(["fit", cfg, str(fit_dir / "hc"), str(tmp_path / "nowhere"), "--jobs", "1"]) == 2
    assert "not a run folder" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "config.yaml").write_text("follower: {type: intent-filter}\n")
    assert main(["fit", cfg, str(fit_dir / "hc"), str(empty), "--jobs", "1"]) == 2
    assert "trajectory.csv: missing" in capsys.readouterr().err


def test_bad_fit_options_exit_2(fit_dir: Path, capsys) -> None:
    base = ["fit", str(fit_dir / "config.yaml"), str(fit_dir / "hc"), str(fit_dir / "pc")]
    assert main([*base, "--param", "follower.alpha=50:10", "--jobs", "1"]) == 2
    assert "LOW < HIGH" in capsys.readouterr().err
    assert main([*base, "--objective", "mean_abs_q.hips", "--jobs", "1", "--restarts", "0"]) == 2
    assert "Did you mean 'mean_abs_q.hip'" in capsys.readouterr().err


def test_cached_loss_is_the_loss(fit_dir: Path) -> None:
    """The loss that reuses the intended velocity and the mean command gives the same values."""
    from pinfollow.fit.identify import CachedLoss, SearchTask, lag_space, total_nll

    cfg = _config(fit_dir)
    data = tuple(
        policy_data(read_run_folder(fit_dir / n, cfg, str(fit_dir)), str(fit_dir))
        for n in ("hc", "pc")
    )
    base = base_participant(cfg, str(fit_dir))
    space = lag_space(identification_space(base, config_bounds(cfg, None)), 11, 0.02)
    task = SearchTask(data, base.params, tuple(base.active), space, space.start, 1)
    loss = CachedLoss(task)
    rng = np.random.default_rng(0)
    lows, highs = np.array(space.bounds).T
    for _ in range(3):
        u = lows + (highs - lows) * rng.random(lows.size)
        for i in range(u.size):  # a finite-difference sweep: one coordinate at a time
            step = u.copy()
            step[i] += 1e-4
            assert loss(u) == total_nll(task, u)
            assert loss(step) == total_nll(task, step)


HUMAN_TARGETS = [[0.35, -0.20, 1.15], [0.25, -0.15, 1.30], [0.45, -0.25, 1.25], [0.30, -0.10, 1.00]]
HUMAN_PERSON = [
    "--set", "leader.participant.delay=0.2",
    "--set", "leader.participant.posture_gains.middle_lumbar_Z=1.0",
    "--set", "leader.participant.weights.right_elbow_Z=0.3",
]  # fmt: skip


@pytest.fixture(scope="session")
def human_runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """HC and PC recordings of a person on the 3-D human (4 targets, 2.5 s each)."""
    root = tmp_path_factory.mktemp("fit_human")
    for name, ftype in (("hc", "centralized"), ("pc", "intent-filter")):
        args = ["run", str(CONFIGS / "human_participant_elbow.yaml"), "--out", str(root / name)]
        args += ["--set", f"follower.type={ftype}", "--set", f"task.targets={HUMAN_TARGETS}"]
        args += ["--set", "task.target_duration=2.5", *HUMAN_PERSON, "--no-plot"]
        assert main(args) == 0
    return root


def test_prediction_is_the_participants_command_in_3d(human_runs: Path) -> None:
    """The same row-by-row check on the 3-D human (10 joints, 3 task axes)."""
    cfg = read_yaml(CONFIGS / "human_prosthetic_elbow.yaml")  # the paper leader's config
    for name, mode in (("hc", "all"), ("pc", "paper")):
        rec = read_run_folder(human_runs / name, cfg, str(CONFIGS))
        data = policy_data(rec, str(CONFIGS))
        truth = read_yaml(human_runs / name / "config.yaml")["leader"]["participant"]
        quiet = {**truth, "noise": 0.0, "signal_noise": 0.0}
        human = build_scenario(
            apply_overrides(rec.config, {"leader.participant": quiet}), base_dir=str(CONFIGS)
        ).leader
        human.reset()
        over = {"leader.type": "simulated-human", "leader.participant": truth}
        params = base_participant(apply_overrides(cfg, over), str(CONFIGS)).params
        mu, _, lo, hi = predict(data, params)
        ref = []
        for k in range(data.rows):
            out = human.command(rec.q[k], rec.x_d[k], rec.t[k])
            ref.append(human.last_plan if mode == "all" else out)
        np.testing.assert_allclose(np.clip(mu, lo, hi), np.array(ref), rtol=0, atol=1e-12)


@pytest.mark.slow
def test_fit_on_the_3d_human(human_runs: Path, tmp_path: Path) -> None:
    """`pinfollow fit` on configs/human_prosthetic_elbow.yaml (the paper's leader) as it is."""
    out = tmp_path / "out"
    args = ["fit", str(CONFIGS / "human_prosthetic_elbow.yaml"), str(human_runs / "hc")]
    args += [str(human_runs / "pc"), "--out", str(out), "--jobs", "1", "--held-out", "2"]
    args += ["--generations", "1", "--population", "4", "--restarts", "0", "--no-progress"]
    args += ["--tune-seeds", "1", "--test-seeds", "1", "--no-default-params"]
    args += ["--param", "follower.alpha=20:80"]
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    p = report["participant"]
    assert abs(p["leader.participant.delay"] - 0.2) <= 0.02
    assert p["leader.participant.posture_gains.middle_lumbar_Z"] == pytest.approx(1.0, rel=0.1)
    assert p["leader.participant.weights.right_elbow_Z"] == pytest.approx(0.3, rel=0.1)
    personal = read_yaml(out / "personal.yaml")
    assert personal["leader"]["type"] == "simulated-human"
    assert main(["check", str(out / "personal.yaml")]) == 0


def test_held_out_targets_in_a_small_3d_region() -> None:
    """Four targets span a thin tetrahedron: the sets are still placed, off the recorded ones."""
    rec = np.array(HUMAN_TARGETS)
    d = np.linalg.norm(rec[:, None] - rec[None], axis=2)
    np.fill_diagonal(d, np.inf)
    sep = 0.5 * np.median(d.min(axis=1))
    for seed in (1, 2, 3):
        a = held_out_targets(rec, 2, seed)
        assert a.shape == (2, 3)
        assert np.min(np.linalg.norm(a[:, None] - rec[None], axis=2)) >= sep


# -- the run-folder rules for recordings and --out (issue 19, item 9) ---------------------


def _fit_args(fit_dir: Path, *recordings: Path | str, out: Path | None = None) -> list[str]:
    args = ["fit", str(fit_dir / "config.yaml"), *map(str, recordings), "--jobs", "1"]
    return args + (["--out", str(out)] if out is not None else [])


def test_fit_refuses_what_the_run_folder_rules_refuse(
    fit_dir: Path, tmp_path: Path, capsys
) -> None:
    marked = _copy_run(fit_dir / "pc", tmp_path / "marked")
    (marked / "INCOMPLETE").write_text("failed: MeasurementError: q is NaN\n")
    failed = _copy_run(fit_dir / "pc", tmp_path / "failed")
    metrics = json.loads((failed / "metrics.json").read_text())
    (failed / "metrics.json").write_text(json.dumps({**metrics, "status": "failed", "error": "E"}))
    staging = _copy_run(fit_dir / "pc", tmp_path / ".pc.staging-1@host-abc")
    for bad, needle in (
        (marked, "not a complete run (failed: MeasurementError"),
        (failed, "not a complete run (failed: E)"),
        (staging, "not a complete run (a staging folder"),
    ):
        assert main(_fit_args(fit_dir, fit_dir / "hc", bad)) == 2
        err = capsys.readouterr().err
        assert needle in err and str(bad) in err and "Traceback" not in err, err


def test_fit_refuses_a_recording_given_twice_by_any_path(
    fit_dir: Path, tmp_path: Path, capsys
) -> None:
    link = tmp_path / "link"
    link.symlink_to(fit_dir / "pc")
    for second in (fit_dir / "pc", link, fit_dir / "pc" / "trajectory.csv"):
        assert main(_fit_args(fit_dir, fit_dir / "hc", fit_dir / "pc", second)) == 2
        err = capsys.readouterr().err
        assert f"{second}: the same recording as {fit_dir / 'pc'}" in err, err


def test_fit_out_is_checked_before_the_fit_runs(fit_dir: Path, tmp_path: Path, capsys) -> None:
    import time

    afile = tmp_path / "afile"
    afile.write_text("mine")
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    for out, needle in (
        (fit_dir / "pc" / "fit", "is inside the recording"),
        (fit_dir / "hc", "is the recording"),
        (afile, "is a file, not a folder"),
        (foreign, "holds notes.txt, which no run writes"),
    ):
        before = sorted(p.name for p in (fit_dir / "pc").iterdir())
        start = time.perf_counter()
        assert main(_fit_args(fit_dir, fit_dir / "hc", fit_dir / "pc", out=out)) == 2
        assert time.perf_counter() - start < 5, "the fit ran before --out was refused"
        err = capsys.readouterr().err
        assert f"--out {out}: {needle}" in err, err
        assert sorted(p.name for p in (fit_dir / "pc").iterdir()) == before
    assert afile.read_text() == "mine" and (foreign / "notes.txt").read_text() == "mine"


def test_fit_takes_a_bundled_config_name(
    fit_dir: Path, tmp_path: Path, capsys, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)  # no file named experiment_3link here: the bundled one
    marked = _copy_run(fit_dir / "pc", tmp_path / "marked")
    (marked / "INCOMPLETE").write_text("failed: E\n")
    args = ["fit", "experiment_3link", str(marked), str(fit_dir / "hc"), "--jobs", "1"]
    assert main(args) == 2
    err = capsys.readouterr().err
    # the config was found and read: the error is the recording's, not the config's
    assert "not a complete run" in err and "config file not found" not in err, err


@pytest.mark.parametrize(
    ("value", "std", "log", "expected"),
    [
        (2.0, 0.1, True, [2.0 * np.exp(-0.196), 2.0 * np.exp(0.196)]),
        (2.0, 0.1, False, [2.0 - 0.196, 2.0 + 0.196]),
    ],
)
def test_ci95_is_the_closed_form(value, std, log, expected) -> None:  # noqa: ANN001
    from pinfollow.fit.report import ci95

    interval, why = ci95(value, std, log=log)
    assert why is None and interval == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize("std", [1e6, 400.0, float("inf"), float("nan"), 1e308])
def test_an_interval_the_data_cannot_determine_is_null_with_its_reason(std: float) -> None:
    """Before: ``OverflowError: math range error`` in report_dict, and the fit lost its results."""
    from pinfollow.files.strictjson import dumps
    from pinfollow.fit.report import ci95

    for log in (True, False):
        interval, why = ci95(0.3, std, log=log)
        if log or not np.isfinite(std) or std > 1e300:
            assert interval is None and "not determined by the recordings" in why
        json.loads(dumps({"ci95": interval, "why": why}))  # strict JSON either way


def test_an_interrupted_fit_says_it_does_not_resume(fit_dir: Path, tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import REPO

    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "pinfollow",
        *_fit_args(fit_dir, fit_dir / "hc", fit_dir / "pc", out=out),
    ]
    cmd += ["--restarts", "3", "--generations", "50"]
    proc = subprocess.Popen(
        cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    lines = []
    for line in proc.stderr:  # wait until the fit is under way
        lines.append(line)
        if line.startswith("fit:"):
            break
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    err = "".join(lines) + err
    assert proc.returncode == 130, err
    assert f"fit interrupted: nothing was written to {out}; a fit does not resume" in err
    assert "the same command runs the other" not in err and not out.exists()


def test_durations_read_as_a_person_says_them() -> None:
    from pinfollow.fit.tune import format_duration

    assert [format_duration(s) for s in (4.2, 89, 90, 210, 5399, 5400, 7200)] == [
        "4 s",
        "89 s",
        "1.5 min",
        "3.5 min",
        "90.0 min",
        "1.5 h",
        "2.0 h",
    ]


@pytest.mark.slow
def test_a_fit_without_the_compiled_kernels_says_so_and_what_to_install(
    fit_dir: Path, tmp_path: Path
) -> None:
    args = [sys.executable, "-m", "pinfollow", "fit", str(fit_dir / "config.yaml"), str(fit_dir / "hc"),
            str(fit_dir / "pc"), "--out", str(tmp_path / "out"), "--jobs", "1", "--held-out", "2",
            "--generations", "1", "--population", "2", "--restarts", "0", "--tune-seeds", "1",
            "--test-seeds", "1"]  # fmt: skip
    env = {**os.environ, "PINFOLLOW_NO_JIT": "1"}
    proc = subprocess.run(args, capture_output=True, text=True, env=env, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "numba is not installed (or PINFOLLOW_NO_JIT is set)" in proc.stderr
    assert "pip install 'pinfollow[fast]'" in proc.stderr
