"""A real Dask cluster on 127.0.0.1 for the tests: a scheduler and two worker processes.

The processes run ``python -m distributed.cli.dask_scheduler`` / ``dask_worker`` with free
ports (the scheduler writes its address to a scheduler file), one thread each, in a
temporary folder of their own. Where the system allows it (root with mount namespaces:
``unshare``), the workers run in a private mount namespace in which the tests' own temporary
folder (the client's config, model, recording, plug-in and output folders) is hidden under
an empty tmpfs: they cannot read a single file of the client, so whatever a run needs must
travel with its task.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path

#: The scheduler's settings for the tests: a task whose worker dies is run again once,
#: then fails (KilledWorker); one task at a time per worker thread, so that only the
#: running task is counted against a worker that dies.
SCHEDULER_ENV = {
    "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1",
    "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0",
}


def can_hide_folders() -> bool:
    """Whether processes can be started in a mount namespace with a folder hidden."""
    if shutil.which("unshare") is None:
        return False
    probe = tempfile.mkdtemp(prefix="pinfollow-probe-")
    try:
        res = subprocess.run(
            ["unshare", "--mount", "--propagation", "private", "sh", "-c",
             'mount -t tmpfs none "$0"', probe],
            capture_output=True, timeout=30,
        )  # fmt: skip
        return res.returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        shutil.rmtree(probe, ignore_errors=True)


@dataclass
class Cluster:
    """A running scheduler and its workers (processes this test session started)."""

    address: str
    folder: Path
    hidden: Path | None
    processes: list[subprocess.Popen] = field(default_factory=list)

    def client_script(self, body: str, timeout: float = 120) -> subprocess.CompletedProcess:
        """Run a Python snippet with ``client`` connected to the scheduler, in a subprocess."""
        code = (
            "import os, sys, json\nfrom distributed import Client\n"
            f"client = Client({self.address!r}, timeout=60)\n" + textwrap.dedent(body)
        )
        return subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout
        )

    def kill_workers(self) -> None:
        """SIGKILL every worker and its nanny (their process groups); the scheduler stays."""
        for proc in self.processes[1:]:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=60)

    def stop(self) -> None:
        """End every process of the cluster (their process groups), then remove the folder."""
        for proc in reversed(self.processes):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + 20
        for proc in reversed(self.processes):
            try:
                proc.wait(timeout=max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=20)
        shutil.rmtree(self.folder, ignore_errors=True)


def start_cluster(hide: Path | None, workers: int = 2) -> Cluster:
    """Start a scheduler and ``workers`` single-thread workers (each with its nanny).

    Args:
        hide: A folder the workers must not see (hidden in their mount namespace), or
            ``None``.
    """
    folder = Path(tempfile.mkdtemp(prefix="pinfollow-cluster-"))
    env = {**os.environ, **SCHEDULER_ENV}
    scheduler_file = folder / "scheduler.json"
    cluster = Cluster("", folder, hide)
    log = (folder / "scheduler.log").open("w")
    cluster.processes.append(
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(scheduler_file),
            ],
            cwd=folder,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )  # fmt: skip
    )
    try:
        deadline = time.monotonic() + 120
        while not scheduler_file.is_file() or not scheduler_file.read_text().strip():
            if time.monotonic() > deadline or cluster.processes[0].poll() is not None:
                raise RuntimeError("the scheduler did not start: " + _log(folder / "scheduler.log"))
            time.sleep(0.2)
        cluster.address = json.loads(scheduler_file.read_text())["address"]
        for i in range(workers):
            cwd = folder / f"worker{i}"
            cwd.mkdir()
            cmd = [sys.executable, "-m", "distributed.cli.dask_worker", cluster.address,
                   "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard",
                   "--local-directory", str(cwd), "--name", f"w{i}"]  # fmt: skip
            if hide is not None:
                cmd = ["unshare", "--mount", "--propagation", "private", "sh", "-c",
                       'mount -t tmpfs none "$0" && exec "$@"', str(hide), *cmd]  # fmt: skip
            wlog = (cwd / "worker.log").open("w")
            cluster.processes.append(
                subprocess.Popen(
                    cmd,
                    cwd=cwd,
                    env=env,
                    stdout=wlog,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,
                )  # fmt: skip
            )
        res = cluster.client_script(f"client.wait_for_workers({workers}, timeout=120)", 240)
        if res.returncode != 0:
            logs = "".join(_log(p) for p in folder.glob("worker*/worker.log"))
            raise RuntimeError(f"the workers did not start: {res.stderr[-2000:]}\n{logs}")
    except BaseException:
        cluster.stop()
        raise
    return cluster


def _log(path: Path) -> str:
    try:
        return path.read_text()[-3000:]
    except OSError:
        return ""
