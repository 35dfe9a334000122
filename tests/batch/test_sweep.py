"""Sweeps: grid parsing, the product, resume, executors, the CLI."""

from __future__ import annotations

import concurrent.futures as cf
import csv
import json
from pathlib import Path

import pytest

from pinfollow.batch.sweep import expand_grid, parse_grid, run_sweep
from pinfollow.cli import main
from pinfollow.errors import ConfigError, PinfollowError

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "paper_1d.yaml"
SHORT = {"simulation.duration": 0.3}


def test_parse_grid_values_are_yaml_and_brackets_do_not_split():
    grid = parse_grid(
        ["follower.alpha=5,10.5", "task.targets=[[1.0]],[[0.5]]", "leader.type=paper"]
    )
    assert grid == {
        "follower.alpha": [5, 10.5],
        "task.targets": [[[1.0]], [[0.5]]],
        "leader.type": ["paper"],
    }


@pytest.mark.parametrize(
    ("items", "message"),
    [
        (["follower.alpha"], "no '='"),
        (["follower.alpha="], "no values"),
        (["follower.alpha=1,,2"], "empty value"),
        (["follower..alpha=1"], "not a dotted config key"),
        (["=1,2"], "not a dotted config key"),
        (["follower.alpha=1", "follower.alpha=2"], "given twice"),
        (["task.targets=[[1.0]"], "unbalanced"),
    ],
)
def test_bad_grids_raise_a_clear_config_error(items, message):
    with pytest.raises(ConfigError, match=message):
        parse_grid(items)


def test_grid_mapping_needs_lists():
    with pytest.raises(PinfollowError, match="expected a list"):
        parse_grid({"follower.alpha": 3})
    with pytest.raises(PinfollowError, match="no values"):
        parse_grid({"follower.alpha": []})


def test_expand_grid_is_the_cartesian_product_last_key_fastest():
    pts = expand_grid({"a": [1, 2], "b": ["x", "y", "z"]})
    assert len(pts) == 6
    assert pts[0] == {"a": 1, "b": "x"} and pts[1] == {"a": 1, "b": "y"} and pts[3]["a"] == 2


def test_bad_value_fails_before_any_run(tmp_path):
    with pytest.raises(ConfigError, match=r"follower\.alpha=-1.*positive"):
        run_sweep(CONFIG, ["follower.alpha=10,-1"], out=tmp_path, fixed=SHORT, progress=False)
    assert not (tmp_path / "runs").exists()


