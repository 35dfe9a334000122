"""The live viewer server: loopback only, free ports, no process left behind."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

import pytest

pytest.importorskip("meshcat")

import pinfollow as pf  # noqa: E402
from pinfollow.viz import ViewerError  # noqa: E402
from pinfollow.viz._window import ServerWindow  # noqa: E402
from pinfollow.viz.live import live_viewer  # noqa: E402
from pinfollow.viz.server import ViewerServer  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "paper_3link.yaml"


def server_processes() -> list[int]:
    """Pids of viewer server processes started by this test process."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"pinfollow.viz._serve" in cmd:
            pids.append(int(entry.name))
    return pids


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split(") ")[-1][0] != "Z"


def wait_gone(pid: int, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not alive(pid):
            return True
        time.sleep(0.05)
    return False


def other_local_address() -> str | None:
    """An address of this machine that is not loopback, or None."""
    candidates = []
    try:
        out = subprocess.run(["hostname", "-I"], capture_output=True, text=True, timeout=5).stdout
        candidates += out.split()
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))  # no packet is sent for UDP connect
            candidates.append(s.getsockname()[0])
    except OSError:
        pass
    for addr in candidates:
        if ":" not in addr and not addr.startswith("127."):
            return addr
    return None


def connects(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=1.0):
            return True
    except OSError:
        return False


@pytest.fixture(scope="module")
def scenario():
    return pf.load_config(CONFIG, overrides={"simulation.duration": 0.5})


def test_live_run_is_served_on_loopback_only_and_stopped(scenario):
    before = set(server_processes())
    server = ViewerServer().start()
    try:
        pid = server.pid
        assert alive(pid)
        web = urlparse(server.web_url)
        zmq_port = int(server.zmq_url.rsplit(":", 1)[1])
        assert web.hostname == "127.0.0.1"
        # Output goes to a log file, never to a pipe nobody reads.
        assert os.readlink(f"/proc/{pid}/fd/1") == str(server.log_path)
        with live_viewer(scenario, speed=4.0, server=server) as on_step:
            traj = pf.simulate(scenario, on_step=on_step)
        assert on_step.steps == len(traj) and on_step.frames >= 2
        with urllib.request.urlopen(server.web_url, timeout=5) as resp:
            assert resp.status == 200
            assert b"main.min.js" in resp.read()
        # The scene is really on the server: its static page carries our nodes.
        page = server.visualizer().static_html()
        assert "MeshCat.Viewer" in page and len(page) > 100_000
        other = other_local_address()
        if other is None:
            pytest.skip("this machine has no non-loopback address to test against")
        assert not connects(other, web.port), f"web server answers on {other}"
        assert not connects(other, zmq_port), f"zmq socket answers on {other}"
        assert connects("127.0.0.1", web.port)
    finally:
        server.close()
    assert not alive(pid)
    assert set(server_processes()) <= before
    assert server.log_path is not None and not server.log_path.exists()


def test_context_manager_stops_server_on_exception():
    with pytest.raises(RuntimeError, match="boom"), ViewerServer() as server:
        pid = server.pid
        raise RuntimeError("boom")
    assert wait_gone(pid)


def test_commands_to_a_dead_server_time_out():
    with ViewerServer() as server:
        window = ServerWindow(server.zmq_url, server.web_url, timeout_ms=300)
        os.kill(server.pid, signal.SIGKILL)
        assert wait_gone(server.pid)
        import meshcat
        import meshcat.geometry as mg

        vis = meshcat.Visualizer(window=window)
        start = time.monotonic()
        with pytest.raises(ViewerError, match="did not answer"):
            vis["box"].set_object(mg.Box([0.1, 0.1, 0.1]))
        assert time.monotonic() - start < 5.0
        with pytest.raises(ViewerError):
            vis.wait()


CHILD = textwrap.dedent(
    """
    import sys, time
    from pinfollow.viz.server import ViewerServer
    with ViewerServer() as server:
        print(server.pid, server.log_path.parent, flush=True)
        time.sleep(60)
    """
)


def start_owner() -> tuple[subprocess.Popen, int, Path]:
    """A process owning a viewer server: (the owner, the server's pid, its temporary folder)."""
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p),
    )
    owner = subprocess.Popen(
        [sys.executable, "-c", CHILD], stdout=subprocess.PIPE, env=env, text=True,
        start_new_session=True,
    )  # fmt: skip
    pid, folder = owner.stdout.readline().split()
    return owner, int(pid), Path(folder)


def wait_removed(path: Path, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not path.exists():
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_no_orphan_when_the_owner_is_stopped(sig):
    owner, pid, folder = start_owner()
    try:
        assert alive(pid) and (folder / "server.log").is_file()
        owner.send_signal(sig)
        owner.wait(timeout=30)  # generous: a loaded machine can be slow to reap
        assert wait_gone(pid, timeout=5.0), f"server {pid} outlived its owner ({sig.name})"
        # the owner removes its folder; killed outright, the server does it as it exits
        assert wait_removed(folder), f"{folder} outlived its owner ({sig.name})"
    finally:
        if owner.poll() is None:
            owner.kill()
            owner.wait()


def test_folders_of_an_owner_and_server_both_killed_are_swept_at_the_next_start():
    owner, pid, folder = start_owner()
    try:
        os.killpg(owner.pid, signal.SIGKILL)  # owner and server at once: nobody cleans up
        owner.wait(timeout=30)
        assert wait_gone(pid, timeout=10.0)
        assert folder.is_dir()
        with ViewerServer() as server:
            assert not folder.exists()
            assert server.log_path.parent.name.startswith(f"pinfollow-viewer-{os.getpid()}-")
            live = server.log_path.parent
            from pinfollow.viz.server import sweep_stale_folders

            assert live not in sweep_stale_folders()  # a live owner's folder stays
            assert live.is_dir()
    finally:
        if owner.poll() is None:
            owner.kill()
            owner.wait()


@pytest.fixture(scope="module")
def short_run(make_run_dir) -> Path:
    return make_run_dir(CONFIG, 0.1)


@pytest.mark.parametrize("speed", ["nan", "0", "-1", "inf", "fast"])
def test_speed_is_refused_before_anything_starts(speed, short_run, capsys):
    from pinfollow.cli import main

    before = set(server_processes())
    folders = set(Path(tempfile.gettempdir()).glob("pinfollow-viewer-*"))
    for args in (["view", str(short_run)], ["run", str(CONFIG), "--view"]):
        with pytest.raises(SystemExit) as info:
            main([*args, "--speed", speed])
        assert info.value.code == 2
        assert "argument --speed: expected a positive" in capsys.readouterr().err
    assert set(server_processes()) <= before
    assert set(Path(tempfile.gettempdir()).glob("pinfollow-viewer-*")) <= folders
