"""The exported page rendered by a real browser (headless Chromium) shows the robot."""

from __future__ import annotations

import colorsys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("meshcat")
PIL = pytest.importorskip("PIL.Image")

from pinfollow.viz.playback import export_html  # noqa: E402
from pinfollow.viz.scene import Palette, Role  # noqa: E402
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


UR5 = ROOT / "configs" / "ur5_base_leader.yaml"
PREFIX = "meshcat/pinfollow/robot/visuals"

#: Run in the page after the scene is built: every mesh's colour, world matrix and local
#: bounding box, written into <pre id="probe"> for --dump-dom to carry out.
PROBE = """
  var found = {};
  viewer.scene.updateMatrixWorld(true);
  viewer.scene.traverse(function (o) {
    if (!o.isMesh) return;
    var path = []; for (var p = o.parent; p && p.parent; p = p.parent) path.unshift(p.name);
    o.geometry.computeBoundingBox();
    var mats = Array.isArray(o.material) ? o.material : [o.material];
    found[path.join("/")] = {
      colors: mats.map(function (m) { return m && m.color ? m.color.getHex() : null; }),
      visible: o.visible,
      world: o.matrixWorld.toArray(),
      min: o.geometry.boundingBox.min.toArray(),
      max: o.geometry.boundingBox.max.toArray(),
    };
  });
  var pre = document.createElement("pre");
  pre.id = "probe";
  pre.textContent = JSON.stringify(found);
  document.body.appendChild(pre);
"""


def probe_page(page: Path) -> dict:
    """The meshes of ``page`` as three.js built them in headless Chromium."""
    import html
    import json
    import re

    from pinfollow.viz.snapshot import dump_dom

    marker = "  viewer.set_dirty();\n  window.viewer"
    text = page.read_text()
    assert marker in text
    page.write_text(text.replace(marker, PROBE + marker, 1))
    dom, _ = dump_dom(page, timeout=120)
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert found, "the page did not run its scripts"
    return json.loads(html.unescape(found.group(1)))


@pytest.fixture(scope="module")
def ur5_run(make_run_dir):
    return make_run_dir(UR5, duration=1.0)


def test_dae_robot_is_coloured_by_role_and_assembled_as_pinocchio_places_it(ur5_run, tmp_path):
    import pinocchio as pin

    import pinfollow as pf
    from pinfollow.sim.trajectory import Trajectory
    from pinfollow.viz.meshes import display_mesh
    from pinfollow.viz.playback import visual_model_of
    from pinfollow.viz.scene import _hex, geometry_roles

    page = export_html(ur5_run, tmp_path / "ur5.html", play=False)
    found = probe_page(page)
    scenario = pf.load_config(ur5_run / "config.yaml", with_visuals=True)
    model, visual = scenario.robot.model, visual_model_of(scenario.robot)
    assert all(g.meshPath.endswith(".dae") for g in visual.geometryObjects)
    roles = geometry_roles(
        model, visual, scenario.partition.leader_names, scenario.partition.follower_names
    )
    # the page shows the final state of the run
    q = Trajectory.read_csv(ur5_run / "trajectory.csv").q[-1]
    data, gdata = model.createData(), visual.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, visual, gdata)
    collision = pin.buildGeomFromUrdf(
        model,
        str(scenario.robot.urdf_path),
        pin.GeometryType.COLLISION,
        package_dirs=scenario.robot.package_dirs,
    )
    cdata = collision.createData()
    pin.updateGeometryPlacements(model, data, collision, cdata)
    # three.js axes are the world's (x, z, -y): meshcat's root turns the world -90° about x
    to_three = np.eye(4)
    to_three[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    pal = Palette()
    seen_roles = set()
    for gid, geom in enumerate(visual.geometryObjects):
        assert f"{PREFIX}/{geom.name}" in found, sorted(found)
        obj = found[f"{PREFIX}/{geom.name}"]
        role = roles[geom.name]
        seen_roles.add(role)
        # one material, the role's colour (not the file's own materials)
        assert obj["colors"] == [_hex(pal.of(role))], geom.name
        assert obj["visible"]
        world = np.array(obj["world"]).reshape(4, 4).T  # three.js stores column-major
        np.testing.assert_allclose(world, to_three @ gdata.oMg[gid].homogeneous, atol=1e-5)
        # the drawn triangles are Pinocchio's (decimated): same extent in the link frame
        mesh = display_mesh(geom)
        np.testing.assert_allclose(obj["min"], mesh.vertices.min(axis=0), atol=1e-6)
        np.testing.assert_allclose(obj["max"], mesh.vertices.max(axis=0), atol=1e-6)
        # and they sit where the link's collision mesh (another file) is: no piece adrift
        cid = next(
            i for i, c in enumerate(collision.geometryObjects) if c.parentJoint == geom.parentJoint
        )
        cverts = np.asarray(collision.geometryObjects[cid].geometry.vertices())
        M, C = gdata.oMg[gid], cdata.oMg[cid]
        cworld = cverts @ C.rotation.T + C.translation
        vworld = np.asarray(mesh.vertices, dtype=float) @ M.rotation.T + M.translation
        np.testing.assert_allclose(vworld.min(axis=0), cworld.min(axis=0), atol=3e-3)
        np.testing.assert_allclose(vworld.max(axis=0), cworld.max(axis=0), atol=3e-3)
    assert seen_roles == {Role.LEADER, Role.FOLLOWER, Role.FIXED}
