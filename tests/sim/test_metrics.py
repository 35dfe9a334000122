"""The paper's metrics (docs/metrics.md) against values computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

import pinfollow as pf
from pinfollow.sim.metrics import joint_error, orthogonal_velocity, task_error


def tiny(x_d=None, info=None):
    """Five rows, dt = 0.5 (T = 2 s): the last row is the final state, outside the sums."""
    t = np.arange(5) * 0.5
    x = np.array([[0.0, 0.0], [0.5, 0.0], [0.99, 0.0], [1.0, 0.0], [1.0, 0.0]])
    xdot = np.array([[1.0, 1.0], [2.0, -2.0], [0.0, 3.0], [0.0, 4.0], [9.0, 9.0]])
    q = np.array([[1.0, 0.0], [-1.0, 0.0], [2.0, 0.0], [-2.0, 0.0], [100.0, 0.0]])
    qdot = np.array([[0.5, 1.0], [-0.5, 1.0], [0.0, 1.0], [0.0, 1.0], [100.0, 1.0]])
    if x_d is None:
        x_d = np.tile([1.0, 0.0], (5, 1))
    return pf.Trajectory(
        t=t,
        q=q,
        qdot=qdot,
        x=x,
        xdot=xdot,
        v_F=np.zeros((5, 2)),
        x_d=x_d,
        q_names=["q.a", "q.b"],
        qdot_names=["qdot.a", "qdot.b"],
        axes=["x", "z"],
        info=info or {},
    )


def test_metrics_by_hand():
    m = tiny().metrics()
    # e = [-1, -.5, -.01, 0, 0] along x; left sums over rows 0-3, dt = .5, T = 2, G = 1
    assert m["final_error"] == pytest.approx(0.0)
    assert m["distance_error"] == pytest.approx((1 + 0.5 + 0.01 + 0) * 0.5 / 2)
    assert m["time_to_reach"] == pytest.approx(2 * 0.5)  # rows 0, 1 are outside 0.02 m
    # orthogonal parts: |1|, |-2|, |3|, and 0 where e = 0
    assert m["path_deviation"] == pytest.approx((1 + 2 + 3 + 0) * 0.5 / 2)
    assert m["mean_abs_q.a"] == pytest.approx((1 + 1 + 2 + 2) * 0.5 / 2)
    assert m["mean_abs_q.b"] == 0.0
    assert m["mean_abs_qdot.a"] == pytest.approx((0.5 + 0.5) * 0.5 / 2)
    assert m["mean_abs_qdot.b"] == pytest.approx(1.0)
    assert set(m) == {
        "final_error",
        "distance_error",
        "time_to_reach",
        "path_deviation",
        "mean_abs_q.a",
        "mean_abs_q.b",
        "mean_abs_qdot.a",
        "mean_abs_qdot.b",
    }


def test_time_to_reach_is_per_target():
    x_d = np.array([[1.0, 0.0]] * 2 + [[0.0, 1.0]] * 3)
    m = tiny(x_d=x_d).metrics()
    # errors: 1, .5, |(0.99,-1)|, |(1,-1)| all > δ on rows 0-3: 4 rows × .5 s / 2 targets
    assert m["time_to_reach"] == pytest.approx(4 * 0.5 / 2)
    assert tiny(x_d=x_d, info={"n_targets": 4}).metrics()["time_to_reach"] == pytest.approx(0.5)
    assert tiny().metrics(delta=0.6)["time_to_reach"] == pytest.approx(0.5)
    assert tiny().metrics(n_targets=2)["time_to_reach"] == pytest.approx(0.5)


def test_orthogonal_velocity():
    e = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    xdot = np.array([[3.0, 4.0], [1.0, -1.0], [5.0, 5.0]])
    np.testing.assert_allclose(orthogonal_velocity(xdot, e), [4.0, np.sqrt(2.0), 0.0])


def test_metrics_need_two_rows():
    with pytest.raises(pf.PinfollowError):
        tiny().head(1).metrics()


def test_errors_against_a_reference_run():
    a, b = tiny(), tiny()
    b.q = b.q + np.array([3.0, 4.0])
    b.x = b.x + np.array([0.0, 2.0])
    assert joint_error(a, b) == pytest.approx(5.0)
    assert task_error(a, b) == pytest.approx(2.0)
    with pytest.raises(pf.PinfollowError):
        joint_error(a, a.head(3))


def test_metrics_of_a_run_match_its_record():
    traj = pf.simulate(
        pf.load_config(
            pf.config.DEFAULT_CONFIG.parent / "paper_1d.yaml", {"simulation.duration": 2.0}
        )
    )
    m = traj.metrics()
    e = np.abs(traj.x[:, 0] - 1.0)
    assert m["final_error"] == pytest.approx(e[-1], abs=1e-15)
    assert m["distance_error"] == pytest.approx(e[:-1].mean(), rel=1e-12)
    assert m["path_deviation"] == pytest.approx(0.0, abs=1e-15)  # 1-D: no orthogonal part
    assert m["mean_abs_q.q_L"] == pytest.approx(np.abs(traj.q[:-1, 0]).mean(), rel=1e-12)


def _documented_keys() -> set[str]:
    """The first column of every table of docs/metrics.md."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "metrics.md").read_text()
    return {m.group(1) for m in re.finditer(r"^\| `([^`]+)` \|", text, flags=re.M)}


def _pattern(key: str) -> str:
    for kind in ("mean_abs_qdot", "mean_abs_q"):
        if key.startswith(kind + "."):
            return f"{kind}.<joint>"
    return key


def test_every_key_metrics_json_can_hold_is_documented(tmp_path, capsys):
    """Real runs that produce every key: a stall, a target out of reach, a failed run, a reference."""
    import json

    from conftest import CONFIGS

    from pinfollow.batch.sweep.reference import reference_errors
    from pinfollow.cli import main

    produced: set[str] = set()
    stall = pf.simulate(pf.load_config(CONFIGS / "leader_singularity.yaml"))
    m = stall.metrics()
    assert m["stalled_at_leader_singularity"] == 1.0 and "stall_time" in m
    produced |= set(m)
    far = tmp_path / "far"
    assert main(["run", "paper_3link", "--no-plot", "--out", str(far),
                 "--set", "task.targets=[[10, 10]]", "--set", "simulation.duration=1"]) == 0  # fmt: skip
    produced |= set(json.loads((far / "metrics.json").read_text()))
    failed = tmp_path / "failed"
    assert main(["run", "paper_3link", "--no-plot", "--out", str(failed),
                 "--set", "simulation.duration=0.5", "--set", "guard.max_task_speed=0.01"]) == 2  # fmt: skip
    produced |= set(json.loads((failed / "metrics.json").read_text()))
    s = pf.load_config("paper_1d", {"simulation.duration": 0.2})
    produced |= set(reference_errors(pf.simulate(s), pf.simulate(s), s))
    capsys.readouterr()
    keys = {_pattern(k) for k in produced}
    documented = _documented_keys()
    assert keys - documented == set(), "keys a run writes that docs/metrics.md lacks"
    assert documented - keys == set(), "rows of docs/metrics.md that no run writes"
