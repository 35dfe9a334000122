"""Sweeps and experiments on a real Dask cluster (``--scheduler``), against local runs.

One scheduler and two single-thread workers (with their nannies) run on 127.0.0.1 with free
ports, in a temporary folder that is not the client's; where the system allows it, the
client's whole temporary folder is hidden from the workers (cluster_helpers.py), so that
the model, the recording and the user's follower modules reach them only with the tasks.
Every command runs as a CLI subprocess; results are compared byte for byte with the same
command run locally with ``--jobs 2``.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from cluster_helpers import Cluster, can_hide_folders, start_cluster
from conftest import CONFIGS, REPO, URDF, finished_runs

import pinfollow as pf
from pinfollow.batch.experiment import run_experiment
from pinfollow.batch.sweep import run_sweep
from pinfollow.cli import main

pytest.importorskip("distributed")

STUDY = Path(__file__).resolve().parents[1] / "data" / "cluster_study"


@pytest.fixture(scope="module")
def cluster(tmp_path_factory) -> Cluster:
    hide = tmp_path_factory.getbasetemp() if can_hide_folders() else None
    started = start_cluster(hide)
    yield started
    started.stop()


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pinfollow", *args],
        capture_output=True, text=True, cwd=REPO, timeout=timeout,
    )  # fmt: skip


def study(folder: Path) -> Path:
    """The client's study: a recorded leader, the arm's URDF, a user's follower and its helper."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(URDF / "sagittal_arm.urdf", folder / "arm.urdf")
    shutil.copy(CONFIGS / "recording_example.csv", folder / "recording.csv")
    for name in ("coupled.py", "law.py"):
        shutil.copy(STUDY / name, folder / name)
    cfg = yaml.safe_load((CONFIGS / "recorded_3link.yaml").read_text())
    cfg["model"]["urdf"] = "arm.urdf"
    cfg["leader"]["recording"] = "recording.csv"
    cfg["follower"] = {"type": "coupled:Coupled", "coupling": 0.5}
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_workers_cannot_read_the_client_files(cluster, tmp_path):
    config = study(tmp_path / "study")
    res = cluster.client_script(
        f"print(json.dumps(sorted(set(client.run(os.path.exists, {str(config)!r}).values()))))"
    )
    assert res.returncode == 0, res.stderr
    if cluster.hidden is None:
        pytest.skip("no mount namespaces here: the workers share this machine's files")
    assert res.stdout.strip() == "[false]"


def test_a_sweep_on_the_cluster_is_the_local_sweep(cluster, tmp_path):
    config = study(tmp_path / "study")
    grid = ["--grid", "follower.coupling=0.25,0.5,1.0,2.0", "--no-progress"]
    remote = cli("sweep", str(config), *grid, "--scheduler", cluster.address,
                 "--out", str(tmp_path / "remote"))  # fmt: skip
    assert remote.returncode == 0, remote.stderr
    assert "4 run now, 0 already done, 0 failed) in" in remote.stdout
    assert f"on {cluster.address}" in remote.stdout
    local = run_sweep(config, {"follower.coupling": [0.25, 0.5, 1.0, 2.0]}, jobs=2,
                      out=tmp_path / "local", progress=False)  # fmt: skip
    assert local.ran == 4 and not local.failed
    # the same names (computed by the client: resume works as locally), the same metrics
    # to the last digit
    local_csv = (tmp_path / "local" / "results.csv").read_bytes()
    assert (tmp_path / "remote" / "results.csv").read_bytes() == local_csv
    assert len(rows(tmp_path / "remote" / "results.csv")) == 4
    # the client wrote every record
    assert len(list((tmp_path / "remote" / "runs").glob("*/metrics.json"))) == 4
    # an edit of the helper module the follower imports: every run is computed again, with
    # the new code (the workers had the old module loaded)
    law = tmp_path / "study" / "law.py"
    law.write_text(law.read_text().replace("coupling * shoulder", "-coupling * shoulder"))
    edited = cli("sweep", str(config), *grid, "--scheduler", cluster.address,
                 "--out", str(tmp_path / "remote"))  # fmt: skip
    assert "4 run now, 0 already done" in edited.stdout, edited.stdout + edited.stderr
    new = {r["follower.coupling"]: r for r in rows(tmp_path / "remote" / "results.csv")}
    for row in local.rows:
        mine = new[str(row["follower.coupling"])]
        assert mine["run"] != row["run"]
        assert float(mine["distance_error"]) != row["distance_error"]


