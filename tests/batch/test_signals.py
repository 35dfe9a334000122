"""A sweep's or experiment's processes end with it: real signals to real processes.

``pinfollow sweep/experiment --jobs 2`` run as subprocesses with runs of about a second;
once the first run is recorded the test sends SIGKILL, SIGTERM or Ctrl-C (SIGINT to the
process group, as a terminal does) and checks the facts: the pool's workers are gone
(never reparented to run the queue), the command did not wait for the queued runs,
``results.csv`` lists exactly the runs whose records exist, and the exit status.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import CONFIGS, REPO, finished_runs

from pinfollow.batch.sweep import run_sweep
from pinfollow.fast import kernels
from pinfollow.files.pids import pid_alive

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="reads a process's children from /proc"
)

#: Seconds of simulated time of one run of paper_3link (dt 0.01): about a second of work.
DURATION = 400 if kernels.AVAILABLE else 80
RUNS = 8


def children(pid: int) -> set[int]:
    """The child processes of ``pid`` (Linux: /proc/PID/task/*/children)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out.update(int(c) for c in (task / "children").read_text().split())
        except OSError:
            pass
    return out


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "pinfollow", *args, "--jobs", "2", "--no-progress"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip


def records(out: Path) -> list[Path]:
    return finished_runs(out)


def wait_for_first_record(proc: subprocess.Popen, out: Path) -> set[int]:
    """Wait until a run is recorded; return the pool's workers (the children) by then."""
    deadline = time.monotonic() + 300
    workers: set[int] = set()
    while not records(out):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no run was recorded"
        workers |= children(proc.pid)
        time.sleep(0.05)
    workers |= children(proc.pid)
    assert len(workers) >= 2, workers
    return workers


def wait_gone(pids: set[int]) -> None:
    deadline = time.monotonic() + 60
    while any(pid_alive(p) for p in pids):
        assert time.monotonic() < deadline, f"still alive: {[p for p in pids if pid_alive(p)]}"
        time.sleep(0.05)


def result_rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as fh:
        return list(csv.DictReader(fh))


def sweep_args(out: Path) -> list[str]:
    alphas = ",".join(str(5 + i) for i in range(RUNS))
    return ["sweep", str(CONFIGS / "paper_3link.yaml"), "--grid", f"follower.alpha={alphas}",
            "--set", f"simulation.duration={DURATION}", "--out", str(out)]  # fmt: skip


def test_sigkill_of_a_sweep_ends_its_workers(tmp_path):
    """The issue's case: SIGKILL to the parent; its workers must not run the queue on."""
    out = tmp_path / "out"
    proc = start(*sweep_args(out))
    workers = wait_for_first_record(proc, out)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    wait_gone(workers)
    recorded = len(records(out))
    assert recorded < RUNS
    time.sleep(1.0)
    assert len(records(out)) == recorded  # nothing runs on into the output folder


@pytest.mark.parametrize(
    ("how", "status", "said"),
    [("sigterm", 143, "terminated (SIGTERM)"), ("ctrl-c", 130, "\ninterrupted\n")],
)
def test_sigterm_and_ctrl_c_stop_at_once_and_keep_what_finished(tmp_path, how, status, said):
    """SIGTERM to an experiment, Ctrl-C to a sweep: queued runs are cancelled, running ones
    stopped, results.csv lists the finished ones, and the workers are gone."""
    out = tmp_path / "out"
    if how == "sigterm":
        args = ["experiment", str(CONFIGS / "experiment_3link.yaml"), "--participants", "1",
                "--set", f"simulation.duration={DURATION}", "--out", str(out)]  # fmt: skip
        total = 6
    else:
        args, total = sweep_args(out), RUNS
    proc = start(*args)
    workers = wait_for_first_record(proc, out)
    if how == "sigterm":
        os.kill(proc.pid, signal.SIGTERM)
    else:
        os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert said in err and "interrupted:" in err and "Traceback" not in err
    wait_gone(workers)
    done = result_rows(out)
    assert 1 <= len(done) < total  # the queue was not waited for
    assert {r["run"] for r in done} == {p.parent.name for p in records(out)}
    assert all(r["status"] == "done" for r in done)
    if how == "sigterm":
        assert not (out / "metrics.csv").exists()  # the experiment's tables need every run


class InterruptingExecutor(cf.Executor):
    """Runs each task at submit in this thread; the third submit is a Ctrl-C."""

    def __init__(self):
        self.calls = 0

    def submit(self, fn, /, *args, **kwargs):
        self.calls += 1
        if self.calls == 3:
            raise KeyboardInterrupt
        fut: cf.Future = cf.Future()
        fut.set_result(fn(*args, **kwargs))
        return fut


def test_an_interrupted_sweep_writes_the_results_of_what_finished(tmp_path, capsys):
    grid = {"follower.alpha": [5, 10, 20, 40]}
    fixed = {"simulation.duration": 0.3}
    config = CONFIGS / "paper_1d.yaml"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(config, grid, executor=InterruptingExecutor(), out=tmp_path, fixed=fixed,
                  progress=False)  # fmt: skip
    assert [r["follower.alpha"] for r in result_rows(tmp_path)] == ["5", "10"]
    assert (
        "interrupted: 2 of 4 runs finished (2 run now, 0 already done)" in capsys.readouterr().err
    )
    again = run_sweep(config, grid, out=tmp_path, fixed=fixed, progress=False)
    assert (again.ran, again.skipped) == (2, 2)


def test_every_output_of_a_sweep_on_a_full_disk_is_a_clear_error_and_no_temporary(
    small_disk, tmp_path
):
    """Records, results.csv, sweep.png and fig5.png all go through the atomic writer."""
    from pinfollow.batch.experiment import plot_fig5, run_experiment
    from pinfollow.batch.sweep import plot_sweep
    from pinfollow.errors import OutputError

    grid = {"follower.alpha": [5, 10]}
    fixed = {"simulation.duration": 0.3}
    done = run_sweep(CONFIGS / "paper_1d.yaml", grid, fixed=fixed, progress=False)
    exp = run_experiment(CONFIGS / "experiment_3link.yaml", participants=1, progress=False,
                         overrides={"simulation.duration": 0.5})  # fmt: skip
    with open(small_disk / "filler", "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\0" * 4096)
        except OSError:
            pass
    with pytest.raises(OutputError, match=r"--out .*runs/\w+: .*No space left on device"):
        run_sweep(CONFIGS / "paper_1d.yaml", grid, fixed=fixed, out=small_disk / "s",
                  progress=False)  # fmt: skip
    with pytest.raises(OutputError, match=r"sweep\.png: cannot be written"):
        plot_sweep(done, small_disk / "sweep.png", "distance_error")
    with pytest.raises(OutputError, match=r"fig5\.png: cannot be written"):
        plot_fig5(exp, small_disk / "fig5.png")
    left = [p for p in small_disk.rglob("*") if p.is_file() and p.name != "filler"]
    assert left == []