def test_resume_skips_finished_runs(tmp_path):
    grid = ["weights.q_F=0.1,1", "follower.alpha=5,10"]
    first = run_sweep(CONFIG, grid, out=tmp_path, fixed=SHORT, progress=False)
    assert (first.ran, first.skipped) == (4, 0)
    runs = sorted((tmp_path / "runs").glob("*/metrics.json"))
    assert len(runs) == 4
    again = run_sweep(CONFIG, grid, out=tmp_path, fixed=SHORT, progress=False)
    assert (again.ran, again.skipped) == (0, 4)
    assert [r["distance_error"] for r in again.rows] == [r["distance_error"] for r in first.rows]
    runs[0].unlink()  # a lost record is run again, the others are not
    third = run_sweep(CONFIG, grid, out=tmp_path, fixed=SHORT, progress=False)
    assert (third.ran, third.skipped) == (1, 3)
    with (tmp_path / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4
    assert list(rows[0])[:6] == [
        "run",
        "status",
        "simulation.duration",
        "weights.q_F",
        "follower.alpha",
        "distance_error",
    ]
    assert {r["weights.q_F"] for r in rows} == {"0.1", "1"}


def test_changing_the_config_reruns(tmp_path):
    run_sweep(CONFIG, ["follower.alpha=5"], out=tmp_path, fixed=SHORT, progress=False)
    other = run_sweep(
        CONFIG,
        ["follower.alpha=5"],
        out=tmp_path,
        fixed={"simulation.duration": 0.2},
        progress=False,
    )
    assert other.ran == 1


class CountingExecutor(cf.Executor):
    """A custom Executor: runs each call at submit, in this thread."""

    def __init__(self):
        self.calls = 0

    def submit(self, fn, /, *args, **kwargs):
        self.calls += 1
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:
            fut.set_exception(exc)
        return fut


def test_any_executor_gives_the_same_results():
    grid = {"weights.q_F": [0.1, 0.5, 2.0]}
    inline = run_sweep(CONFIG, grid, fixed=SHORT, progress=False)
    with cf.ThreadPoolExecutor(max_workers=2) as pool:
        threaded = run_sweep(CONFIG, grid, fixed=SHORT, executor=pool, progress=False)
    custom = CountingExecutor()
    counted = run_sweep(CONFIG, grid, fixed=SHORT, executor=custom, progress=False)
    assert custom.calls == 3
    for res in (threaded, counted):
        assert [r["weights.q_F"] for r in res.rows] == [0.1, 0.5, 2.0]
        assert [r["distance_error"] for r in res.rows] == [r["distance_error"] for r in inline.rows]


def test_process_pool_and_reference_errors(tmp_path):
    res = run_sweep(
        CONFIG,
        {"weights.q_F": [0.0, 1.0]},
        jobs=2,
        out=tmp_path,
        fixed=SHORT,
        reference={"follower.type": "centralized", "weights.q_F": 0.0},
        progress=False,
    )
    zero, one = res.rows
    # the null-space error is a projection of the joint error, never larger
    assert one["joint_error"] > 0 and one["nullspace_error"] > 0
    assert one["joint_error"] >= one["nullspace_error"]
    assert json.loads(next((tmp_path / "runs").glob("*/metrics.json")).read_text())
    assert zero["status"] == "done"


def test_failed_runs_are_recorded_not_fatal(tmp_path):
    class Failing(CountingExecutor):
        def submit(self, fn, /, *args, **kwargs):
            fut: cf.Future = cf.Future()
            fut.set_exception(RuntimeError("worker lost"))
            return fut

    res = run_sweep(
        CONFIG, {"follower.alpha": [5]}, executor=Failing(), fixed=SHORT, progress=False
    )
    assert res.failed and "worker lost" in res.failed[0]["error"]


def test_cli_sweep(tmp_path, capsys):
    out = tmp_path / "s"
    args = ["sweep", str(CONFIG), "--grid", "follower.alpha=5,10", "--set",
            "simulation.duration=0.3", "--jobs", "1", "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(args) == 0
    assert (out / "results.csv").is_file() and (out / "sweep.png").is_file()
    assert main(args) == 0
    assert "0 run now, 2 already done" in capsys.readouterr().out
    assert main(["sweep", str(CONFIG), "--grid", "follower.alpha", "--out", str(out)]) == 2
    assert "no '='" in capsys.readouterr().err


def test_run_id_changes_with_the_code(monkeypatch):
    """A resumed sweep must not reuse runs that another version of the code computed."""
    from pinfollow.batch import environment, sweep

    cfg, point = {"a": 1}, {"b": 2}
    before = sweep.run_id(cfg, point)
    monkeypatch.setattr(environment, "code_fingerprint", lambda: "another version")
    assert sweep.run_id(cfg, point) != before


def test_trajectories_come_back_by_value_and_the_caller_writes_them(tmp_path):
    """keep_trajectories: each worker returns its trajectory; this process writes the CSV."""
    import pinfollow as pf

    res = run_sweep(CONFIG, {"follower.alpha": [5, 10]}, jobs=2, out=tmp_path, fixed=SHORT,
                    keep_trajectories=True, progress=False)  # fmt: skip
    for row in res.rows:
        written = (tmp_path / "runs" / row["run"] / "trajectory.csv").read_bytes()
        traj = pf.simulate(
            pf.load_config(CONFIG, {**SHORT, "follower.alpha": row["follower.alpha"]})
        )
        traj.write_csv(tmp_path / "here.csv")
        assert written == (tmp_path / "here.csv").read_bytes()
