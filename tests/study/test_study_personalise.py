"""Personalisation with the person in the loop: the fit step and the validation block."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from study_helpers import read_session, run_study, short_config

from pinfollow.config import apply_overrides, build_scenario, read_yaml
from pinfollow.study.engine import Loop, Operator
from pinfollow.study.inputs import SimulatedPerson
from pinfollow.study.protocol import Block, alternation, condition_configs
from pinfollow.study.scene import ChainView
from pinfollow.study.session import compare_followers

HOLD = 2.0
TARGETS = [[0.33, 0.7], [0.41, 0.5], [0.25, 0.4], [0.49, 0.6], [0.33, 0.5], [0.41, 0.8]]


def _scenario(conf, targets):
    over = {"task.targets": targets, "task.target_duration": HOLD, "simulation.duration": None}
    return build_scenario(apply_overrides(copy.deepcopy(conf), over))


def test_the_validation_block_alternates_the_followers_on_a_simulated_person(tmp_path):
    config = short_config(tmp_path, targets=2, hold=HOLD)
    cfg = read_yaml(config)
    pc = condition_configs(cfg, str(config.parent), str(config), ["PC"])["PC"]
    # a personal follower that differs: the hip's posture gain tripled
    personal = apply_overrides(copy.deepcopy(pc), {"posture.gains.hip": 6.0})
    followers = alternation("P01", len(TARGETS))
    assert sorted(set(followers)) == ["default", "personal"]
    assert all(a != b for a, b in zip(followers, followers[1:], strict=False))
    block = Block(3, "validation", "validation", pc, np.array(TARGETS), HOLD, followers)
    scenarios = {"default": _scenario(pc, TARGETS), "personal": _scenario(personal, TARGETS)}
    sc = scenarios["default"]
    view = ChainView(sc.robot.model, sc.task.frame_id, sc.task.axis_index)
    loop = Loop(view, 40 / sc.dt, SimulatedPerson(), lambda s: None, lambda s: None, None,
                Operator(), "P01", 0.5, True)  # fmt: skip
    out = loop.run_block(block, scenarios, 3, "validation")
    assert out.status == "done"
    traj = out.trajectory
    per_target = int(round(HOLD / sc.dt))
    assert len(traj) == len(TARGETS) * per_target + 1
    # one segment per target, in the recorded order, covering every row
    assert [who for _, _, who in out.segments] == followers
    assert out.segments[0][0] == 0 and out.segments[-1][1] == len(traj) - 1
    for (a, b, who), i in zip(out.segments, range(len(TARGETS)), strict=True):
        assert a == i * per_target
        np.testing.assert_array_equal(traj.x_d[a], TARGETS[i])
        assert set(traj.extra["validation.personal"][a : b + 1]) == {float(who == "personal")}
    verdict = compare_followers(out, ["mean_abs_q.hip"], HOLD)
    # the hip's utilisation of each follower: the mean |q_hip| of its segments, computed here
    for who in ("default", "personal"):
        mine = [np.mean(np.abs(traj.q[a:b, 0])) for a, b, w in out.segments if w == who]
        assert verdict[who]["mean_abs_q.hip"] == pytest.approx(np.mean(mine), rel=1e-9)
        assert verdict["objective_per_target"][who] == pytest.approx(mine, rel=1e-9)
    h0, h = verdict["default"]["mean_abs_q.hip"], verdict["personal"]["mean_abs_q.hip"]
    assert verdict["objective_change_percent"] == pytest.approx(100 * (h - h0) / h0)
    d = verdict["objective_per_target"]
    se = math.sqrt(np.var(d["default"], ddof=1) / 3 + np.var(d["personal"], ddof=1) / 3)
    assert verdict["standard_error"] == pytest.approx(se)
    within = all(v == 0 for v in verdict["over_margin"].values())
    assert verdict["helped"] == (h < h0 - 2 * se and within)


@pytest.mark.slow
def test_a_session_fits_while_the_person_rests_then_validates(tmp_path):
    config = short_config(tmp_path, targets=4, hold=HOLD)
    out = tmp_path / "study"
    fit = ["--generations=1", "--population=2", "--held-out=2", "--tune-seeds=1",
           "--test-seeds=1", "--jobs=1"]  # fmt: skip
    run = run_study(config, out, "P01", "--conditions", "HC,PC", "--training", "0",
                    "--unattended", "--speed", "10", "--rest", "0.2", "--display", "127.0.0.1:0",
                    "--no-lsl", *[f"--fit-arg={a}" for a in fit], timeout=900)  # fmt: skip
    assert run.returncode == 0, run.stderr
    rec = read_session(out, "P01")
    pers = rec["personalisation"]
    assert pers["fit_exit"] == 0 and pers["fit_seconds"] > 0
    assert (out / "P01" / "fit" / "personal.yaml").is_file()
    assert pers["objective"] == ["mean_abs_q.hip"]
    if pers["accepted_by_fit"]:
        # the validation block ran after the fit, on the order recorded
        block = rec["blocks"][-1]
        assert block["kind"] == "validation" and block["status"] == "done"
        assert [s["follower"] for s in block["segments"]] == pers["order"]
        v = pers["validation"]
        assert pers["helped"] == v["helped"] and v["targets"] == {"default": 4, "personal": 4}
        assert f"personal follower {'helped' if v['helped'] else 'did not help'}" in run.stdout
    else:
        # the fit kept the default follower: nothing to compare, and the session says so
        assert pers["helped"] is False and pers["validation"] is None
        assert pers["reason"].startswith("the fit kept the default follower")
        assert [b["kind"] for b in rec["blocks"]] == ["trial", "trial"]
        assert "personalisation: the fit kept the default follower" in run.stdout
