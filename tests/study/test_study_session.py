"""Whole sessions of ``pinfollow study`` with the simulated participant, and their faults."""

from __future__ import annotations

import json
import signal
import socket
import subprocess

import numpy as np
import pytest
import yaml
from study_helpers import read_session, run_study, short_config, study_command, wait_for

import pinfollow as pf
from pinfollow.batch.experiment import run_experiment, sessions_experiment
from pinfollow.config import read_yaml
from pinfollow.errors import ConfigError
from pinfollow.fit.recording import read_run_folder
from pinfollow.sim.trajectory import Trajectory
from pinfollow.study.protocol import condition_configs
from pinfollow.study.session import check_participant

FAST = ["--unattended", "--speed", "10", "--rest", "0.2", "--display", "127.0.0.1:0", "--no-lsl"]


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    return short_config(tmp_path_factory.mktemp("cfg"), targets=2, hold=1.0)


def test_a_session_writes_its_blocks_as_run_folders(config, tmp_path):
    out = tmp_path / "study"
    run = run_study(config, out, "P02", "--conditions", "HC,PC,FE", "--training", "1",
                    "--no-personalise", *FAST)  # fmt: skip
    assert run.returncode == 0, run.stderr
    rec = read_session(out, "P02")
    assert rec["status"] == "done" and rec["participant"] == "P02"
    # Latin square of 3 conditions (6 rows); P02 takes row 1
    assert rec["order"]["latin_row"] == 1 and rec["order"]["chosen_by"] == "number 2"
    kinds = [(b["kind"], b["condition"]) for b in rec["blocks"]]
    order = rec["order"]["conditions"]
    assert kinds == [(k, c) for c in order for k in ("training", "trial")]
    for b in rec["blocks"]:
        assert b["status"] == "done"
        assert b["rows"] == (51 if b["kind"] == "training" else 101)
        assert b["input_samples"]["dropped"] == 0 and b["held_ticks"] == 0
    for c in ("HC", "PC", "FE"):
        folder = out / "P02" / c
        assert sorted(p.name for p in folder.iterdir()) == [
            "config.yaml",
            "metrics.json",
            "trajectory.csv",
        ]
        # the block is the simulation of its own config.yaml, as `pinfollow run` would run it
        ref = pf.simulate(pf.load_config(folder / "config.yaml"))
        traj = Trajectory.read_csv(folder / "trajectory.csv")
        np.testing.assert_array_equal(traj.q, ref.q)
        assert json.loads((folder / "metrics.json").read_text()) == pytest.approx(ref.metrics())
        # the fit reads it as a recording of its condition
        cfg = yaml.safe_load(config.read_text())
        assert read_run_folder(folder, cfg, str(config.parent)).condition == c


@pytest.mark.slow
def test_sessions_analysed_as_the_experiment_analyses_its_participants(config, tmp_path):
    # the experiment's own participants, each run through a session: the same numbers
    conditions = ["HC", "SS", "PC"]
    exp = run_experiment(config, participants=2, seed=3, conditions=conditions, jobs=1,
                         progress=False)  # fmt: skip
    out = tmp_path / "study"
    for i, person in enumerate(exp.participants):
        flow = yaml.safe_dump(person.to_mapping(), default_flow_style=True).strip()
        run = run_study(config, out, f"S{i + 1}", "--conditions", ",".join(conditions),
                        "--training", "0", "--no-personalise", "--set",
                        f"leader.participant={flow}", *FAST)  # fmt: skip
        assert run.returncode == 0, run.stderr
    res = sessions_experiment(out, tmp_path / "fig5")
    assert (tmp_path / "fig5" / "fig5.png").stat().st_size > 0
    got = {(r["condition"], r["participant"]): r for r in res.rows}
    for row in exp.rows:
        mine = got[(row["condition"], f"S{row['participant'] + 1}")]
        for key in ("mean_abs_q.hip", "distance_error", "time_to_reach", "path_deviation"):
            assert mine[key] == pytest.approx(row[key], rel=1e-9), key
    assert len(res.percent) == len(exp.percent)


