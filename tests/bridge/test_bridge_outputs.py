"""serve's and device's run folders obey the rule of every run folder (docs/outputs.md).

Real serve processes on 127.0.0.1, real files, real SIGKILLs, a real FIFO and read-only
folders: the folder is written in a staging folder and renamed in place whole, a killed
session leaves the previous run as it was, files not of a run are never replaced, a
folder that cannot be written is exit 2 before anything starts, and every JSON file is
strict.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIGS, REPO

from pinfollow.bridge import protocol as p
from pinfollow.bridge.config import layout_of, load_bridge_scenario
from pinfollow.files.runfolder import incomplete_reason

EXPERIMENT = CONFIGS / "experiment_3link.yaml"
SHORT = ["--set", "task.targets=[[0.33, 0.7]]", "--set", "task.target_duration=2.5"]
Q = np.array([0.0, -2.7, 0.5235987755982988])
NS = 10_000_000  # 100 Hz


def pinfollow(*args: str, **kw) -> list[str]:  # noqa: ANN003
    return [sys.executable, "-m", "pinfollow", *args]


def strict_load(path: Path):  # noqa: ANN201
    def refuse(token: str) -> None:
        raise ValueError(f"{path}: {token} is not JSON")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def start_serve(out: Path, *extra: str) -> tuple[subprocess.Popen, tuple[str, int]]:
    cmd = pinfollow("serve", str(EXPERIMENT), *SHORT, "--bind", "127.0.0.1:0", "--out", str(out))
    proc = subprocess.Popen(
        [*cmd, *extra], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    line = proc.stdout.readline()
    assert line.startswith("serve: listening on"), line + proc.stderr.read()
    host, port = line.split()[4].rsplit(":", 1)
    return proc, (host, int(port))


class FakeDevice:
    """A device written from the protocol: HELLO, then measurements with chosen stamps."""

    def __init__(self, addr: tuple[str, int]):
        self.addr = addr
        self.lay = layout_of(load_bridge_scenario(EXPERIMENT, SHORT[1::2]))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(5.0)

    def ask(self, data: bytes):  # noqa: ANN201
        self.sock.sendto(data, self.addr)
        return p.decode(self.sock.recv(4096), self.lay)

    def hello(self, session: int = 5) -> None:
        assert isinstance(self.ask(p.encode_hello(session, 0, self.lay, 100.0, False)), p.Welcome)

    def measure(self, seq: int, stamp_ns: int, session: int = 5):  # noqa: ANN201
        return self.ask(p.encode_measurement(session, seq, stamp_ns, Q))


def stop(proc: subprocess.Popen) -> tuple[int, str]:
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


def make_old_run(out: Path) -> dict[str, bytes]:
    """A complete run of ``pinfollow run`` (with its plot) in ``out``."""
    subprocess.run(
        pinfollow("run", "paper_3link", "--out", str(out), "--set", "simulation.duration=0.2"),
        cwd=REPO, check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    assert (out / "trajectory.png").is_file()
    return {p.name: p.read_bytes() for p in out.iterdir()}


def test_serve_over_a_run_folder_replaces_it_whole(tmp_path):
    """Before: the old trajectory.png stayed beside the new session's files."""
    out = tmp_path / "session"
    make_old_run(out)
    serve, addr = start_serve(out)
    dev = FakeDevice(addr)
    dev.hello()
    for k in range(5):
        assert isinstance(dev.measure(k, k * NS), p.Command)
    code, err = stop(serve)
    assert code == 0, err
    assert sorted(f.name for f in out.iterdir()) == [
        "config.yaml", "metrics.json", "timing.json", "trajectory.csv"
    ]  # fmt: skip
    assert incomplete_reason(out) is None
    strict_load(out / "metrics.json")
    assert strict_load(out / "timing.json")["sessions"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["session"]  # no staging folder left


@pytest.mark.parametrize("command", ["serve", "device"])
def test_a_folder_with_a_stranger_s_file_is_refused_before_anything_starts(tmp_path, command):
    out = tmp_path / "session"
    make_old_run(out)
    (out / "notes.txt").write_text("mine")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    args = ["--bind", "127.0.0.1:0"] if command == "serve" else ["--connect", "127.0.0.1:9"]
    done = subprocess.run(
        pinfollow(command, str(EXPERIMENT), *args, "--out", str(out), "--duration", "1"),
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert f"--out {out}: holds notes.txt, which no run writes" in done.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_sigkill_mid_session_leaves_the_old_run_and_view_says_so(tmp_path):
    """Before: the folder held the old run and trajectory.csv.partial; view exported it silently."""
    out = tmp_path / "session"
    before = make_old_run(out)
    serve, addr = start_serve(out)
    dev = FakeDevice(addr)
    dev.hello()
    for k in range(300):  # more than one chunk of the log reaches the disk
        dev.measure(k, k * NS)
    serve.send_signal(signal.SIGKILL)
    serve.communicate(timeout=30)
    # the folder is the old run, byte for byte; the session is in its staging folder
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    (staging,) = [d for d in tmp_path.iterdir() if d.name.startswith(".session.staging-")]
    assert "being written by process" in incomplete_reason(staging)
    assert (staging / "trajectory.csv.partial").stat().st_size > 0
    # view of the folder shows the complete old run and says a newer one was killed
    pytest.importorskip("meshcat")
    done = subprocess.run(
        pinfollow("view", str(out), "--html", str(tmp_path / "old.html")),
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"note: {staging} holds a newer run into {out}" in done.stderr
    assert "killed before it was complete" in done.stderr
    done = subprocess.run(
        pinfollow("view", str(staging), "--html", str(tmp_path / "new.html")),
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2 and "not a complete run (being written by process" in done.stderr
    # the next session into the folder removes what the killed one left
    serve, _ = start_serve(out, "--duration", "0.5")
    _, err = serve.communicate(timeout=60)
    assert serve.returncode == 0, err
    assert not staging.exists()


def test_a_session_without_a_device_is_strict_json_and_view_says_why_it_cannot(tmp_path):
    """Before: ``"rate_hz": NaN`` in timing.json; view: IndexError."""
    out = tmp_path / "session"
    serve, _ = start_serve(out, "--duration", "0.5")
    _, err = serve.communicate(timeout=60)
    assert serve.returncode == 0, err
    timing = strict_load(out / "timing.json")
    assert timing["rate_hz"] is None
    strict_load(out / "metrics.json")
    pytest.importorskip("meshcat", reason="pinfollow view needs the viz extra (meshcat)")
    done = subprocess.run(
        pinfollow("view", str(out), "--html", str(tmp_path / "x.html")),
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "holds no rows" in done.stderr and "Traceback" not in done.stderr


def test_the_log_s_time_never_goes_back_when_the_device_s_clock_does(tmp_path):
    """Before: a measurement stamped 10 s before the first was logged at t = -10."""
    out = tmp_path / "session"
    serve, addr = start_serve(out, "--watchdog", "60")
    dev = FakeDevice(addr)
    dev.hello()
    stamps = [10_000 * NS + k * NS for k in range(5)] + [k * NS for k in range(5)]
    for seq, stamp in enumerate(stamps):
        dev.measure(seq, stamp)
    code, err = stop(serve)
    assert code == 0, err
    lines = (out / "trajectory.csv").read_text().splitlines()
    t = np.array([float(line.split(",")[0]) for line in lines[1:]])
    assert t.size >= 8 and np.all(np.diff(t) > 0) and t.min() >= 0.0, t


@pytest.mark.parametrize("where", ["fifo", "read_only", "proc_self", "under_a_file"])
def test_serve_out_that_cannot_be_a_folder_is_exit_2_before_it_listens(tmp_path, where):
    if where == "fifo":
        out = tmp_path / "pipe"
        os.mkfifo(out)
    elif where == "read_only":
        if os.geteuid() == 0:
            pytest.skip("root writes into a read-only folder (the tmpfs case is in tests/files)")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        out = ro / "session"
    elif where == "proc_self":
        out = Path("/proc/self")
    else:
        (tmp_path / "afile").write_text("x")
        out = tmp_path / "afile" / "session"
    done = subprocess.run(
        pinfollow("serve", str(EXPERIMENT), "--bind", "127.0.0.1:0", "--out", str(out),
                  "--duration", "0.5"),
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert f"error: --out {out}:" in done.stderr and "Traceback" not in done.stderr
    assert "listening" not in done.stdout


def test_serve_out_on_a_read_only_disk_is_exit_2(read_only_disk):
    for out in (read_only_disk / "new", read_only_disk / "old", read_only_disk / "old" / "deep"):
        done = subprocess.run(
            pinfollow("serve", str(EXPERIMENT), "--bind", "127.0.0.1:0", "--out", str(out),
                      "--duration", "0.5"),
            cwd=REPO, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert done.returncode == 2, done.stderr
        assert "cannot be written" in done.stderr and "Traceback" not in done.stderr
