"""A run's files named in one module, written and read as one unit by every command.

``pinfollow/sim/outputs.py`` names the files and writes every run folder; these tests
check, with real processes and real files, that ``run`` writes the same bytes as before
the module existed (``tests/data/run_paper_3link``, written by the version before it),
that every JSON file is strict, and that sweep and experiment runs can be replayed and
rebuilt bit for bit (``pinfollow rerun``).
"""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import CONFIGS, PAPER_3LINK, REPO

import pinfollow as pf
from pinfollow.cli import main
from pinfollow.files.strictjson import dumps, strict
from pinfollow.sim import outputs

GOLDEN = Path(__file__).resolve().parent.parent / "data" / "run_paper_3link"


def strict_load(path: Path):  # noqa: ANN201
    """Parse ``path`` as a JavaScript or C parser would: NaN and Infinity are errors."""

    def refuse(token: str) -> None:
        raise ValueError(f"{path}: {token} is not JSON")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def test_the_names_of_a_run_s_files_are_those_of_the_contract():
    assert (outputs.CONFIG, outputs.TRAJECTORY, outputs.METRICS, outputs.PLOT) == (
        "config.yaml", "trajectory.csv", "metrics.json", "trajectory.png"
    )  # fmt: skip
    assert outputs.RUN.files == ("config.yaml", "trajectory.csv", "metrics.json", "trajectory.png")
    assert set(outputs.SERVE.files) == {
        "trajectory.csv",
        "metrics.json",
        "timing.json",
        "config.yaml",
    }
    assert (
        outputs.OVERRIDES in outputs.BATCH_RUN.files and outputs.CONFIG in outputs.BATCH_RUN.files
    )


def test_run_writes_the_bytes_of_the_version_before_the_outputs_module(tmp_path):
    out = tmp_path / "run"
    args = ["run", "paper_3link", "--out", str(out), "--no-plot"]
    assert main([*args, "--set", "simulation.duration=0.5"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "config.yaml",
        "metrics.json",
        "trajectory.csv",
    ]
    for name in ("trajectory.csv", "metrics.json"):
        assert (out / name).read_bytes() == (GOLDEN / name).read_bytes(), name
    golden_config = (GOLDEN / "config.yaml").read_text().replace("{REPO}", str(REPO))
    assert (out / "config.yaml").read_text() == golden_config


def test_strict_json_has_null_for_every_non_finite_number():
    data = {"a": math.nan, "b": [math.inf, -math.inf, 1.5], "c": {"d": float("nan")}}
    text = dumps(data)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [None, None, 1.5], "c": {"d": None}}
    import numpy as np

    assert strict({"x": np.float64("nan"), "y": np.arange(2), "z": Path("/p")}) == {
        "x": None, "y": [0, 1], "z": "/p"
    }  # fmt: skip
    with pytest.raises(TypeError, match="no JSON form for a set"):
        dumps({"s": {1, 2}})


def test_metrics_json_of_an_unreached_target_is_strict_and_reads_back_as_nan(tmp_path):
    """``time_to_reach`` of a run that never reaches its target was ``NaN`` before."""
    out = tmp_path / "run"
    args = ["run", str(PAPER_3LINK), "--out", str(out), "--no-plot"]
    args += ["--set", "simulation.duration=0.3", "--set", "task.targets=[[5.0, 5.0]]"]
    assert main(args) == 0
    raw = strict_load(out / "metrics.json")
    nulls = [k for k, v in raw.items() if v is None]
    back = outputs.read_metrics(out / "metrics.json")
    for key in nulls:
        assert math.isnan(back[key])
    assert all(isinstance(v, float) for v in back.values())


