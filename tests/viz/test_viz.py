"""Viewer scene, animation and export, without a browser or a server."""

from __future__ import annotations

import base64
import json
import math
import os
import re
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("meshcat")

import meshcat  # noqa: E402
import umsgpack  # noqa: E402

from pinfollow.models.robot import BUNDLED_URDF_DIR, load_robot  # noqa: E402
from pinfollow.viz.animation import build_animation, frame_rows  # noqa: E402
from pinfollow.viz.live import LiveViewer, target_index  # noqa: E402
from pinfollow.viz.playback import export_html  # noqa: E402
from pinfollow.viz.recorder import SceneRecorder  # noqa: E402
from pinfollow.viz.scene import (
    CURRENT_TARGET_NODE,
    Palette,
    RobotScene,
    Role,
    _hex,
    describe_scene,
    frame_positions,
    geometry_roles,
    joint_roles,
    targets_world,
)

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "paper_3link.yaml"
Q0 = np.array([0.0, -2.748893571891069, 0.5235987755982988])
TARGETS = np.array([[0.5, 0.5], [0.2, 0.9]])


@pytest.fixture(scope="module")
def arm():
    return load_robot(BUNDLED_URDF_DIR / "sagittal_arm.urdf", with_visuals=True)


@pytest.fixture(scope="module")
def run_dir(make_run_dir):
    return make_run_dir(CONFIG, duration=1.0)


def make_scene(arm, leader=("hip", "shoulder"), follower=("elbow",)):
    spec = describe_scene(
        arm.model,
        arm.visual_model,
        leader=leader,
        follower=follower,
        frame="hand",
        targets=TARGETS,
        axis_index=[0, 2],
        q0=Q0,
    )
    rec = SceneRecorder()
    vis = meshcat.Visualizer(window=rec)
    return RobotScene(vis, arm.model, arm.visual_model, spec), rec


def material_color(rec, path):
    obj = rec.node(path).object["object"]
    return obj["materials"][0]["color"]


def test_roles_follow_the_partition(arm):
    roles = joint_roles(arm.model, ["hip", "shoulder"], ["elbow"])
    names = list(arm.model.names)
    assert roles[names.index("universe")] is Role.FIXED
    assert roles[names.index("hip")] is Role.LEADER
    assert roles[names.index("elbow")] is Role.FOLLOWER
    geo = geometry_roles(arm.model, arm.visual_model, ["hip", "shoulder"], ["elbow"])
    assert geo["base_0"] is Role.FIXED
    assert {geo["trunk_0"], geo["upper_arm_0"]} == {Role.LEADER}
    # The hand hangs on the elbow by a fixed joint: it is the follower's too.
    assert {geo["forearm_0"], geo["hand_0"]} == {Role.FOLLOWER}
    moved = geometry_roles(arm.model, arm.visual_model, ["hip"], ["shoulder", "elbow"])
    assert moved["upper_arm_0"] is Role.FOLLOWER and moved["trunk_0"] is Role.LEADER


def test_scene_tree_holds_model_targets_and_colours(arm):
    scene, rec = make_scene(arm)
    paths = rec.paths()
    geoms = [g.name for g in arm.visual_model.geometryObjects]
    for name in geoms:
        assert f"/meshcat/pinfollow/robot/visuals/{name}" in paths
    assert "/meshcat/pinfollow/targets/0" in paths and "/meshcat/pinfollow/targets/1" in paths
    assert "/meshcat/pinfollow/targets/2" not in paths
    pal = Palette()
    assert material_color(rec, "/meshcat/pinfollow/robot/visuals/trunk_0") == _hex(pal.leader)
    assert material_color(rec, "/meshcat/pinfollow/robot/visuals/forearm_0") == _hex(pal.follower)
    assert material_color(rec, "/meshcat/pinfollow/robot/visuals/base_0") == _hex(pal.fixed)
    assert _hex(pal.leader) != _hex(pal.follower)
    # Targets sit at the task targets, in the plane (y) of the hand at the start.
    hand0 = frame_positions(arm.model, "hand", Q0)[0]
    for i, target in enumerate(TARGETS):
        matrix = np.array(rec.node(f"/meshcat/pinfollow/targets/{i}").transform["matrix"])
        np.testing.assert_allclose(matrix.reshape(4, 4).T[:3, 3], [target[0], hand0[1], target[1]])