def test_an_experiment_on_the_cluster_is_the_local_experiment(cluster, tmp_path):
    folder = tmp_path / "exp"
    folder.mkdir()
    shutil.copy(URDF / "sagittal_arm.urdf", folder / "arm.urdf")
    cfg = yaml.safe_load((CONFIGS / "experiment_3link.yaml").read_text())
    cfg["model"]["urdf"] = "arm.urdf"
    config = folder / "exp.yaml"
    config.write_text(yaml.safe_dump(cfg, sort_keys=False))
    remote = cli("experiment", str(config), "--participants", "1", "--no-progress",
                 "--set", "simulation.duration=4", "--scheduler", cluster.address,
                 "--out", str(tmp_path / "remote"))  # fmt: skip
    assert remote.returncode == 0, remote.stderr
    run_experiment(config, participants=1, jobs=2, out=tmp_path / "local", progress=False,
                   overrides={"simulation.duration": 4})  # fmt: skip
    for name in ("metrics.csv", "percent_of_hc.csv", "results.csv"):
        assert (tmp_path / "remote" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    assert len(rows(tmp_path / "remote" / "metrics.csv")) == 6  # 6 conditions × 1 person


def test_a_killed_worker_reruns_its_task_or_the_run_is_recorded_failed(cluster, tmp_path):
    """SIGKILL mid-run: once, the scheduler runs the task again on a live worker; a task that
    kills every worker it runs on fails with KilledWorker after the allowed failures (1
    here), recorded in results.csv with the reason, and the other runs complete."""
    config = study(tmp_path / "study")
    log = cluster.folder / "kills.log"
    res = cli("sweep", str(config), "--grid", "follower.die=never,once,always",
              "--set", f"follower.log={log}", "--scheduler", cluster.address,
              "--out", str(tmp_path / "out"), "--no-progress")  # fmt: skip
    assert res.returncode == 1, res.stdout + res.stderr  # a failed run
    by_die = {r["follower.die"]: r for r in rows(tmp_path / "out" / "results.csv")}
    assert by_die["never"]["status"] == by_die["once"]["status"] == "done"
    assert by_die["always"]["status"] == "error"
    assert "KilledWorker" in by_die["always"]["error"]
    for key, value in by_die["never"].items():  # the rerun is the same run
        if key not in ("run", "follower.die"):
            assert by_die["once"][key] == value, key
    kills = [line.split()[0] for line in log.read_text().splitlines()]
    assert sorted(kills) == ["always", "always", "once"]  # 1 kill, 1 + allowed failures
    assert "failed" in res.stderr and "KilledWorker" in res.stderr


def test_ctrl_c_cancels_the_cluster_s_pending_tasks(cluster, tmp_path):
    config = study(tmp_path / "study")
    out = tmp_path / "out"
    values = ",".join(str(0.1 * i) for i in range(1, 13))
    proc = subprocess.Popen(
        [sys.executable, "-m", "pinfollow", "sweep", str(config), "--grid",
         f"follower.coupling={values}", "--set", "simulation.duration=600",
         "--scheduler", cluster.address, "--out", str(out), "--no-progress"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not finished_runs(out) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal: the whole process group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    done = rows(out / "results.csv")
    assert 1 <= len(done) < 12 and "interrupted:" in err
    assert len(finished_runs(out)) == len(done)
    # the scheduler forgets the client's tasks: none is left to run
    res = cluster.client_script(
        """
        import time
        for _ in range(300):
            n = client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks))
            if n == 0:
                break
            time.sleep(0.1)
        print(n)
        """
    )
    assert res.stdout.strip() == "0", res.stderr


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_exit_2_without_a_hang(tmp_path, capsys):
    config = CONFIGS / "paper_1d.yaml"
    base = ["sweep", str(config), "--grid", "follower.alpha=5", "--out", str(tmp_path / "o")]
    # nothing listens there
    port = free_port()
    assert main([*base, "--scheduler", f"tcp://127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err
    assert f"tcp://127.0.0.1:{port}: no scheduler reachable there" in err
    # not an address at all
    assert main([*base, "--scheduler", "nowhere"]) == 2
    assert "not a scheduler address" in capsys.readouterr().err
    # something listens but never answers as a scheduler: the timeout ends the wait (in
    # another process, where Dask's client may leave its threads)
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        res = cli(*base, "--scheduler", address, "--cluster-timeout", "1", timeout=120)
    assert res.returncode == 2, res.stderr
    assert f"--scheduler {address}: cannot connect (no answer" in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "o").exists()  # nothing was written


def _serve_once(listener: socket.socket, answer: bytes, *, wait_for_request: bool) -> None:
    """Accept connections and answer each with ``answer`` (after the client's first bytes)."""
    while True:
        try:
            conn, _ = listener.accept()
        except OSError:
            return
        with conn:
            if wait_for_request:
                conn.settimeout(5)
                with contextlib.suppress(OSError):
                    conn.recv(65536)
            with contextlib.suppress(OSError):
                conn.sendall(answer)


@pytest.mark.parametrize(
    ("answer", "wait_for_request", "says"),
    [
        (b"HTTP/1.1 400 Bad Request\r\n\r\n", False, "its first bytes are no Dask message"),
        (b"\xff" * 8 + b"junk", False, "its first bytes are no Dask message"),
        ((2**31).to_bytes(8, "little"), False, "its first bytes are no Dask message"),  # 2 GB
        (b"HTTP/1.1 400 Bad Request\r\n\r\n", True, "sends nothing"),  # an HTTP server
    ],
    ids=["garbage first", "a length of 2^64-1", "a length of 2 GB", "an HTTP server"],
)
def test_a_server_that_is_not_dask_is_named_not_an_exabyte_allocation(
    answer, wait_for_request, says
):
    """Dask's client takes the first 8 bytes it reads as a length and allocates it: from an
    HTTP server that was "Unable to allocate 3.01 EiB". The first bytes are read first."""
    import threading

    from pinfollow.batch.cluster import check_reachable

    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(8)
        address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
        server = threading.Thread(
            target=_serve_once,
            args=(listener, answer),
            kwargs={"wait_for_request": wait_for_request},
        )
        server.start()
        try:
            with pytest.raises(pf.ClusterError) as info:
                check_reachable(address, timeout=1.0)
        finally:
            listener.shutdown(socket.SHUT_RDWR)
            listener.close()
            server.join(10)
    message = str(info.value)
    assert message.startswith(f"--scheduler {address}: cannot connect (") and says in message
    assert "allocate" not in message and "EiB" not in message


def test_a_real_scheduler_passes_the_first_bytes_check(cluster):
    from pinfollow.batch.cluster import check_reachable

    check_reachable(cluster.address, timeout=30.0)  # no error


def test_without_dask_the_scheduler_option_is_exit_2(tmp_path, monkeypatch, capsys):
    for name in [m for m in sys.modules if m.split(".")[0] == "distributed"] + ["distributed"]:
        monkeypatch.setitem(sys.modules, name, None)  # as if it were not installed
    monkeypatch.delitem(sys.modules, "pinfollow.batch.cluster", raising=False)
    args = ["experiment", str(CONFIGS / "experiment_3link.yaml"), "--scheduler",
            "tcp://127.0.0.1:1", "--out", str(tmp_path / "o")]  # fmt: skip
    assert main(args) == 2
    assert "pip install 'pinfollow[cluster]'" in capsys.readouterr().err


@pytest.mark.slow
def test_a_fit_on_the_cluster_is_the_local_fit(cluster, tmp_path):
    """``pinfollow fit --scheduler``: the same person, the same follower, the same report
    (slow: about 20 s; the fit's batches go through the same executor and tasks)."""
    pytest.importorskip("scipy")
    from test_fit import TARGETS, _participant_flags

    folder = tmp_path / "person"
    folder.mkdir()
    shutil.copy(URDF / "sagittal_arm.urdf", folder / "arm.urdf")
    cfg = yaml.safe_load((CONFIGS / "experiment_3link.yaml").read_text())
    cfg["model"]["urdf"] = "arm.urdf"
    cfg["task"].update(targets=TARGETS, target_duration=3.0)
    cfg["fit"] = {"bounds": {"leader.participant.delay": [0.1, 0.32]}}
    config = folder / "config.yaml"
    config.write_text(yaml.safe_dump(cfg, sort_keys=False))
    for name, ftype in (("hc", "centralized"), ("pc", "intent-filter")):
        args = ["run", str(config), "--out", str(folder / name), "--no-plot",
                "--set", f"follower.type={ftype}", *_participant_flags()]  # fmt: skip
        assert main(args) == 0
    small = ["--held-out", "3", "--generations", "1", "--population", "4", "--restarts", "0",
             "--tune-seeds", "1", "--test-seeds", "1", "--no-progress"]  # fmt: skip
    fit = ["fit", str(config), str(folder / "hc"), str(folder / "pc"), *small]
    remote = cli(*fit, "--scheduler", cluster.address, "--out", str(tmp_path / "remote"))
    assert remote.returncode == 0, remote.stderr
    assert f"on {cluster.address}" in remote.stdout
    assert main([*fit, "--jobs", "2", "--out", str(tmp_path / "local")]) == 0
    reports = [
        json.loads((tmp_path / side / "report.json").read_text()) for side in ("local", "remote")
    ]
    for report in reports:
        report.pop("seconds", None)
    assert reports[0] == reports[1]
    personal = [(tmp_path / side / "personal.yaml").read_bytes() for side in ("local", "remote")]
    assert personal[0] == personal[1]


def test_when_every_worker_is_gone_the_runs_fail_after_the_timeout(cluster, tmp_path):
    """The last test of the module: it kills the cluster's workers (and their nannies).

    With no worker left, the pending runs fail after ``--cluster-timeout`` with the reason
    in results.csv instead of waiting for ever; the finished ones are kept."""
    config = study(tmp_path / "study")
    out = tmp_path / "out"
    values = ",".join(str(0.1 * i) for i in range(1, 9))
    proc = subprocess.Popen(
        [sys.executable, "-m", "pinfollow", "sweep", str(config), "--grid",
         f"follower.coupling={values}", "--set", "simulation.duration=600",
         "--scheduler", cluster.address, "--cluster-timeout", "2", "--out", str(out),
         "--no-progress"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not finished_runs(out) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    cluster.kill_workers()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    results = rows(out / "results.csv")
    assert len(results) == 8
    failed = [r for r in results if r["status"] == "error"]
    assert failed and all("no worker was connected to the scheduler" in r["error"] for r in failed)
    assert len(results) - len(failed) == len(list((out / "runs").glob("*/metrics.json")))
