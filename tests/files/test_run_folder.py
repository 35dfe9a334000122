"""A run folder is always one run: written as a unit, marked when incomplete, refused by view."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import PAPER_3LINK, REPO

import pinfollow as pf
from pinfollow.cli import main
from pinfollow.files.atomic import umask, write_text
from pinfollow.files.runfolder import (
    INCOMPLETE,
    IncompleteRunError,
    RunFolder,
    check_complete,
    incomplete_reason,
    sweep_stale,
)


def leftovers(parent: Path, name: str) -> list[str]:
    """Staging or replaced folders of ``name`` left in ``parent``."""
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(f".{name}."))


def test_commit_replaces_the_old_run_whole(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "trajectory.csv").write_text("old")
    (out / "metrics.json").write_text("{}")
    with pytest.raises(
        pf.OutputError, match="holds metrics.json, trajectory.csv, which no run writes"
    ):
        RunFolder(out).open()  # by default only an empty folder is replaced
    with RunFolder(out, replaces=("trajectory.csv", "metrics.json")) as folder:
        assert folder.staging is not None and folder.staging.parent == tmp_path
        assert (folder.staging / INCOMPLETE).is_file()
        assert (out / "trajectory.csv").read_text() == "old"  # untouched until the end
        write_text(folder.file("config.yaml"), "name: new\n")
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml"]
    assert leftovers(tmp_path, "run") == []
    assert incomplete_reason(out) is None
    assert (out.stat().st_mode & 0o777) == 0o777 & ~umask()


def test_an_exception_keeps_what_was_written_marked(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(ZeroDivisionError), RunFolder(out) as folder:
        write_text(folder.file("config.yaml"), "name: new\n")
        1 / 0  # noqa: B018
    assert sorted(p.name for p in out.iterdir()) == [INCOMPLETE, "config.yaml"]
    assert "failed: ZeroDivisionError" in incomplete_reason(out)
    with pytest.raises(IncompleteRunError, match="not a complete run.*ZeroDivisionError"):
        check_complete(out)


def test_a_failure_before_any_file_leaves_the_old_run(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text('{"final_error": 1.0}')
    with pytest.raises(KeyError), RunFolder(out, replaces=("metrics.json",)):
        raise KeyError("x")
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]
    assert leftovers(tmp_path, "run") == []


def test_file_names_stay_inside_the_folder(tmp_path):
    with RunFolder(tmp_path / "run") as folder:
        for bad in ("../x", "a/b", INCOMPLETE, ""):
            with pytest.raises(pf.PinfollowError, match="not a file name"):
                folder.file(bad)
        write_text(folder.file("ok.txt"), "")


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_staging_folders_are_swept_only_when_their_process_is_gone(tmp_path):
    out = tmp_path / "run"
    with RunFolder(out) as folder:  # a staging folder of this (live) process
        live = folder.staging
        host = live.name.split("@", 1)[1].rsplit("-", 1)[0]
        dead = tmp_path / f".run.staging-{dead_pid()}@{host}-abc123"
        dead.mkdir()
        other_host = tmp_path / f".run.staging-{dead_pid()}@elsewhere-abc123"
        other_host.mkdir()
        assert sweep_stale(out) == [dead]
        assert live.is_dir() and other_host.is_dir()


def test_a_failing_run_is_one_run_marked_and_view_refuses_it(tmp_path, make_run_dir, capsys):
    out = make_run_dir(PAPER_3LINK, 0.3)
    old_config = (out / "config.yaml").read_text()
    code = main(
        ["run", str(PAPER_3LINK), "--out", str(out), "--no-plot",
         "--set", "simulation.duration=0.5", "--set", "guard.max_task_speed=0.01"]
    )  # fmt: skip
    assert code == 2
    names = sorted(p.name for p in out.iterdir())
    assert names == [INCOMPLETE, "config.yaml", "metrics.json", "trajectory.csv"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "failed"
    traj = pf.Trajectory.read_csv(out / "trajectory.csv")
    assert len(traj) == metrics["stopped_at_step"]  # the steps of this run, not the old one's
    assert (out / "config.yaml").read_text() != old_config
    assert "max_task_speed: 0.01" in (out / "config.yaml").read_text()
    capsys.readouterr()
    pytest.importorskip("meshcat", reason="pinfollow view needs the viz extra (meshcat)")
    html = tmp_path / "page.html"
    assert main(["view", str(out), "--html", str(html)]) == 2
    err = capsys.readouterr().err
    assert f"{out}: not a complete run (failed: MeasurementError" in err
    assert not html.exists()


def test_a_run_folder_of_an_older_version_with_status_failed_is_refused(tmp_path, make_run_dir):
    out = make_run_dir(PAPER_3LINK, 0.3)
    metrics = json.loads((out / "metrics.json").read_text())
    (out / "metrics.json").write_text(json.dumps({**metrics, "status": "failed", "error": "E"}))
    with pytest.raises(IncompleteRunError, match="failed: E"):
        check_complete(out)


KILLED_RUN = [sys.executable, "-m", "pinfollow", "run", str(PAPER_3LINK), "--no-plot"]


def test_sigkill_mid_run_leaves_the_old_run_and_a_folder_view_refuses(tmp_path, make_run_dir):
    out = make_run_dir(PAPER_3LINK, 0.3)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    cmd = [*KILLED_RUN, "--out", str(out), "--set", "simulation.duration=50000"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        staging = []
        while time.monotonic() < deadline and proc.poll() is None:
            staging = [
                p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.staging-")
            ]
            if staging and (staging[0] / "config.yaml").is_file():
                break
            time.sleep(0.05)
        assert staging and proc.poll() is None, "the run never got to simulating"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # the folder is the old run, byte for byte; the killed run's folder is refused
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    check_complete(out)
    stale = staging[0]
    assert "being written by process" in incomplete_reason(stale)
    pytest.importorskip("meshcat", reason="pinfollow view needs the viz extra (meshcat)")
    done = subprocess.run(
        [sys.executable, "-m", "pinfollow", "view", str(stale), "--html", str(tmp_path / "x.html")],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2 and "not a complete run (being written by process" in done.stderr
    # the next run into the same folder removes what the killed one left
    assert main([*KILLED_RUN[3:], "--out", str(out), "--set", "simulation.duration=0.2"]) == 0
    assert not stale.exists() and leftovers(out.parent, out.name) == []


def test_a_folder_holding_other_files_is_never_replaced(tmp_path, capsys, monkeypatch):
    project = tmp_path / "project"
    (project / "src").mkdir(parents=True)
    (project / "notes.txt").write_text("mine")
    monkeypatch.chdir(project)
    for out in (".", str(project)):
        assert main(run_args(out)) == 2
        err = capsys.readouterr().err
        assert f"--out {out}: holds notes.txt, src/, which no run writes" in err
    assert sorted(p.name for p in project.iterdir()) == ["notes.txt", "src"]
    assert leftovers(tmp_path, "project") == []


def test_a_symbolic_link_to_a_run_folder_is_followed_and_kept(tmp_path, make_run_dir):
    real = make_run_dir(PAPER_3LINK, 0.1)
    link = tmp_path / "latest"
    link.symlink_to(real)
    assert main(run_args(str(link), "simulation.duration=0.2")) == 0
    assert link.is_symlink() and link.resolve() == real.resolve()
    assert len(pf.Trajectory.read_csv(link / "trajectory.csv")) == 21
    assert leftovers(real.parent, real.name) == []


def run_args(out: str, *sets: str) -> list[str]:
    args = ["run", str(PAPER_3LINK), "--out", out, "--no-plot", "--set", "simulation.duration=0.1"]
    for item in sets:
        args += ["--set", item]
    return args