def test_targets_world_fills_free_axes():
    out = targets_world(np.array([[1.0, 2.0]]), [2, 0], np.array([7.0, 8.0, 9.0]))
    np.testing.assert_array_equal(out, [[2.0, 8.0, 1.0]])
    with pytest.raises(ValueError):
        targets_world(np.array([[1.0, 2.0]]), [0], np.zeros(3))


def test_show_places_geometries_and_highlights_target(arm):
    scene, rec = make_scene(arm)
    q = np.array([0.1, -1.0, 0.8])
    scene.show(q, target=1)
    hand = frame_positions(arm.model, "hand", q)[0]
    matrix = np.array(rec.node("/meshcat/pinfollow/robot/visuals/hand_0").transform["matrix"])
    np.testing.assert_allclose(matrix.reshape(4, 4).T[:3, 3], hand, atol=1e-6)
    current = rec.node("/meshcat/" + CURRENT_TARGET_NODE)
    np.testing.assert_allclose(
        np.array(current.transform["matrix"]).reshape(4, 4).T[:3, 3], scene.spec.targets[1]
    )
    assert {"property": "visible", "value": True}.items() <= current.properties[-1].items()


def test_trail_is_a_line_through_the_points(arm):
    scene, rec = make_scene(arm)
    qs = np.linspace(Q0, [0.1, -1.0, 0.8], 20)
    pts = frame_positions(arm.model, "hand", qs)
    scene.set_trail(pts)
    obj = rec.node("/meshcat/pinfollow/trail").object["object"]
    assert obj["object"]["type"] == "Line"
    position = obj["geometries"][0]["data"]["attributes"]["position"]
    arr = np.frombuffer(position["array"].data, dtype=np.float32).reshape(-1, 3)
    np.testing.assert_allclose(arr, pts, atol=1e-6)


def test_frame_rows_decimate_to_the_frame_rate():
    t = np.arange(101) * 0.01  # 1 s at 100 Hz
    rows = frame_rows(t, fps=30, speed=1.0)
    assert len(rows) == 31 and rows[0] == 0 and rows[-1] == 100
    assert np.all(np.diff(rows) >= 0)
    np.testing.assert_allclose(t[rows[:30]], np.floor(np.arange(30) / 30 * 100 + 1e-9) / 100)
    fast = frame_rows(t, fps=30, speed=2.0)
    assert len(fast) == 16 and fast[-1] == 100
    with pytest.raises(ValueError):
        frame_rows(t, speed=0.0)


def test_animation_keyframes_match_placements(arm):
    scene, _ = make_scene(arm)
    qs = np.linspace(Q0, [0.1, -1.0, 0.8], 11)
    rows = np.array([0, 5, 10])
    current = np.array([0] * 6 + [1] * 5)
    anim = build_animation(scene, qs, rows, current, fps=30)
    hand = anim.tracks["/meshcat/pinfollow/robot/visuals/hand_0"]
    expected = frame_positions(arm.model, "hand", qs[rows])
    np.testing.assert_allclose(hand["position"], expected, atol=1e-9)
    # the quaternion track turns the hand as Pinocchio's placement does
    data = arm.model.createData()
    geom = arm.visual_model.geometryObjects[arm.visual_model.getGeometryId("hand_0")]
    for quat, q in zip(hand["quaternion"], qs[rows], strict=True):
        pin.forwardKinematics(arm.model, data, q)
        R = data.oMi[geom.parentJoint].rotation @ geom.placement.rotation
        np.testing.assert_allclose(pin.Quaternion(*np.roll(quat, 1)).matrix(), R, atol=1e-9)
    marker = anim.tracks["/meshcat/" + CURRENT_TARGET_NODE]["position"]
    np.testing.assert_allclose(marker, scene.spec.targets[[0, 0, 1]])
    # the base never moves: no track, it keeps the transform it was given
    assert "/meshcat/pinfollow/robot/visuals/base_0" not in anim.tracks
    lowered = {a["path"]: a["clip"] for a in anim.lower()}
    track = lowered["/meshcat/pinfollow/robot/visuals/hand_0"]["tracks"][0]
    assert track["name"] == ".position" and track["values"].type == 0x17  # float32
    np.testing.assert_array_equal(np.frombuffer(track["times"].data, np.float32), [0, 1, 2])


