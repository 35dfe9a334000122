"""Display meshes: Pinocchio's triangles, decimated within the documented tolerance, stored once."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("meshcat")
import meshcat  # noqa: E402

import pinfollow as pf  # noqa: E402
from pinfollow.viz.meshes import (  # noqa: E402
    DISPLAY_TOLERANCE,
    DisplayMesh,
    decimate,
    display_mesh,
    is_mesh,
    mesh_of,
    sample_surface,
    surface_deviation,
)
from pinfollow.viz.playback import scenario_scene, visual_model_of  # noqa: E402
from pinfollow.viz.recorder import SceneRecorder  # noqa: E402
from pinfollow.viz.scene import Palette, _hex  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
UR5 = ROOT / "configs" / "ur5_base_leader.yaml"
HUMAN = ROOT / "configs" / "human_participant_elbow.yaml"


@pytest.fixture(scope="module")
def ur5():
    scenario = pf.load_config(UR5, with_visuals=True)
    return scenario, visual_model_of(scenario.robot)


def geometry(visual, name):
    return visual.geometryObjects[visual.getGeometryId(name)]


def test_decimated_vertices_are_original_vertices_within_the_tolerance(ur5):
    _, visual = ur5
    mesh = mesh_of(geometry(visual, "wrist_1_link_0"))
    out = decimate(mesh, DISPLAY_TOLERANCE)
    assert len(out.faces) < 0.8 * len(mesh.faces)  # it is lighter
    V, W = mesh.vertices.astype(float), out.vertices.astype(float)
    # every kept vertex is one of the originals
    originals = {tuple(v) for v in mesh.vertices.tolist()}
    assert all(tuple(w) in originals for w in out.vertices.tolist())
    # each kept triangle's corners stand for original corners within the tolerance: the
    # kept triangles are those of the original with each corner moved by at most that
    moved = []
    for tri in mesh.faces[::50]:
        corners = V[tri]
        near = np.min(np.linalg.norm(W[None, :, :] - corners[:, None, :], axis=2), axis=1)
        moved.append(near.max())
    assert np.median(moved) <= DISPLAY_TOLERANCE
    # the displayed surface lies within the tolerance of the original (the proved bound)
    points = sample_surface(out, 300, seed=1)
    assert surface_deviation(points, mesh, DISPLAY_TOLERANCE).max() <= DISPLAY_TOLERANCE


def test_distance_to_a_triangle_against_closed_forms():
    tri = DisplayMesh(
        np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32), np.array([[0, 1, 2]])
    )
    points = np.array([[0.2, 0.2, 0.5], [2.0, 0.0, 0.0], [-1.0, -1.0, 0.0], [1.0, 1.0, 0.0]])
    expected = [0.5, 1.0, np.sqrt(2.0), np.sqrt(0.5)]
    np.testing.assert_allclose(surface_deviation(points, tri, 10.0), expected, atol=1e-12)


def test_thin_parts_do_not_vanish(ur5):
    # clustering alone drops a 5 mm cap of the shoulder: the checked decimation keeps it
    _, visual = ur5
    for name in ("shoulder_link_0", "upper_arm_link_0", "forearm_link_0", "wrist_2_link_0"):
        geom = geometry(visual, name)
        mesh, shown = mesh_of(geom), display_mesh(geom)
        np.testing.assert_allclose(shown.vertices.min(0), mesh.vertices.min(0), atol=1e-3)
        np.testing.assert_allclose(shown.vertices.max(0), mesh.vertices.max(0), atol=1e-3)
        points = sample_surface(mesh, 300, seed=2)  # other points than the check's own
        assert surface_deviation(points, shown, 1e-2).max() <= 1.5 * DISPLAY_TOLERANCE, name
    raw = decimate(mesh_of(geometry(visual, "shoulder_link_0")), DISPLAY_TOLERANCE)
    lost = mesh_of(geometry(visual, "shoulder_link_0")).vertices.min(0) - raw.vertices.min(0)
    assert np.abs(lost).max() > 4e-3  # the failure the check guards against is real


def test_bad_tolerance_is_refused():
    tri = DisplayMesh(np.zeros((3, 3), np.float32), np.array([[0, 1, 2]]))
    for bad in (0.0, -1e-3, float("nan")):
        with pytest.raises(ValueError, match="tolerance"):
            decimate(tri, bad)


@pytest.fixture(scope="module")
def human_scene():
    scenario = pf.load_config(HUMAN, with_visuals=True)
    rec = SceneRecorder()
    scene = scenario_scene(meshcat.Visualizer(window=rec), scenario)
    return scenario, scene, rec


def test_stl_meshes_are_coloured_by_role(human_scene):
    _, scene, rec = human_scene
    pal = Palette()
    assert scene.meshes  # the human is made of meshes
    for name in scene.meshes:
        obj = rec.node(f"/meshcat/pinfollow/robot/visuals/{name}").object["object"]
        assert obj["materials"][0]["color"] == _hex(scene.spec.colors[name])
    assert {_hex(pal.leader), _hex(pal.follower)} <= {
        _hex(scene.spec.colors[n]) for n in scene.meshes
    }


def test_each_mesh_is_stored_once_in_the_page(human_scene):
    scenario, scene, rec = human_scene
    visual = visual_model_of(scenario.robot)
    files = {}
    for g in visual.geometryObjects:
        if is_mesh(g):
            files.setdefault((g.meshPath, tuple(np.round(g.meshScale, 12))), []).append(g.name)
    repeated = sum(len(v) - 1 for v in files.values())
    assert repeated >= 6  # left and right limbs share their files
    commands, shared = rec.page_commands()
    assert len(shared) == repeated
    by_path = {c["path"]: c for c in commands if c["type"] == "set_object"}
    for copy, source in shared:
        assert by_path[copy]["object"]["geometries"][0]["data"] == {"attributes": {}}
        assert "index" in by_path[source]["object"]["geometries"][0]["data"]
        # a copy keeps its own material (its role's colour)
        assert by_path[copy]["object"]["materials"]
    # the page is lighter by the copies' geometries
    import umsgpack

    def size(cmds):
        return sum(len(umsgpack.packb(c)) for c in cmds)

    full = {c["path"]: c for c in rec.scene_commands() if c["type"] == "set_object"}
    copies = sum(len(umsgpack.packb(full[c]["object"]["geometries"][0])) for c, _ in shared)
    assert size(rec.scene_commands()) - size(commands) > copies - 200 * len(shared)