def test_run_out_on_a_proc_path_is_exit_2_without_a_traceback(tmp_path):
    """``/proc/1/cwd`` cannot be examined by an unprivileged user, and cannot be renamed by anyone."""
    for out in ("/proc/1/cwd", "/proc/self", "/proc/self/fd/0"):
        done = subprocess.run(
            [sys.executable, "-m", "pinfollow", "run", str(PAPER_3LINK), "--no-plot", "--out", out,
             "--set", "simulation.duration=0.05"],
            cwd=tmp_path, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert done.returncode == 2, (out, done.stderr)
        assert f"error: --out {out}:" in done.stderr and "Traceback" not in done.stderr


# -- sweeps and experiments: replayable runs (issue 23, item 5) ----------------------------


def _runs(out: Path) -> list[Path]:
    return sorted(p for p in (out / "runs").iterdir() if not p.name.startswith("."))


def test_a_sweep_run_keeps_its_config_and_reruns_bit_for_bit(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", str(PAPER_3LINK), "--grid", "follower.alpha=5,20", "--out", str(out)]
    args += ["--set", "simulation.duration=0.4", "--no-progress", "--jobs", "1"]
    assert main([*args, "--keep-trajectories"]) == 0
    runs = _runs(out)
    assert len(runs) == 2
    for run in runs:
        assert sorted(p.name for p in run.iterdir()) == [
            "config.yaml", "metrics.json", "overrides.json", "trajectory.csv"
        ]  # fmt: skip
        strict_load(run / "metrics.json")
        strict_load(run / "overrides.json")
    capsys.readouterr()
    # the rebuilt run: the same trajectory.csv bytes and metrics
    again = tmp_path / "again"
    assert main(["rerun", str(runs[0]), "--out", str(again), "--no-plot"]) == 0
    printed = capsys.readouterr().out
    assert f"same as the record in {runs[0]}: trajectory.csv byte for byte" in printed
    assert (again / "trajectory.csv").read_bytes() == (runs[0] / "trajectory.csv").read_bytes()
    # its config is the sweep point's: alpha as the overrides say
    point = json.loads((runs[0] / "overrides.json").read_text())
    scenario = pf.load_config(again / "config.yaml")
    assert scenario.config["follower"]["alpha"] == point["follower.alpha"]


def test_a_sweep_run_without_its_trajectory_is_rebuilt_by_rerun(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", str(PAPER_3LINK), "--grid", "follower.alpha=10", "--out", str(out)]
    assert main([*args, "--set", "simulation.duration=0.3", "--no-progress", "--jobs", "1"]) == 0
    (run,) = _runs(out)
    assert not (run / "trajectory.csv").exists()
    if importlib.util.find_spec("meshcat") is not None:  # view says how to replay it [viz]
        assert main(["view", str(run), "--html", str(tmp_path / "x.html")]) == 2
        err = capsys.readouterr().err
        assert "--keep-trajectories" in err and f"pinfollow rerun {run}" in err
    again = tmp_path / "again"
    assert main(["rerun", str(run), "--out", str(again), "--no-plot"]) == 0
    assert "metrics bit for bit" in capsys.readouterr().out
    assert len(pf.Trajectory.read_csv(again / "trajectory.csv")) == 31


def test_rerun_says_when_the_record_differs_and_never_writes_over_it(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", str(PAPER_3LINK), "--grid", "follower.alpha=10", "--out", str(out)]
    assert (
        main([*args, "--set", "simulation.duration=0.3", "--no-progress", "--keep-trajectories"])
        == 0
    )
    (run,) = _runs(out)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    assert main(["rerun", str(run), "--out", str(run)]) == 2
    assert "is RUN_DIR itself" in capsys.readouterr().err
    metrics = json.loads((run / "metrics.json").read_text())
    metrics["final_error"] += 1e-12
    (run / "metrics.json").write_text(json.dumps(metrics))
    assert main(["rerun", str(run), "--out", str(tmp_path / "again"), "--no-plot"]) == 1
    err = capsys.readouterr().err
    assert "differs from the record: metrics differ: final_error" in err
    assert {p.name: p.read_bytes() for p in run.iterdir()}.keys() == before.keys()


@pytest.mark.slow
def test_an_experiment_run_is_replayable_and_reruns_bit_for_bit(tmp_path, capsys):
    pytest.importorskip("meshcat")
    out = tmp_path / "exp"
    args = ["experiment", str(CONFIGS / "experiment_3link.yaml"), "--participants", "1"]
    args += ["--set", "task.targets=[[0.33, 0.6]]", "--set", "task.target_duration=1.0"]
    args += ["--out", str(out), "--no-progress", "--jobs", "1", "--keep-trajectories"]
    assert main(args) == 0
    runs = _runs(out)
    assert len(runs) >= 4  # HC, PC, PC-S, PC-N, ...
    html = tmp_path / "run.html"
    assert main(["view", str(runs[0]), "--html", str(html)]) == 0
    assert html.stat().st_size > 0
    capsys.readouterr()
    assert main(["rerun", str(runs[-1]), "--out", str(tmp_path / "again"), "--no-plot"]) == 0
    assert "trajectory.csv byte for byte" in capsys.readouterr().out


def test_rerun_refuses_what_it_cannot_rebuild(tmp_path, capsys, make_run_dir):
    run = make_run_dir(PAPER_3LINK, 0.1)
    session = tmp_path / "session"
    session.mkdir()
    for name in ("config.yaml", "trajectory.csv", "metrics.json"):
        (session / name).write_bytes((run / name).read_bytes())
    (session / "timing.json").write_text("{}\n")
    marked = tmp_path / "marked"
    marked.mkdir()
    (marked / "config.yaml").write_bytes((run / "config.yaml").read_bytes())
    (marked / "INCOMPLETE").write_text("failed: E\n")
    for folder, needle in (
        (session, "a session of 'pinfollow serve' or 'device'"),
        (marked, "not a complete run (failed: E)"),
        (tmp_path / "nowhere", "not found"),
    ):
        assert main(["rerun", str(folder), "--out", str(tmp_path / "new")]) == 2
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err, err
    assert not (tmp_path / "new").exists()
