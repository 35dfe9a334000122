"""The participant's page in a real headless Chromium during a session."""

from __future__ import annotations

import http.client
import json
import subprocess
import time

import numpy as np
import pytest
from study_helpers import free_port, read_session, short_config, study_command, wait_for

from pinfollow.viz.snapshot import find_chromium

pytest.importorskip("tornado")
PIL = pytest.importorskip("PIL.Image")
pytestmark = pytest.mark.skipif(find_chromium() is None, reason="Chromium is not installed")

from cdp import Browser  # noqa: E402

HOLD = 3.0
TARGET_RGB = (0x2E, 0xCC, 0x71)
CHAIN_RGB = (0xD0, 0xD4, 0xD8)
HAND_RGB = (0xF3, 0x9C, 0x12)


def _pixels(png, rgb, tol=12):
    img = np.asarray(PIL.open(png).convert("RGB"), dtype=int)
    mask = np.all(np.abs(img - np.array(rgb)) <= tol, axis=2)
    ys, xs = np.nonzero(mask)
    return len(xs), (float(xs.mean()), float(ys.mean())) if len(xs) else None


def _expected_pixel(scene, canvas, point):
    """Where the page draws a point of the sagittal plane (its 2-D projection)."""
    w, h = canvas
    lo, hi = scene["bounds"]["min"], scene["bounds"]["max"]
    s = 0.9 * min(w / (hi[0] - lo[0]), h / (hi[1] - lo[1]))
    cx, cy = (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2
    return w / 2 + s * (point[0] - cx), h / 2 - s * (point[1] - cy)


def _post(port, action):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("POST", "/command", json.dumps({"action": action}),
                 {"Content-Type": "application/json"})  # fmt: skip
    return conn.getresponse().status


def _state_at(browser, t_min):
    js = (
        f"(latest && latest.mode === 'block' && latest.t >= {t_min} && latest.seq === drawnSeq)"
        " ? JSON.stringify({t: latest.t, target: latest.target, hand: latest.hand}) : null"
    )
    return json.loads(wait_for(lambda: browser.evaluate(js), 30, f"a drawn state at t >= {t_min}"))


@pytest.mark.slow
def test_the_page_shows_the_chain_and_the_target_on_schedule(tmp_path):
    config = short_config(tmp_path, targets=2, hold=HOLD)
    targets = [[0.33, 0.7], [0.41, 0.7]]
    port = free_port()
    out = tmp_path / "study"
    proc = subprocess.Popen(
        study_command(config, out, "P01", "--conditions", "PC", "--training", "0",
                      "--no-personalise", "--no-lsl", "--rest", "1",
                      "--display", f"127.0.0.1:{port}"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    browser = None
    try:
        wait_for(lambda: _get_ok(port), 30, "the page's server")
        browser = Browser(f"http://127.0.0.1:{port}/")
        wait_for(lambda: browser.evaluate("scene !== null"), 30, "the scene")
        waiting = browser.screenshot(tmp_path / "wait.png")
        # the wait screen: neither the target nor the hand yet
        assert _pixels(waiting, TARGET_RGB)[0] == 0 and _pixels(waiting, HAND_RGB)[0] == 0
        assert _post(port, "start") == 200
        scene = browser.evaluate("scene")
        canvas = tuple(browser.evaluate("[canvas.width, canvas.height]"))
        shots = []
        for t_min, want in ((1.0, targets[0]), (HOLD + 1.0, targets[1])):
            state = _state_at(browser, t_min)
            png = browser.screenshot(tmp_path / f"t{t_min:g}.png")
            assert state["target"] == want  # the target of the schedule at that time
            n_target, at = _pixels(png, TARGET_RGB)
            assert n_target > 100, "no target drawn"
            ex = _expected_pixel(scene, canvas, want)
            assert abs(at[0] - ex[0]) < 3 and abs(at[1] - ex[1]) < 3, (at, ex)
            assert _pixels(png, CHAIN_RGB)[0] > 1000, "no chain drawn"
            assert _pixels(png, HAND_RGB)[0] > 50, "no hand drawn"
            shots.append(at)
        assert shots[1][0] - shots[0][0] > 20  # the target moved right (x 0.33 -> 0.41 m)
        # the tab closed and opened again: the page reconnects, the session goes on
        browser.navigate("about:blank")
        time.sleep(0.5)
        browser.navigate(f"http://127.0.0.1:{port}/")
        wait_for(lambda: browser.evaluate("typeof latest !== 'undefined' && latest !== null"),
                 30, "the page again")  # fmt: skip
        _, err = proc.communicate(timeout=60)
    finally:
        if browser is not None:
            browser.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    block = read_session(out, "P01")["blocks"][0]
    assert block["status"] == "done" and block["rows"] == 301
    events = [e["event"] for e in block["events"]]
    assert (
        "participant's page closed" in events and events.count("participant's page connected") >= 1
    )
    # what the page measured, as it reported it
    assert block["page_fps"]["reports"] >= 3 and block["page_fps"]["median"] > 0
    lat = block["latency_ms"]["command_to_frame"]
    assert lat["p50"] is not None and 0 < lat["p50"] <= lat["p99"]


def _get_ok(port):
    try:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
        conn.request("GET", "/")
        return conn.getresponse().status == 200
    except OSError:
        return False
