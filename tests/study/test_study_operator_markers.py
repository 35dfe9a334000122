"""Marker quality on the operator's page, in real headless Chromium.

Exact synthetic markers of the 3-link arm's reaching, with WRIST hidden for a while (the
elbow is then undetermined: the IK holds the pose) and then HIP (every joint still
determined: flagged only), reach a session as a replayed C3D trial (fast) and over a real
LSL outlet on this machine (``mocap_outlet.py``, slow). The operator's page is read through
the DevTools protocol: each change of its "markers" line is logged in the page with its
time, and the log is checked against when the markers were hidden.
"""

from __future__ import annotations

import os
import re
import subprocess

import numpy as np
import pytest
from study_helpers import (
    ARM_MARKERS,
    free_port,
    launch_mocap_outlet,
    outlet_ready,
    page_up,
    post_command,
    read_session,
    short_config,
    stop,
    study_command,
    wait_for,
)

import pinfollow as pf
from pinfollow.mocap import MarkerSet
from pinfollow.mocap.synthetic import reaching, record
from pinfollow.sim.trajectory import Trajectory
from pinfollow.viz.snapshot import find_chromium

pytest.importorskip("ezc3d")
pytest.importorskip("tornado")
pytestmark = pytest.mark.skipif(find_chromium() is None, reason="Chromium is not installed")

from cdp import Browser  # noqa: E402

from pinfollow.mocap.writers import write_c3d  # noqa: E402

RATE = 100.0
#: The markers' residual on the operator's page is below this [mm]. The markers are exact,
#: carried as float32 (on LSL, in C3D): 2–4 m from the capture volume's origin a coordinate
#: is off by at most half a float32 step, 2^-23 m = 1.2e-4 mm, and the IK stops on steps
#: below 1e-8 rad, so the exact pose leaves an RMS residual of about 1e-4 mm. 0.01 mm is
#: 50 times that and 100 times below a real system's marker error (about 1 mm): a pose
#: off the markers, or a residual not in millimetres, exceeds it.
RESIDUAL_MAX_MM = 0.01

LOG = """
window.__log = [];
const __cell = document.getElementById('markers');
const __note = () => window.__log.push({t: performance.now(), text: __cell.textContent,
  held: __cell.dataset.held, residual: __cell.dataset.residualMm, warn: __cell.className});
new MutationObserver(__note).observe(__cell, {childList: true, characterData: true,
                                               subtree: true, attributes: true});
__note();
true
"""


