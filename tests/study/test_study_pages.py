"""The participant's page in a real headless Chromium during a session: 2-D and 3-D."""

from __future__ import annotations

import json
import subprocess
import time

import numpy as np
import pytest
import yaml
from study_helpers import (
    REPO,
    REVEALING,
    free_port,
    page_up,
    post_command,
    read_session,
    short_config,
    study_command,
    wait_for,
)

from pinfollow.viz.snapshot import find_chromium

pytest.importorskip("tornado")
PIL = pytest.importorskip("PIL.Image")
pytestmark = pytest.mark.skipif(find_chromium() is None, reason="Chromium is not installed")

from cdp import Browser  # noqa: E402

HOLD = 3.0
#: A 3-D config: example-robot-data's human, the elbow following, targets in front of the chest.
HUMAN = REPO / "configs" / "human_participant_elbow.yaml"
HOLD_3D = 2.0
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
        wait_for(lambda: page_up(port), 30, "the page's server")
        browser = Browser(f"http://127.0.0.1:{port}/")
        wait_for(lambda: browser.evaluate("scene !== null"), 30, "the scene")
        waiting = browser.screenshot(tmp_path / "wait.png")
        # the wait screen: neither the target nor the hand yet
        assert _pixels(waiting, TARGET_RGB)[0] == 0 and _pixels(waiting, HAND_RGB)[0] == 0
        assert post_command(port, "start") == 200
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


def _short_human(tmp_path, targets=2, hold=HOLD_3D):
    cfg = yaml.safe_load(HUMAN.read_text())
    cfg["task"]["targets"] = cfg["task"]["targets"][:targets]
    cfg["task"]["target_duration"] = hold
    path = tmp_path / "human.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path, cfg["task"]["targets"]


def _pinhole_pixel(scene, canvas, point):
    """Where a pinhole camera at the scene's eye, looking at its centre, sees a point.

    Written here from the camera's definition (pinfollow/study/scene.py): a look-at basis,
    the image plane at unit distance, the eight corners of the view's bounds scaled to fill
    90 % of the canvas and centred.
    """
    cam, lo, hi = (
        scene["camera"],
        np.array(scene["bounds"]["min"]),
        np.array(scene["bounds"]["max"]),
    )
    eye, centre, up = (np.array(cam[k], dtype=float) for k in ("eye", "center", "up"))
    fwd = (centre - eye) / np.linalg.norm(centre - eye)
    right = np.cross(fwd, up) / np.linalg.norm(np.cross(fwd, up))
    basis = np.stack([right, np.cross(right, fwd), fwd])  # camera x (right), y (up), z (ahead)

    def image(p):
        c = basis @ (np.asarray(p, dtype=float) - eye)
        return c[:2] / c[2]

    corners = np.array([image([x, y, z]) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])  # fmt: skip
    a, b = corners.min(axis=0), corners.max(axis=0)
    w, h = canvas
    s = 0.9 * min(w / (b[0] - a[0]), h / (b[1] - a[1]))
    u, v = image(point) - (a + b) / 2
    return w / 2 + s * u, h / 2 - s * v


def test_the_3d_page_shows_the_chain_and_the_target_on_schedule(tmp_path):
    # a non-planar task (x, y, z of the hand of a 3-D human): the page draws it in 3-D
    config, targets = _short_human(tmp_path)
    port = free_port()
    out = tmp_path / "study"
    proc = subprocess.Popen(
        study_command(config, out, "T1", "--conditions", "PC", "--training", "0",
                      "--no-personalise", "--no-lsl", "--rest", "0.5",
                      "--display", f"127.0.0.1:{port}"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    browser = None
    try:
        wait_for(lambda: page_up(port), 60, "the page's server")
        browser = Browser(f"http://127.0.0.1:{port}/")
        wait_for(lambda: browser.evaluate("scene !== null"), 30, "the scene")
        browser.evaluate(COLLECT)  # every event a page gets, from here to the session's end
        assert browser.evaluate("document.body.dataset.view") == "3d"
        scene = browser.evaluate("scene")
        assert scene["dims"] == 3 and scene["axes"] == ["x", "y", "z"]
        assert post_command(port, "start") == 200
        canvas = tuple(browser.evaluate("[canvas.width, canvas.height]"))
        drawn = []
        for i, want in enumerate(targets):
            # late in each target's hold: the hand has reached it and stands still
            state = _state_at(browser, i * HOLD_3D + 1.4)
            png = browser.screenshot(tmp_path / f"target{i}.png")
            assert browser.evaluate("latest.t") < (i + 1) * HOLD_3D, "the target changed"
            assert state["target"] == pytest.approx(want)  # the schedule's target, in 3-D
            n_target, ring = _pixels(png, TARGET_RGB)
            assert n_target > 100, "no target drawn"
            ex = _pinhole_pixel(scene, canvas, want)
            assert abs(ring[0] - ex[0]) < 3 and abs(ring[1] - ex[1]) < 3, (ring, ex)
            n_hand, hand = _pixels(png, HAND_RGB)
            assert n_hand > 50, "no hand drawn"
            ex = _pinhole_pixel(scene, canvas, state["hand"])
            assert abs(hand[0] - ex[0]) < 3 and abs(hand[1] - ex[1]) < 3, (hand, ex)
            assert _pixels(png, CHAIN_RGB)[0] > 500, "no chain drawn"
            drawn.append(np.array(ring))
        # the second target (10 cm nearer, 15 cm higher, 5 cm left) is drawn elsewhere
        assert np.linalg.norm(drawn[1] - drawn[0]) > 20, drawn
        assert drawn[1][1] < drawn[0][1]  # higher on the screen
        fps = wait_for(lambda: browser.evaluate("fps"), 10, "the page's frame rate")
        assert fps > 10
        _, err = proc.communicate(timeout=60)
        seen = browser.evaluate("window.__seen.join('\\n')")
        shown = browser.evaluate("document.body.innerText")
    finally:
        if browser is not None:
            browser.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    block = read_session(out, "T1")["blocks"][0]
    assert block["status"] == "done" and block["rows"] == 2 * 200 + 1  # 100 Hz
    assert block["page_fps"]["reports"] >= 2 and block["page_fps"]["median"] > 10
    # nothing the page got or showed names the condition
    assert seen and not REVEALING.search(seen), REVEALING.search(seen)
    assert not REVEALING.search(shown)


COLLECT = """
window.__seen = [];
const __probe = new EventSource('/events');
__probe.addEventListener('state', (e) => { window.__seen.push(e.data); });
__probe.addEventListener('scene', (e) => { window.__seen.push(e.data); });
true
"""
