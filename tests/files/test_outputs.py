"""Outputs that cannot be written, inputs of view that are no trajectory, runs that do not fit in memory.

Every case exits with status 2 and a message naming the option, the path and the reason,
and leaves no temporary file. Full and read-only disks are real filesystems (a tmpfs
mounted for the test; skipped where mounting is not allowed).
"""

from __future__ import annotations

import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import PAPER_3LINK, REPO

import pinfollow as pf
from pinfollow.batch.sweep import write_results
from pinfollow.cli import main
from pinfollow.files.atomic import write_json
from pinfollow.sim.memory import row_floats

SECRET = "SECRET-4c1d"


@pytest.fixture(scope="module")
def finished_run(make_run_dir) -> Path:
    """One complete run folder (0.1 s of the 3-link arm), made once for this module."""
    return make_run_dir(PAPER_3LINK, 0.1)


@pytest.fixture
def run_copy(finished_run, tmp_path) -> Path:
    """A copy of :func:`finished_run` to spoil."""
    return Path(shutil.copytree(finished_run, tmp_path / "run"))


def temporaries(root: Path) -> list[Path]:
    """Temporary files of atomic writes and staging folders of run folders under ``root``."""
    return [
        p for p in root.rglob("*")
        if p.name.endswith(".tmp") or ".staging-" in p.name or ".replaced-" in p.name
    ]  # fmt: skip


def run(out: Path, *extra: str) -> list[str]:
    return ["run", str(PAPER_3LINK), "--out", str(out), "--no-plot", *extra]


def fill(disk: Path) -> None:
    """Fill a small filesystem to the last byte."""
    with open(disk / "filler", "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\0" * 4096)
        except OSError:
            pass


def test_out_that_is_a_file(tmp_path, capsys):
    out = tmp_path / "file.txt"
    out.write_text("keep")
    assert main(run(out)) == 2
    assert f"--out {out}: is a file, not a folder" in capsys.readouterr().err
    assert out.read_text() == "keep" and temporaries(tmp_path) == []


def test_out_under_a_file(tmp_path, capsys):
    (tmp_path / "file.txt").write_text("keep")
    out = tmp_path / "file.txt" / "run"
    assert main(run(out)) == 2
    err = capsys.readouterr().err
    assert (
        f"--out {out}: {tmp_path / 'file.txt'} is a file, so no folder can be made under it" in err
    )


def test_out_on_a_read_only_disk(read_only_disk, capsys):
    for out in (read_only_disk / "new", read_only_disk / "old", read_only_disk / "a" / "b"):
        assert main(run(out, "--set", "simulation.duration=0.1")) == 2
        assert (
            f"--out {out}: the folder {read_only_disk} cannot be written" in capsys.readouterr().err
        )
    assert sorted(p.name for p in read_only_disk.iterdir()) == ["old"]


def test_out_on_a_full_disk_keeps_the_old_run_and_leaves_nothing(small_disk, capsys):
    out = small_disk / "run"
    assert main(run(out, "--set", "simulation.duration=0.05")) == 0  # a small complete run
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    # 1001 rows of about 400 bytes do not fit in 256 kB
    assert main(run(out, "--set", "simulation.duration=10")) == 2
    err = capsys.readouterr().err
    assert f"--out {out}: trajectory.csv cannot be written: No space left on device" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert temporaries(small_disk) == []


def test_metrics_results_and_html_on_a_full_disk_leave_no_temporary(small_disk, finished_run):
    fill(small_disk)
    rows = [{"run": "a", "status": "ok", "final_error": 0.5, "note": "x" * 5000}] * 50
    with pytest.raises(pf.OutputError, match=r"metrics.json: cannot be written: No space left"):
        write_json(small_disk / "metrics.json", {"x": "y" * 100_000})
    with pytest.raises(pf.OutputError, match=r"results.csv: cannot be written: No space left"):
        write_results(small_disk / "results.csv", rows)
    pytest.importorskip("meshcat")
    page = small_disk / "page.html"
    assert main(["view", str(finished_run), "--html", str(page)]) == 2
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler"]