def test_the_operator_sees_the_markers_of_a_replayed_trial(tmp_path):
    # a C3D trial: WRIST hidden 0.4-1.0 s, HIP 1.3-1.7 s, replayed in the block of 2 s
    config = short_config(tmp_path, targets=2, hold=1.0, markers=ARM_MARKERS)
    operator = Browser("about:blank")  # starts while the session does
    proc = None
    try:
        sc = pf.load_config(config)
        t = np.arange(0.0, 3.0, 1.0 / RATE)
        trial = record(
            sc.robot.model, MarkerSet.from_config(sc.config), t,
            reaching(sc.robot.model, sc.q0, t), noise=0.0,
            occluded={"WRIST": (0.4, 1.0), "HIP": (1.3, 1.7)},
        )  # fmt: skip
        path = tmp_path / "reach.c3d"
        write_c3d(path, trial)
        port = free_port()
        proc = subprocess.Popen(
            study_command(config, tmp_path / "study", "P01", "--input", str(path),
                          "--conditions", "PC", "--training", "0", "--no-personalise",
                          "--no-lsl", "--rest", "0", "--display", f"127.0.0.1:{port}"),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        _open_operator(operator, proc, port)
        wait_for(lambda: _text(operator, "participant") == "P01", 30, "the operator's status")
        assert _text(operator, "markers") == "–"  # no marker seen before the block
        operator.evaluate(LOG)
        assert post_command(port, "start") == 200
        log = wait_for(lambda: _cycle(operator), 20, "WRIST and HIP hidden and seen again")
        _, err = proc.communicate(timeout=30)
    finally:
        operator.close()
        if proc is not None and proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    _check(log, {"WRIST": 0.6, "HIP": 0.4})
    # what the page showed is what the session recorded: rows at 50 Hz flagged while a
    # marker was hidden (1.0 s), held while WRIST was (0.6 s)
    block = read_session(tmp_path / "study", "P01")["blocks"][0]
    assert 40 <= block["occluded_rows"] <= 55, block["occluded_rows"]
    assert 24 <= block["pose_held_rows"] <= 33, block["pose_held_rows"]
    # and the replay kept time with the block: row k's hip and shoulder (the person's; the
    # elbow follows in PC) are the trial's at t_k, a frame or two behind
    traj = Trajectory.read_csv(tmp_path / "study" / "P01" / "PC" / "trajectory.csv")
    motion = reaching(sc.robot.model, sc.q0, t)
    lag = [np.min(np.abs(motion[(t <= tk + 1e-9) & (t >= tk - 0.06)][:, :2] - qk[:2]).max(axis=1))
           for tk, qk in zip(traj.t, traj.q, strict=True)]  # fmt: skip
    assert np.max(lag) < 1e-4, np.max(lag)


@pytest.mark.slow
def test_the_operator_sees_the_markers_of_a_live_stream(tmp_path):
    # a live LSL Mocap stream; in every 3 s: WRIST hidden 0.6-1.4 s, HIP 2.0-2.5 s
    pytest.importorskip("pylsl")
    config = short_config(tmp_path, targets=2, hold=1.0, markers=ARM_MARKERS)
    name = f"study-operator-mocap-{os.getpid()}"
    outlet = launch_mocap_outlet(
        config, name, RATE, "--period", "3", "--occlude", "WRIST:0.6:1.4",
        "--occlude", "HIP:2.0:2.5",
    )  # fmt: skip
    proc = operator = None
    try:
        operator = Browser("about:blank")  # starts while the outlet does
        outlet_ready(outlet)
        port = free_port()
        proc = subprocess.Popen(
            study_command(config, tmp_path / "study", "P01", "--input", "lsl", "--lsl-input",
                          name, "--conditions", "PC", "--training", "0", "--no-personalise",
                          "--no-lsl", "--display", f"127.0.0.1:{port}"),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        _open_operator(operator, proc, port)
        # the session waits for its start; the operator watches the markers meanwhile
        wait_for(lambda: "residual" in _text(operator, "markers"), 30, "the markers' quality")
        operator.evaluate(LOG)
        log = wait_for(lambda: _cycle(operator), 10, "WRIST and HIP hidden and seen again")
        assert post_command(port, "abort") == 200
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 1, err  # aborted before the first block
    finally:
        if operator is not None:
            operator.close()
        if proc is not None and proc.poll() is None:
            proc.kill()
        stop(outlet)
    _check(log, {"WRIST": 0.8, "HIP": 0.5})


def _check(log, hidden):
    """The page's log against the markers hidden (name → how long [s])."""
    first = next(i for i, e in enumerate(log) if e["text"] != "–")  # "–": no sample yet
    assert all(e["text"] != "–" for e in log[first:])
    log = log[first:]
    # the hidden marker by name, in red, while it is hidden; WRIST moves the elbow alone:
    # the pose is held; HIP is one of three trunk-borne markers: flagged, not held
    wrist = [e for spell in _spells(log, "WRIST") for e in spell]
    hip = [e for spell in _spells(log, "HIP") for e in spell]
    assert wrist and all(e["text"].startswith("occluded: WRIST (pose held") for e in wrist)
    assert all(e["held"] == "1" and e["warn"] == "warn" for e in wrist)
    assert hip and all(e["text"].startswith("occluded: HIP;") for e in hip)
    assert all(e["held"] == "0" and e["warn"] == "warn" for e in hip)
    # and gone after: the page's last word is "all visible", unflagged
    assert log[-1]["text"].startswith("all visible;"), log[-1]
    assert log[-1]["warn"] == "" and log[-1]["held"] == "0"
    # each whole hidden spell lasted about as long as the marker was hidden
    for marker, want in hidden.items():
        for spell in _whole(log, marker):
            span = (spell[-1]["t"] - spell[0]["t"]) / 1000.0
            assert want - 0.35 <= span <= want + 0.2, (marker, span)
    # the IK residual: a number, in millimetres, near zero for exact markers
    for e in log:
        shown = re.search(r"IK residual (\S+) mm$", e["text"])
        assert shown is not None, e["text"]
        value = float(e["residual"])
        assert 0.0 <= value < RESIDUAL_MAX_MM, e
        assert shown.group(1) == f"{value:.2f}"


def _open_operator(page, proc, port):
    wait_for(lambda: proc.poll() is not None or page_up(port), 60, "the pages' server")
    assert proc.poll() is None, proc.communicate()[1]
    page.navigate(f"http://127.0.0.1:{port}/operator")


def _text(page, element):
    return page.evaluate(
        f"document.getElementById('{element}') ? document.getElementById('{element}').textContent : ''"
    )


def _spells(log, marker):
    """The runs of consecutive log entries that name ``marker``."""
    runs, run = [], []
    for e in log:
        if marker in e["text"]:
            run.append(e)
        elif run:
            runs.append(run)
            run = []
    if run:
        runs.append(run)
    return runs


def _cycle(page):
    """The page's log once it saw WRIST hidden and HIP hidden, each from start to end."""
    log = page.evaluate("window.__log")
    seen = [e for e in log if e["text"] != "–"]
    whole = [_whole(seen, marker) for marker in ("WRIST", "HIP")]
    return log if seen and all(whole) and seen[-1]["text"].startswith("all visible") else None


def _whole(log, marker):
    """The spells of ``marker`` seen from their start to their end."""
    return [sp for sp in _spells(log, marker) if sp[0] is not log[0] and sp[-1] is not log[-1]]
