"""The command line: run and check end to end, and every user error as exit 2 without traceback."""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys

import pytest
from cases import ERROR_CASES
from conftest import PAPER_1D, PAPER_3LINK, REPO, read_config, set_key, write_config

from pinfollow import cli
from pinfollow.config import DEFAULT_CONFIG, load_config

CONTRACT_METRICS = {"final_error", "distance_error", "time_to_reach", "path_deviation"}


def run_cli(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def check_outputs(out_dir, joints, axes):
    for name in ("trajectory.csv", "metrics.json", "config.yaml", "trajectory.png"):
        assert (out_dir / name).is_file(), name
        assert (out_dir / name).stat().st_size > 0
    with (out_dir / "trajectory.csv").open() as fh:
        header = next(csv.reader(fh))
    expected = ["t"] + [f"q.{j}" for j in joints] + [f"qdot.{j}" for j in joints]
    for prefix in ("x", "xdot", "vF", "xd"):
        expected += [f"{prefix}.{a}" for a in axes]
    assert header[: len(expected)] == expected
    metrics = json.loads((out_dir / "metrics.json").read_text())
    keys = CONTRACT_METRICS | {f"mean_abs_q.{j}" for j in joints}
    keys |= {f"mean_abs_qdot.{j}" for j in joints}
    assert keys <= set(metrics)
    assert all(isinstance(v, float) for v in metrics.values())
    return header, metrics


@pytest.mark.parametrize(
    ("config", "joints", "axes"),
    [(PAPER_1D, ["q_L", "q_F"], ["x"]), (PAPER_3LINK, ["hip", "shoulder", "elbow"], ["x", "z"])],
)
def test_run_paper_configs(tmp_path, capsys, config, joints, axes):
    out = tmp_path / "run"
    code, stdout, err = run_cli(
        capsys, "run", str(config), "--out", str(out), "--set", "simulation.duration=0.5"
    )
    assert code == 0, err
    assert "final_error" in stdout
    header, metrics = check_outputs(out, joints, axes)
    with (out / "trajectory.csv").open() as fh:
        assert sum(1 for _ in fh) == 1 + 51
    # the resolved config reproduces the run
    code, _, err = run_cli(capsys, "check", str(out / "config.yaml"))
    assert code == 0, err


def test_run_without_config_runs_the_default(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, stdout, err = run_cli(capsys, "run", "--out", "out", "--set", "simulation.duration=1")
    assert code == 0, err
    default = load_config(DEFAULT_CONFIG)
    joints = default.robot.joint_names
    assert all(default.robot.model.joints[i].nq == 1 for i in range(1, len(joints) + 1))
    check_outputs(tmp_path / "out", joints, default.task.axes)


def test_run_default_out_dir(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(
        capsys, "run", str(PAPER_1D), "--no-plot", "--set", "simulation.duration=0.1"
    )
    assert code == 0, err
    assert (tmp_path / "runs" / "paper_1d" / "trajectory.csv").is_file()
    assert not (tmp_path / "runs" / "paper_1d" / "trajectory.png").exists()


def test_check_valid(capsys):
    code, out, _ = run_cli(capsys, "check", str(PAPER_3LINK))
    assert code == 0 and "valid" in out


def test_console_module_entry_point(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-m", "pinfollow", "check", str(PAPER_1D)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    proc = subprocess.run(
        [sys.executable, "-m", "pinfollow", "run", str(tmp_path / "nope.yaml")],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "nope.yaml" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("key", "value", "err_key", "text"),
    [c[1:] for c in ERROR_CASES],
    ids=[c[0] for c in ERROR_CASES],
)
@pytest.mark.parametrize("command", ["check", "run"])
def test_cli_user_errors(tmp_path, capsys, command, key, value, err_key, text):
    path = write_config(tmp_path, set_key(read_config(PAPER_3LINK), key, value))
    argv = [command, str(path)] + (["--out", str(tmp_path / "o")] if command == "run" else [])
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert str(path) in err and err_key in err and text in err
    assert "Traceback" not in err
    assert err.startswith("error: ")


def test_cli_missing_file_and_malformed_yaml(tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", str(tmp_path / "absent.yaml"))
    assert code == 2 and "absent.yaml" in err and "not found" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("task: {frame: [\n")
    code, _, err = run_cli(capsys, "check", str(bad))
    assert code == 2 and "bad.yaml" in err and "YAML" in err and "Traceback" not in err


def test_cli_urdf_rejected_by_pinocchio(tmp_path, capsys):
    (tmp_path / "broken.urdf").write_text('<robot name="x"><link name="a">')
    path = write_config(tmp_path, set_key(read_config(PAPER_3LINK), "model.urdf", "broken.urdf"))
    code, _, err = run_cli(capsys, "check", str(path))
    assert code == 2
    assert "broken.urdf" in err and "model.urdf" in err and "Traceback" not in err


def test_cli_set_without_equals(tmp_path, capsys):
    code, _, err = run_cli(
        capsys, "run", str(PAPER_1D), "--out", str(tmp_path), "--set", "follower.alpha"
    )
    assert code == 2
    assert "KEY=VALUE" in err and str(PAPER_1D) in err and "Traceback" not in err
    code, _, err = run_cli(capsys, "check", str(PAPER_1D), "--set", "follower.alpha=-1")
    assert code == 2 and "follower.alpha" in err


def test_cli_debug_shows_the_traceback(capsys):
    code, _, err = run_cli(capsys, "--debug", "check", str(PAPER_1D), "--set", "follower.alpha=-1")
    assert code == 2 and "Traceback" in err


@pytest.mark.parametrize(
    ("setting", "match"),
    [("follower.alpha=0.05", "alpha > gamma"), ("follower.alpha=1.5", "alpha > K")],
)
def test_cli_warns_but_runs(tmp_path, capsys, setting, match):
    code, _, err = run_cli(
        capsys,
        "run",
        str(PAPER_3LINK),
        "--out",
        str(tmp_path),
        "--no-plot",
        "--set",
        setting,
        "--set",
        "simulation.duration=0.1",
    )
    assert code == 0
    assert "warning:" in err and match in err
    assert (tmp_path / "metrics.json").is_file()


def test_cli_debug_after_the_command(capsys):
    code, _, err = run_cli(capsys, "check", str(PAPER_1D), "--debug", "--set", "follower.alpha=-1")
    assert code == 2 and "Traceback" in err


def test_check_reports_every_error_it_can_find_in_one_pass(tmp_path, capsys):
    text = PAPER_3LINK.read_text().replace("../urdf/", str(REPO / "urdf") + "/")
    text = text.replace("  alpha: 10.0", "  alpha: -3\n  alpah: 2").replace("dt: 0.01", "dt: -1")
    path = tmp_path / "c.yaml"
    path.write_text(text.replace("weights: {hip: 1.0,", "weights: {hip: -1.0,"))
    assert cli.main(["check", str(path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"error: {path}: follower.alpah: unknown key. Did you mean 'alpha' or 'module_path'? "
        "Keys of follower: type, weights, module_path, alpha, initial_estimate, synergy",
        f"error: {path}: weights.hip: expected a number >= 0, got -1.0",
        f"error: {path}: simulation.dt: expected a positive number, got -1",  # required
        f"error: {path}: follower.alpha: expected a positive number, got -3",
        f"error: {path}: 4 errors (each found with the keys of the errors before it left out, "
        "or a required number set to the default config's)",
    ]
    # one error: the one line it always was; a required name stops the pass
    assert cli.main(["check", str(PAPER_3LINK), "--set", "task.frame=hnd"]) == 2
    assert capsys.readouterr().err.count("error:") == 1
    both = ["check", str(path), "--set", "task.frame=hnd"]
    assert cli.main(both) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 2 + 1 and "task.frame: unknown frame" in err  # alpah, frame


@pytest.mark.parametrize(("alpha", "warns"), [(100, True), (1e6, True), (99.9, False)])
def test_check_warns_when_alpha_is_at_or_above_one_over_dt(capsys, alpha, warns):
    assert cli.main(["check", str(PAPER_3LINK), "--set", f"follower.alpha={alpha}"]) == 0
    err = capsys.readouterr().err
    says = "is at or above 1/dt = 100 /s: the estimate's step α·dt is capped at 1"
    assert (says in err) is warns


def test_the_fit_table_keeps_its_columns_with_long_joint_names():
    from pinfollow.cli.fit import table_width

    keys = ["follower.alpha", "posture.gains." + "j" * 60, "leader.delay"]
    width = table_width(keys)
    rows = [f"  {k:{width}s} {1.5:10.4g}" for k in keys]
    assert len({len(r) for r in rows}) == 1 and width == len(keys[1])
    assert table_width(["a"]) == 44  # short names: the column as before
    assert table_width(["x" * 100_000]) == len("x" * 80 + "... (100,000 characters)")  # cut


@pytest.mark.parametrize(
    "setting",
    ["partition.follower=[{name}]", "task.frame={name}", "{name}=1", "follower.{name}=1"],
)
def test_a_100_kB_name_is_cut_in_check_s_message(capsys, setting):
    name = "j" * 100_000
    assert cli.main(["check", str(PAPER_3LINK), "--set", setting.format(name=name)]) == 2
    err = capsys.readouterr().err
    assert len(err) < 1000 and re.search(r"\.\.\.'? \(100,00\d characters\)", err), err


def test_version_is_the_installed_distributions_with_pinocchio_and_python(capsys):
    import platform
    from importlib.metadata import version

    import pinfollow

    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    printed = capsys.readouterr().out.strip()
    assert printed == (
        f"pinfollow {version('pinfollow')} (Pinocchio {version('pin')}, "
        f"Python {platform.python_version()})"
    )
    assert pinfollow.__version__ == version("pinfollow")
