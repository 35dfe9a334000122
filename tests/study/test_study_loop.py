"""The study's loop: a block with the simulated participant is the simulation, tick for tick."""

from __future__ import annotations

import numpy as np
import pytest
from study_helpers import short_config

import pinfollow as pf
from pinfollow.config import read_yaml
from pinfollow.study.engine import Loop, Operator
from pinfollow.study.inputs import SimulatedPerson
from pinfollow.study.protocol import Block, build_all, condition_configs
from pinfollow.study.scene import ChainView

SPEED = 25.0  # ticks this many times faster than real time (the block's dt is unchanged)


def _run(conf, scenario, person, speed=SPEED):
    view = ChainView(scenario.robot.model, scenario.task.frame_id, scenario.task.axis_index)
    states = []
    loop = Loop(view, speed / scenario.dt, person, states.append, lambda s: None, None,
                Operator(), "P1", 0.5, True)  # fmt: skip
    targets = np.asarray(conf["task"]["targets"], dtype=float)
    block = Block(1, "trial", "X", conf, targets, float(conf["task"]["target_duration"]))
    return loop.run_block(block, {"default": scenario}, 1, "X"), states


@pytest.fixture(scope="module")
def conditions(tmp_path_factory):
    path = short_config(tmp_path_factory.mktemp("loop"), targets=2, hold=1.0)
    cfg = read_yaml(path)
    base = str(path.parent)
    confs = condition_configs(cfg, base, str(path), None)
    return confs, base


@pytest.mark.parametrize("condition", ["HC", "FE", "SS", "PC", "PC-S", "PC-N"])
def test_a_simulated_block_is_the_simulation(conditions, condition):
    confs, base = conditions
    conf = confs[condition]
    scenario = build_all({condition: conf}, base, None)[condition]
    out, states = _run(conf, scenario, SimulatedPerson())
    ref = pf.simulate(pf.build_scenario(conf, base_dir=base))
    traj = out.trajectory
    assert out.status == "done" and len(traj) == len(ref) == 101
    # the same arithmetic in the same order: equal, not merely close
    for name in ("q", "qdot", "x", "xdot", "v_F", "x_d"):
        np.testing.assert_array_equal(getattr(traj, name), getattr(ref, name), err_msg=name)
    assert traj.metrics()["distance_error"] == ref.metrics()["distance_error"]
    # the page got the chain of every tick: its hand is the recorded x
    drawn = [s for s in states if s["mode"] == "block"]
    assert len(drawn) == len(traj)
    np.testing.assert_allclose([s["hand"] for s in drawn], traj.x, atol=1e-12)
    assert [s["target"] for s in drawn[::50]] == [list(t) for t in traj.x_d[::50]]


def test_the_target_changes_on_schedule(conditions):
    confs, base = conditions
    conf = confs["PC"]
    scenario = build_all({"PC": conf}, base, None)["PC"]
    out, states = _run(conf, scenario, SimulatedPerson())
    targets = np.asarray(conf["task"]["targets"])
    drawn = [s["target"] for s in states if s["mode"] == "block"]
    changes = [k for k in range(1, len(drawn)) if drawn[k] != drawn[k - 1]]
    assert changes == [50]  # t = 1 s at dt = 0.02 s
    assert drawn[0] == list(targets[0]) and drawn[-1] == list(targets[1])
