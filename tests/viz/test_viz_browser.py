"""The exported page rendered by a real browser (headless Chromium) shows the robot."""

from __future__ import annotations

import colorsys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("meshcat")
PIL = pytest.importorskip("PIL.Image")

from pinfollow.viz.playback import export_html  # noqa: E402
from pinfollow.viz.scene import Palette  # noqa: E402
from pinfollow.viz.snapshot import find_chromium, screenshot  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "paper_3link.yaml"
CHROMIUM = find_chromium()

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        CHROMIUM is None,
        reason="Chromium is not installed (.ci/install_chromium.sh installs Debian's chromium)",
    ),
]


@pytest.fixture(scope="module")
def run_dir(make_run_dir):
    return make_run_dir(CONFIG, duration=2.0)


def hue_pixels(png: Path, rgba: tuple[float, ...], tol: float = 0.03) -> int:
    """Pixels whose hue is within ``tol`` of ``rgba``'s, clearly saturated and lit."""
    img = np.asarray(PIL.open(png).convert("RGB"), dtype=float) / 255.0
    flat = img.reshape(-1, 3)
    hsv = np.array([colorsys.rgb_to_hsv(*p) for p in flat])
    want = colorsys.rgb_to_hsv(*rgba[:3])[0]
    dh = np.abs(hsv[:, 0] - want)
    dh = np.minimum(dh, 1.0 - dh)
    return int(np.count_nonzero((dh < tol) & (hsv[:, 1] > 0.5) & (hsv[:, 2] > 0.25)))


def test_exported_page_draws_leader_and_follower(run_dir, tmp_path):
    page = export_html(run_dir, tmp_path / "run.html")
    png = screenshot(page, tmp_path / "run.png", size=(640, 480), virtual_time_ms=3000)
    pal = Palette()
    leader, follower = hue_pixels(png, pal.leader), hue_pixels(png, pal.follower)
    # The links cover thousands of pixels of a 640x480 shot.
    assert leader > 3000, f"only {leader} leader-coloured pixels"
    assert follower > 1500, f"only {follower} follower-coloured pixels"


def test_page_without_robot_has_no_link_colours(run_dir, tmp_path):
    # The same page with the robot removed: the classifier must find next to nothing,
    # so the test above really sees the robot and not the background or the grid.
    page = export_html(run_dir, tmp_path / "run.html")
    text = page.read_text()
    marker = "  viewer.set_dirty();"
    hide = 'viewer.scene_tree.find(["meshcat", "pinfollow", "robot"]).object.visible = false;\n'
    page.write_text(text.replace(marker, hide + marker, 1))
    png = screenshot(page, tmp_path / "empty.png", size=(640, 480), virtual_time_ms=3000)
    pal = Palette()
    # A few hundred at most: the scene's x axis fades from red to orange.
    assert hue_pixels(png, pal.leader) < 400
    assert hue_pixels(png, pal.follower) < 400