def decoded_commands(page: str) -> list[dict]:
    blobs = json.loads(re.search(r"var commands = (\[.*?\]);", page, re.S).group(1))
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_exported_page_is_self_contained_and_animated(run_dir, tmp_path):
    page_path = export_html(run_dir, tmp_path / "run.html")
    page = page_path.read_text()
    assert "MeshCat.Viewer" in page and "THREE" in page  # the bundled viewer is inlined
    assert not re.search(r"<script[^>]+src=", page)  # nothing fetched from elsewhere
    commands = decoded_commands(page)
    kinds = [c["type"] for c in commands]
    assert kinds.count("set_animation") == 1
    anim = next(c for c in commands if c["type"] == "set_animation")
    assert anim["options"] == {"play": True, "repetitions": 1}
    paths = {a["path"] for a in anim["animations"]}
    assert "/meshcat/pinfollow/robot/visuals/forearm_0" in paths
    # 1 s at 30 frames/s: frames 0..30.
    hand = next(a for a in anim["animations"] if a["path"].endswith("hand_0"))
    times = np.frombuffer(hand["clip"]["tracks"][0]["times"].data, dtype=np.float32)
    np.testing.assert_array_equal(times, np.arange(31))
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    assert {"/meshcat/pinfollow/trail", "/meshcat/pinfollow/targets/0"} <= objects


def test_live_viewer_paces_to_speed_without_waiting_for_display(arm):
    scene, rec = make_scene(arm)
    slept = []
    clock = [0.0]

    def fake_sleep(s):
        slept.append(s)
        clock[0] += s

    viewer = LiveViewer(
        scene, n_targets=2, target_duration=0.5, speed=2.0, clock=lambda: clock[0], sleep=fake_sleep
    )
    with viewer:
        for k in range(101):
            viewer(k, k * 0.01, Q0 + k * 0.001)
    # 1 s of run time at speed 2 takes 0.5 s of wall time.
    assert sum(slept) == pytest.approx(0.5)
    assert viewer.steps == 101 and viewer.frames >= 1
    # The last frame shows the last step and the second target.
    hand = frame_positions(arm.model, "hand", Q0 + 0.1)[0]
    matrix = np.array(rec.node("/meshcat/pinfollow/robot/visuals/hand_0").transform["matrix"])
    np.testing.assert_allclose(matrix.reshape(4, 4).T[:3, 3], hand, atol=1e-6)
    marker = rec.node("/meshcat/" + CURRENT_TARGET_NODE).transform["matrix"]
    np.testing.assert_allclose(np.array(marker).reshape(4, 4).T[:3, 3], scene.spec.targets[1])


def test_a_stuck_display_does_not_hold_the_loop(arm):
    """The loop never waits for the display: with the display blocked, every step runs."""
    scene, _ = make_scene(arm)
    original = scene.show
    release = threading.Event()

    def stuck_show(q, target=None):
        release.wait()  # a display that does not come back until released
        original(q, target)

    scene.show = stuck_show
    viewer = LiveViewer(scene, n_targets=2, target_duration=0.5, speed=math.inf)

    def loop():
        for k in range(2000):
            viewer(k, k * 0.01, Q0)

    runner = threading.Thread(target=loop, daemon=True)
    runner.start()
    runner.join(timeout=60)  # only a bound for a broken viewer; the loop does not wait
    done = not runner.is_alive()
    steps, frames = viewer.steps, viewer.frames
    release.set()
    viewer.close()
    assert done, "the control loop waited for a blocked display"
    assert steps == 2000 and frames <= 1


