"""Singularities: conditioning recorded per step; a stall at a leader singularity is reported."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import pinfollow as pf
from pinfollow import cli

ROOT = Path(__file__).resolve().parents[2]
SINGULAR = ROOT / "configs" / "leader_singularity.yaml"
PAPER_3LINK = ROOT / "configs" / "paper_3link.yaml"


@pytest.fixture(scope="module")
def stalled():
    return pf.simulate(pf.load_config(SINGULAR))


def test_the_start_is_a_leader_singularity_not_a_task_one(stalled):
    assert stalled.extra["sigma_leader"][0] == pytest.approx(0.0, abs=1e-12)
    assert stalled.extra["sigma_task"][0] > 0.03  # the elbow still moves the hand along z


def test_sigma_columns_match_their_definition(stalled):
    s = pf.load_config(SINGULAR)
    kin = s.controller.kinematics
    W = np.array([1.0, 1.0, 0.5])
    for k in (0, 500, 1500):
        _, J = kin.evaluate(stalled.q[k])
        JL = J[:, :2]
        sL = np.linalg.eigvalsh((JL / W[:2]) @ JL.T)[0]
        sT = np.linalg.eigvalsh((J / W) @ J.T)[0]
        assert stalled.extra["sigma_leader"][k] == pytest.approx(sL, abs=1e-12)
        assert stalled.extra["sigma_task"][k] == pytest.approx(sT, abs=1e-12)


def test_the_intent_filter_stalls_and_the_metrics_say_so(stalled):
    m = stalled.metrics()
    assert m["final_error"] > 0.05
    assert m["stalled_at_leader_singularity"] == 1.0
    assert m["time_near_leader_singularity"] > 10.0
    assert m["time_near_task_singularity"] == 0.0
    assert np.linalg.norm(stalled.v_F[-1]) < 0.01  # the estimate lost its drive


def test_the_centralized_follower_reaches_from_the_same_start():
    traj = pf.simulate(pf.load_config(SINGULAR, {"follower.type": "centralized"}))
    m = traj.metrics()
    assert m["final_error"] < 1e-6
    assert m["stalled_at_leader_singularity"] == 0.0


def test_regular_runs_do_not_report_a_stall():
    m = pf.simulate(pf.load_config(PAPER_3LINK)).metrics()
    assert m["stalled_at_leader_singularity"] == 0.0
    assert m["min_sigma_leader"] > 0.1


def test_cli_reports_the_stall_on_stdout_and_in_metrics(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["run", str(SINGULAR), "--out", str(out), "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert "warning: stalled at a leader singularity" in text
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["stalled_at_leader_singularity"] == 1.0
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert {"sigma_leader", "sigma_task", "sat.elbow", "fault"} <= set(header)
    back = pf.Trajectory.read_csv(out / "trajectory.csv")
    assert back.extra["sigma_leader"][0] == pytest.approx(0.0, abs=1e-12)
