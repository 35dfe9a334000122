"""The operator's page and the participant's page together, in real headless Chromium.

A session of two blocks with the simulated participant in real time: the operator starts
it on the operator's page, pauses and resumes block 1 (the participant's page says
"Paused" and the follower holds), the rest screen counts down, block 2 is repeated and
then the session aborted. Nothing the participant's page receives names a condition.
"""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pytest
from study_helpers import (
    REVEALING,
    free_port,
    page_up,
    read_session,
    short_config,
    study_command,
    wait_for,
)

from pinfollow.sim.trajectory import Trajectory
from pinfollow.viz.snapshot import find_chromium

pytest.importorskip("tornado")
pytestmark = pytest.mark.skipif(find_chromium() is None, reason="Chromium is not installed")

from cdp import Browser  # noqa: E402

HOLD = 2.0
REST = 4.0
COLLECT = """
window.__seen = [];
const __probe = new EventSource('/events');
__probe.addEventListener('state', (e) => { window.__seen.push(e.data); });
__probe.addEventListener('scene', (e) => { window.__seen.push(e.data); });
true
"""


def _click(page, button):
    page.evaluate(f"document.getElementById('{button}').click(), true")


def _text(page, element):
    return page.evaluate(f"document.getElementById('{element}').textContent")


@pytest.mark.slow
def test_the_operator_runs_pauses_repeats_and_aborts_a_session(tmp_path):
    config = short_config(tmp_path, targets=2, hold=HOLD)
    port = free_port()
    out = tmp_path / "study"
    proc = subprocess.Popen(
        study_command(config, out, "P01", "--conditions", "PC,FE", "--order", "fixed",
                      "--training", "0", "--no-personalise", "--no-lsl", "--rest", str(REST),
                      "--display", f"127.0.0.1:{port}"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    page = operator = None
    try:
        base = f"http://127.0.0.1:{port}"
        wait_for(lambda: page_up(port), 60, "the pages' server")
        page = Browser(base + "/")
        operator = Browser(base + "/operator")
        page.evaluate(COLLECT)
        wait_for(lambda: _text(operator, "participant") == "P01", 30, "the operator's status")
        assert _text(operator, "mode").startswith("wait")
        assert page.evaluate("document.getElementById('title').textContent") == "Please wait"

        _click(operator, "start")
        wait_for(lambda: page.evaluate("latest && latest.mode === 'block' && latest.t >= 0.8"),
                 30, "block 1 under way")  # fmt: skip
        wait_for(
            lambda: _text(operator, "condition") == "PC", 10, "the condition on the operator's page"
        )
        assert _text(operator, "block") == "1 of 2 (trial)"
        assert _text(operator, "target") == "1 of 2"

        _click(operator, "pause")
        wait_for(lambda: page.evaluate("latest.mode === 'paused'"), 10, "the pause")
        wait_for(lambda: page.evaluate("getComputedStyle(overlay).display === 'flex' && "
                                       "document.getElementById('title').textContent === 'Paused'"),
                 10, "the paused screen")  # fmt: skip
        time.sleep(1.0)
        assert page.evaluate("latest.mode") == "paused"  # still: the block's clock stands still
        _click(operator, "resume")
        wait_for(lambda: page.evaluate("latest.mode === 'block'"), 10, "the block again")

        # the rest screen between the blocks counts down
        wait_for(lambda: page.evaluate("latest.mode === 'rest'"), 30, "the rest")
        wait_for(lambda: page.evaluate("document.getElementById('count').textContent !== ''"),
                 10, "the countdown")  # fmt: skip
        first = int(page.evaluate("document.getElementById('count').textContent"))
        time.sleep(1.6)
        later = int(page.evaluate("document.getElementById('count').textContent"))
        assert 1 <= first <= REST and later < first
        assert page.evaluate("document.getElementById('title').textContent") == "Rest"

        # block 2: repeated once it is under way, then the session aborted
        wait_for(lambda: page.evaluate("latest.mode === 'block' && latest.t >= 1.0"), 30, "block 2")
        assert _text(operator, "block") == "2 of 2 (trial)"
        _click(operator, "repeat")
        wait_for(lambda: page.evaluate("latest.mode === 'block' && latest.t < 0.5"), 30,
                 "block 2 from its start")  # fmt: skip
        operator.evaluate("window.confirm = () => true, true")  # the abort button asks first
        _click(operator, "abort")
        _, err = proc.communicate(timeout=60)
        seen = page.evaluate("window.__seen.join('\\n')")
        shown = page.evaluate("document.body.innerText")
    finally:
        for b in (page, operator):
            if b is not None:
                b.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err  # aborted: what is done is kept
    rec = read_session(out, "P01")
    assert rec["status"] == "aborted"
    one, two = rec["blocks"]
    assert one["status"] == "done" and one["rows"] == 201
    assert one["paused_ticks"] >= 40  # about 1.2 s at 50 Hz
    assert [e["event"] for e in one["events"] if e["event"] in ("paused", "resumed")] == [
        "paused",
        "resumed",
    ]
    assert two["status"] == "aborted" and two["repeats"] == 1
    # the pause held the follower: the elbow moves no faster around it than elsewhere
    traj = Trajectory.read_csv(out / "P01" / "PC" / "trajectory.csv")
    at = next(e["t"] for e in one["events"] if e["event"] == "paused")
    k = int(round(at / 0.02))
    step = np.abs(np.diff(traj.q[:, 2]))
    assert step[k - 1 : k + 2].max() <= 3 * np.percentile(step, 95) + 1e-9
    # nothing the participant's page got or showed names a condition
    assert seen and not REVEALING.search(seen), REVEALING.search(seen)
    assert not REVEALING.search(shown)