@pytest.mark.parametrize("where", ["folder", "under a file", "read-only"])
def test_html_target_that_cannot_be_written(where, tmp_path, finished_run, request, capsys):
    pytest.importorskip("meshcat")
    run_dir = finished_run
    if where == "folder":
        html, reason = tmp_path, "is a folder, expected a file to write"
    elif where == "under a file":
        (tmp_path / "f").write_text("")
        html, reason = tmp_path / "f" / "page.html", f"{tmp_path / 'f'} is a file"
    else:
        disk = request.getfixturevalue("read_only_disk")
        html, reason = disk / "page.html", f"the folder {disk} cannot be written"
    assert main(["view", str(run_dir), "--html", str(html)]) == 2
    assert f"--html {html}: {reason}" in capsys.readouterr().err
    assert temporaries(tmp_path) == []


GARBAGE = {
    "binary": bytes(range(256)) * 40,
    "not UTF-8": b"t,x.x\n\xff\xfe" + SECRET.encode() + b"\n",
    "a text that is no table": f"{SECRET} is a line of prose, with a comma\nand another\n".encode(),
    "a huge line": b"t," + b"9" * (2 << 20) + b"\n",
    "letters among numbers": f"t,x.x,xdot.x,vF.x,xd.x\n0,1,2,3,4\n0.1,{SECRET},2,3,4\n".encode(),
    "ragged rows": b"t,x.x,xdot.x,vF.x,xd.x\n0,1,2,3,4\n0.1,1,2\n",
    "unknown axis": f"t,x.{SECRET},xdot.x\n0,1,2\n".encode(),
    "no t column": f"{SECRET},x.x\n0,1\n".encode(),
}
GARBAGE_SAYS = {
    "binary": "a binary file",
    "not UTF-8": "not a text file (line 2 is not UTF-8)",
    "a text that is no table": "line 2 has 1 field, the header 2",
    "a huge line": "line 1 is longer than 1048576 characters",
    "letters among numbers": "line 3, column 2: not a number",
    "ragged rows": "line 3 has 3 fields, the header 5",
    "no t column": "no 't' column",
    "unknown axis": "expected task position columns among x.x, x.y, x.z",
}


@pytest.mark.parametrize("case", list(GARBAGE))
def test_view_of_a_garbage_trajectory(case, run_copy, capsys):
    run_dir = run_copy
    (run_dir / "trajectory.csv").write_bytes(GARBAGE[case])
    pytest.importorskip("meshcat", reason="pinfollow view needs the viz extra (meshcat)")
    assert main(["view", str(run_dir), "--html", str(run_dir / "page.html")]) == 2
    err = capsys.readouterr().err
    assert f"{run_dir / 'trajectory.csv'}: {GARBAGE_SAYS[case]}" in err
    assert SECRET not in err and "Traceback" not in err
    assert not (run_dir / "page.html").exists()


def limited(cmd: list[str], address_space: int) -> subprocess.CompletedProcess:
    """Run ``cmd`` with its address space limited to ``address_space`` bytes (ulimit -v)."""

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    return subprocess.run(
        cmd, cwd=REPO, capture_output=True, text=True, timeout=300, preexec_fn=limit
    )


@pytest.mark.parametrize("command", ["check", "run"])
def test_a_run_that_does_not_fit_in_memory_is_refused_up_front(command, tmp_path):
    # 1e7 steps of 23 numbers (the 3-link arm with its guard) need 3.7 GB; the process
    # may use 2 GB, of which importing pinfollow takes about 0.4
    cmd = [sys.executable, "-m", "pinfollow", command, str(PAPER_3LINK)]
    cmd += ["--set", "simulation.duration=100000"]
    if command == "run":
        cmd += ["--out", str(tmp_path / "run"), "--no-plot"]
    done = limited(cmd, 2 * 1024**3)
    assert done.returncode == 2, done.stderr
    assert (
        f"{PAPER_3LINK}: simulation.duration: a run of 10000001 recorded steps needs about 3.68 GB"
        in done.stderr
    )
    assert "(2 x 23 numbers of 8 bytes a step)" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "run").exists() and temporaries(tmp_path) == []


def test_the_memory_estimate_counts_what_the_record_holds():
    scenario = pf.load_config(PAPER_3LINK, {"simulation.duration": 0.2})
    traj = pf.simulate(scenario)
    m, n_diag = 2, len(scenario.controller.diagnostic_names)
    # the CSV has the task axes of x and xdot; the record keeps the frame's 3-D values
    assert traj.table().shape[1] == 1 + 3 + 3 + 4 * m + n_diag
    assert row_floats(3, 3, m, n_diag, sensor=False) == traj.table().shape[1] - 2 * m + 6 == 23