def test_target_index_schedule():
    assert [target_index(t, 3, 1.0) for t in (0.0, 0.99, 1.0, 2.5, 9.0)] == [0, 0, 1, 2, 2]


def test_missing_meshcat_gives_install_hint(run_dir):
    code = (
        "import sys; sys.modules['meshcat'] = None\n"
        "import pinfollow, pinfollow.viz as v\n"
        "from pinfollow.errors import PinfollowError\n"
        "try:\n"
        f"    v.view_run({str(run_dir)!r}, html='x.html')\n"
        "except PinfollowError as e:\n"
        "    print('ERR', e)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True
    ).stdout
    # a checkout (this repository): the editable install, run in the checkout
    assert out.startswith("ERR") and f'pip install -e ".[viz]" (in {ROOT})' in out


def test_the_install_hint_outside_a_checkout_names_the_package(tmp_path):
    site = tmp_path / "site"
    shutil.copytree(
        ROOT / "pinfollow", site / "pinfollow", ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copytree(ROOT / "configs", site / "pinfollow" / "configs")
    shutil.copytree(ROOT / "urdf", site / "pinfollow" / "urdf")
    code = "from pinfollow.viz import INSTALL_HINT; print(INSTALL_HINT)"
    env = {**os.environ, "PYTHONPATH": str(site), "PINFOLLOW_NO_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, env=env, check=True).stdout  # fmt: skip
    assert out.strip() == 'pip install "pinfollow[viz]"'


def test_core_does_not_import_meshcat():
    code = "import sys, pinfollow, pinfollow.cli, pinfollow.viz\nprint('meshcat' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True
    ).stdout
    assert out.strip() == "False"


# -- the screenshot's browser: killed when it hangs, started again -------------------------

HANGING_BROWSER = """#!/bin/sh
# a stand-in for Chromium: hangs (with a child, as Chromium has) until its marker exists,
# then writes the screenshot it is asked for and exits
marker="$0.marker"
for arg in "$@"; do
  case "$arg" in --screenshot=*) shot="${arg#--screenshot=}" ;; esac
done
if [ ! -e "$marker" ] || [ -n "$ALWAYS_HANG" ]; then
  : > "$marker"
  sleep 60 &
  echo $! > "$0.child"
  wait
fi
printf 'PNG' > "$shot"
"""


def _browser(tmp_path: Path) -> Path:
    exe = tmp_path / "browser.sh"
    exe.write_text(HANGING_BROWSER)
    exe.chmod(0o755)
    return exe


def _alive(pid: int) -> bool:
    """Running (a zombie left to an init that does not reap counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


def test_a_hanging_browser_is_killed_with_its_children_and_started_again(tmp_path):
    from pinfollow.viz.snapshot import screenshot

    exe = _browser(tmp_path)
    page = tmp_path / "page.html"
    page.write_text("<html></html>")
    png = screenshot(page, tmp_path / "shot.png", chromium=str(exe), timeout=2, attempts=2)
    assert png.read_bytes() == b"PNG"
    child = int((tmp_path / "browser.sh.child").read_text())
    assert not _alive(child), "the hung browser's child outlived it"


def test_a_browser_that_always_hangs_is_a_clear_error(tmp_path, monkeypatch):
    from pinfollow.errors import PinfollowError
    from pinfollow.viz.snapshot import screenshot

    exe = _browser(tmp_path)
    monkeypatch.setenv("ALWAYS_HANG", "1")
    page = tmp_path / "page.html"
    page.write_text("<html></html>")
    with pytest.raises(PinfollowError, match=r"did not finish within 1 s \(2 attempt\(s\)\)"):
        screenshot(page, tmp_path / "shot.png", chromium=str(exe), timeout=1, attempts=2)
    assert not (tmp_path / "shot.png").exists()
