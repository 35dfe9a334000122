"""The HTML page's size: float32 motion, the human with the Z1 arm under 8 MB, docs in step."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("meshcat")
import meshcat  # noqa: E402
import umsgpack  # noqa: E402

import pinfollow as pf  # noqa: E402
from pinfollow.viz import meshes  # noqa: E402
from pinfollow.viz.animation import DEFAULT_FPS  # noqa: E402
from pinfollow.viz.playback import export_html, load_run, record_playback  # noqa: E402
from pinfollow.viz.recorder import SceneRecorder  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
HUMAN_Z1 = ROOT / "configs" / "human_supernumerary_arm.yaml"
PAPER_3LINK = ROOT / "configs" / "paper_3link.yaml"
VIEWER_MD = " ".join((ROOT / "docs" / "viewer.md").read_text().split())  # one line


def test_motion_costs_four_bytes_a_number(make_run_dir):
    run = make_run_dir(PAPER_3LINK, duration=4.0)
    scenario, traj = load_run(run)
    rec = SceneRecorder()
    record_playback(meshcat.Visualizer(window=rec), scenario, traj)
    (anim,) = [c for c in rec.scene_commands() if c["type"] == "set_animation"]
    frames = int(4.0 * DEFAULT_FPS) + 1
    numbers = 0
    for a in anim["animations"]:
        for track in a["clip"]["tracks"]:
            # float32 times and values: one time and 3 (position) or 4 (quaternion) values
            # per frame, nothing else
            assert track["values"].type == track["times"].type == 0x17
            width = 3 if track["name"] == ".position" else 4
            assert len(track["times"].data) == 4 * frames
            assert len(track["values"].data) == 4 * width * frames
            numbers += (1 + width) * frames
    # the base does not move: it has no track
    assert not any(a["path"].endswith("/base_0") for a in anim["animations"])
    # the command is its float32 numbers and a few bytes of names per track
    assert len(umsgpack.packb(anim)) <= 4 * numbers + 250 * len(anim["animations"])


@pytest.mark.slow
def test_the_human_with_the_z1_arm_fits_in_8_mb(make_run_dir, tmp_path):
    duration = pf.load_config(HUMAN_Z1).duration
    run = make_run_dir(HUMAN_Z1, duration=duration)  # the whole run, as the user's
    page = export_html(run, tmp_path / "z1.html")
    assert page.stat().st_size <= 8e6


def test_viewer_docs_state_the_code_s_figures():
    assert f"within {meshes.DISPLAY_TOLERANCE * 1e3:g} mm" in VIEWER_MD
    assert f"more than {meshes.DECIMATE_ABOVE} triangles" in VIEWER_MD
    assert f"{meshes.SAMPLES} points" in VIEWER_MD
    assert f"{DEFAULT_FPS} frames per second" in VIEWER_MD
    assert "under 8 MB" in VIEWER_MD
    assert re.search(r"scripts/bench_pages\.py", VIEWER_MD)
    assert np.isclose(meshes.DISPLAY_TOLERANCE, 1e-3)