@pytest.mark.slow
def test_ctrl_c_keeps_what_is_done_and_resume_runs_the_rest(config, tmp_path):
    out = tmp_path / "study"
    args = ["--conditions", "HC,PC", "--training", "0", "--no-personalise", "--unattended",
            "--rest", "5", "--display", "127.0.0.1:0", "--no-lsl"]  # fmt: skip
    proc = subprocess.Popen(study_command(config, out, "P01", *args), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:

        def first_done():
            try:
                rec = read_session(out, "P01")
            except (OSError, ValueError):
                return False
            return [b for b in rec["blocks"] if b["status"] == "done"]

        done = wait_for(first_done, 30, "the first block")
        proc.send_signal(signal.SIGINT)  # during the rest after it
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill() if proc.poll() is None else None
    assert proc.returncode == 130, err
    rec = read_session(out, "P01")
    assert rec["status"] == "interrupted" and len(done) == 1
    first = rec["blocks"][0]
    run = run_study(config, out, "P01", "--resume", *args[:5], *FAST)
    assert run.returncode == 0, run.stderr
    rec = read_session(out, "P01")
    assert rec["status"] == "done" and rec["resumed"] == 1
    assert [b["status"] for b in rec["blocks"]] == ["done", "done"]
    assert rec["blocks"][0] == first  # kept, not run again
    assert (out / "P01" / rec["blocks"][1]["folder"] / "trajectory.csv").is_file()


@pytest.mark.parametrize("bad", ["../P01", "P 01", "a/b", "", ".", "x" * 65, "P01\n"])
def test_a_participant_id_with_path_characters_is_refused(bad):
    with pytest.raises(ConfigError, match="an ID names the session's folder"):
        check_participant(bad)
    assert check_participant("P-01_a.b") == "P-01_a.b"


def test_the_command_refuses_such_an_id_before_writing_anything(config, tmp_path):
    run = run_study(config, tmp_path / "study", "../P01", *FAST)
    assert run.returncode == 2
    assert "--participant '../P01': an ID names the session's folder" in run.stderr
    assert "(it contains '/')" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "study").exists() and not (tmp_path / "P01").exists()


def test_a_condition_that_cannot_be_built_stops_before_anything_is_recorded(config, tmp_path):
    run = run_study(
        config, tmp_path / "study", "P01", "--set", "follower.weights={elbow: -1}", *FAST
    )
    assert run.returncode == 2, run.stderr
    assert "conditions cannot be built, so the session does not start" in run.stderr
    assert "PC:" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "study" / "P01").exists()


def test_an_unknown_condition_is_named_with_the_valid_ones(config):
    cfg = read_yaml(config)
    with pytest.raises(ConfigError, match="unknown condition 'PCN'. Did you mean 'PC-N'"):
        condition_configs(cfg, str(config.parent), str(config), ["HC", "PCN"])
    with pytest.raises(ConfigError, match="named twice"):
        condition_configs(cfg, str(config.parent), str(config), ["HC", "HC"])


@pytest.mark.slow
def test_two_studies_at_once(config, tmp_path):
    out = tmp_path / "study"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    long = ["--conditions", "HC", "--training", "0", "--no-personalise", "--unattended", "--no-lsl",
            "--display", f"127.0.0.1:{port}"]  # fmt: skip
    first = subprocess.Popen(
        study_command(config, out, "P01", *long, "--set", "task.target_duration=30"),
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(lambda: (out / "P01" / "session.json").exists(), 30, "the first study")
        # the same participant: refused by its folder's lock
        same = run_study(config, out, "P01", "--resume", *long[:-2], "--display", "127.0.0.1:0")
        assert (
            same.returncode == 2 and "another study of this participant is running" in same.stderr
        )
        # another participant on the same page's port: refused, with what to do
        other = run_study(config, out, "P02", *long)
        assert other.returncode == 2 and "the port is in use" in other.stderr
        assert not (out / "P02" / "session.json").exists()
    finally:
        first.terminate()
        first.wait(timeout=30)


@pytest.mark.slow
def test_a_second_session_of_the_same_participant_needs_resume(config, tmp_path):
    out = tmp_path / "study"
    ok = run_study(
        config, out, "P01", "--conditions", "HC", "--training", "0", "--no-personalise", *FAST
    )
    assert ok.returncode == 0, ok.stderr
    again = run_study(config, out, "P01", "--conditions", "HC", *FAST)
    assert again.returncode == 2 and "already has a session there; --resume" in again.stderr
