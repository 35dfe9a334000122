"""Shared pieces of the study's tests: a short experiment config, ports, processes."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
EXPERIMENT = REPO / "configs" / "experiment_3link.yaml"
#: The paper's four marker clusters on the 3-link arm (frames of urdf/sagittal_arm.urdf).
ARM_MARKERS = {
    "set": {
        "HIP": {"frame": "trunk", "at": [0.05, -0.10, 0.08]},
        "SHOULDER": {"frame": "trunk", "at": [0.0, -0.12, 0.60]},
        "ELBOW": {"frame": "upper_arm", "at": [0.0, -0.06, 0.30]},
        "WRIST": {"frame": "forearm", "at": [0.0, -0.04, 0.25]},
    },
    # a Y-up capture volume standing in the model's Z-up world
    "world": {"xyz": [-2.0, 0.5, 0.0], "rpy": [1.5707963267948966, 0.0, 0.0]},
}
#: What would tell the participant the condition (or the follower of a validation target).
REVEALING = re.compile(r"\b(HC|FE|SS|PC|PC-S|PC-N|validation|personal|default|training)\b")


def short_config(tmp_path: Path, targets: int = 2, hold: float = 1.0, **top: object) -> Path:
    """The experiment's config with ``targets`` of its targets held ``hold`` s each."""
    cfg = yaml.safe_load(EXPERIMENT.read_text())
    cfg["model"]["urdf"] = str((EXPERIMENT.parent / cfg["model"]["urdf"]).resolve())
    cfg["task"]["targets"] = cfg["task"]["targets"][:targets]
    cfg["task"]["target_duration"] = hold
    cfg.update(top)
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def free_port() -> int:
    """A TCP port nothing listens on now (on 127.0.0.1)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def study_command(config: Path, out: Path, participant: str, *args: str) -> list[str]:
    """``pinfollow study`` as a child process's command line."""
    return [
        sys.executable, "-m", "pinfollow", "study", str(config), "--participant", participant,
        "--out", str(out), *args,
    ]  # fmt: skip


def run_study(config: Path, out: Path, participant: str, *args: str, timeout: float = 120):
    """Run ``pinfollow study`` to its end; returns the process's result."""
    return subprocess.run(
        study_command(config, out, participant, *args),
        capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL,
    )  # fmt: skip


def read_session(out: Path, participant: str) -> dict:
    """The session's session.json."""
    return json.loads((out / participant / "session.json").read_text())


def wait_for(predicate, timeout: float, what: str, every: float = 0.05):  # noqa: ANN001
    """Poll ``predicate()`` until it is true (returns its value) or fail after ``timeout`` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def launch_mocap_outlet(config: Path, name: str, rate: float, *args: str) -> subprocess.Popen:
    """``mocap_outlet.py`` (a real LSL ``Mocap`` outlet, 120 s long), starting."""
    return subprocess.Popen(
        [sys.executable, str(HERE / "mocap_outlet.py"), str(config), name, "120", str(rate), *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def outlet_ready(proc: subprocess.Popen) -> subprocess.Popen:
    """Wait until the outlet of :func:`launch_mocap_outlet` exists."""
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "ready", proc.stderr.read() if proc.stderr else ""
    return proc


def start_mocap_outlet(config: Path, name: str, rate: float, *args: str) -> subprocess.Popen:
    """``mocap_outlet.py`` (a real LSL ``Mocap`` outlet, 120 s long) once its outlet exists."""
    return outlet_ready(launch_mocap_outlet(config, name, rate, *args))


def stop(proc: subprocess.Popen) -> None:
    """End a child process this test started."""
    proc.terminate()
    proc.wait(timeout=10)


def page_up(port: int) -> bool:
    """Whether the study's page server on 127.0.0.1:``port`` answers ``GET /`` with 200."""
    import http.client

    try:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
        conn.request("GET", "/")
        return conn.getresponse().status == 200
    except OSError:
        return False


def post_command(port: int, action: str) -> int:
    """POST an operator's action (start, pause, ...) to ``/command``; the HTTP status."""
    import http.client

    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("POST", "/command", json.dumps({"action": action}),
                 {"Content-Type": "application/json"})  # fmt: skip
    return conn.getresponse().status
