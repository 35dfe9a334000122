"""Hostile and careless URDFs: checked before Pinocchio, meshes kept inside the model, velocity="0".

The table cases are in ``tests/config/test_bad_inputs.py``; these are the facts behind them (Pinocchio
alone crashes on a cycle), the same checks on attached devices and in the viewer's HTML
export, the meshes that must still load, and the fallback for a zero velocity limit.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from cases import SECRET, joints, mesh_model
from conftest import ARM_URDF, PAPER_1D, PAPER_3LINK, PRISMATIC_URDF, REPO

import pinfollow as pf
import pinfollow.models.urdf_xml as urdf_xml
from pinfollow.cli import main

# urdfdom keeps l1 -> l0 as l0's parent, and Pinocchio's tree walk never ends
CYCLE = joints(("j0", "l2", "l0"), ("j1", "l1", "l0"), ("j2", "l0", "l2"))
CYCLE_SAYS = "the joints 'j0' (l2 -> l0), 'j2' (l0 -> l2) form a cycle"


def test_pinocchio_alone_crashes_on_a_cycle_and_load_robot_refuses_it(tmp_path):
    path = tmp_path / "cycle.urdf"
    path.write_text(CYCLE)
    code = f"import pinocchio as pin; pin.buildModelFromUrdf({str(path)!r})"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert done.returncode < 0  # killed by a signal (SIGSEGV): no message, no exception
    with pytest.raises(pf.ModelError) as info:
        pf.load_robot(path)
    assert f"{path}: {CYCLE_SAYS}: joint 'j2' has as child the link 'l2'" in str(info.value)


def test_an_attached_device_with_a_cycle_is_refused_at_model_attach(tmp_path):
    device = tmp_path / "device.urdf"
    device.write_text(CYCLE)
    cfg = yaml.safe_load(PAPER_3LINK.read_text())
    cfg["model"]["urdf"] = str(ARM_URDF)
    cfg["model"]["attach"] = [{"urdf": str(device), "parent_frame": "hand", "prefix": "d_"}]
    with pytest.raises(pf.ConfigError) as info:
        pf.build_scenario(cfg, source=PAPER_3LINK)
    assert info.value.key == "model.attach"
    assert f"{device}: {CYCLE_SAYS}" in str(info.value)


def test_too_many_elements_are_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(urdf_xml, "MAX_ELEMENTS", 1000)
    path = tmp_path / "many.urdf"
    path.write_text('<robot name="r">' + "<gazebo/>" * 2000 + "</robot>")
    with pytest.raises(pf.ModelError, match="many.urdf: has more than 1000 elements"):
        pf.load_robot(path)


@pytest.mark.parametrize(
    "filename",
    ["package://pkg/meshes/m.obj", "../meshes/m.obj", "m.obj"],
    ids=["package", "urdf/../meshes", "beside"],
)
def test_meshes_inside_the_model_load(tmp_path, filename):
    path = mesh_model(tmp_path, filename)
    (tmp_path / "pkg/urdf/m.obj").write_text((tmp_path / "pkg/meshes/m.obj").read_text())
    robot = pf.load_robot(path, with_visuals=True)
    (geom,) = robot.visual_model.geometryObjects
    assert Path(geom.meshPath).resolve().parent in (tmp_path / "pkg/meshes", tmp_path / "pkg/urdf")


def test_a_configured_package_dir_lets_its_meshes_in(tmp_path):
    path = mesh_model(tmp_path, "package://outside/secret.obj")
    with pytest.raises(pf.ModelError, match="outside the model's folders"):
        pf.load_robot(path, with_visuals=True)
    robot = pf.load_robot(path, with_visuals=True, package_dirs=[tmp_path])
    assert robot.visual_model.geometryObjects[0].meshPath.endswith("outside/secret.obj")


def test_example_robot_data_meshes_load():
    try:
        robot = pf.load_robot("example-robot-data:ur5", with_visuals=True)
    except pf.ModelError as exc:
        if "not installed" in str(exc):
            pytest.skip(str(exc))
        raise
    assert len(robot.visual_model.geometryObjects) > 5


def escaping_arm(tmp_path: Path) -> Path:
    """The sagittal arm whose trunk shows a mesh that climbs out of the model's folder."""
    (tmp_path / "outside").mkdir()
    (tmp_path / "outside/secret.obj").write_text(
        f"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n# {SECRET}\n"
    )
    folder = tmp_path / "model" / "urdf"
    folder.mkdir(parents=True)
    text = ARM_URDF.read_text().replace(
        '<geometry><cylinder radius="0.05" length="0.6"/></geometry>',
        '<geometry><mesh filename="package://../../outside/secret.obj"/></geometry>',
        1,
    )
    (folder / "arm.urdf").write_text(text)
    cfg = PAPER_3LINK.read_text().replace("../urdf/sagittal_arm.urdf", str(folder / "arm.urdf"))
    config = folder / "c.yaml"
    config.write_text(cfg)
    return config


def test_a_run_works_but_its_html_export_refuses_the_escaping_mesh(tmp_path, capsys):
    pytest.importorskip("meshcat")
    config = escaping_arm(tmp_path)
    out, page = tmp_path / "run", tmp_path / "page.html"
    assert (
        main(
            ["run", str(config), "--out", str(out), "--no-plot", "--set", "simulation.duration=0.1"]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["view", str(out), "--html", str(page)]) == 2
    err = capsys.readouterr().err
    assert (
        "link 'trunk': mesh 'package://../../outside/secret.obj' names as its package '..', "
        "which is not a package name"
    ) in err
    assert not page.exists() and SECRET not in err


def issue_layout(tmp_path: Path, filename: str) -> Path:
    """``robot/arm.urdf`` (the sagittal arm, its trunk showing ``filename``) and
    ``private/key.obj`` beside ``robot/``: the layout of issue 19 item 10."""
    (tmp_path / "private").mkdir()
    (tmp_path / "private/key.obj").write_text(f"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n# {SECRET}\n")
    (tmp_path / "robot").mkdir()
    text = ARM_URDF.read_text().replace(
        '<geometry><cylinder radius="0.05" length="0.6"/></geometry>',
        f'<geometry><mesh filename="{filename}"/></geometry>',
        1,
    )
    path = tmp_path / "robot/arm.urdf"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "filename",
    ["package://../private/key.obj", "package:///../private/key.obj", "model://../private/key.obj"],
)
def test_a_package_named_dot_dot_is_no_package(tmp_path, filename):
    path = issue_layout(tmp_path, filename)
    pf.load_robot(path)  # the kinematics read no mesh
    with pytest.raises(pf.ModelError) as info:
        pf.load_robot(path, with_visuals=True)
    message = str(info.value)
    assert f"{path}: link 'trunk': mesh {filename!r} names as its package '..'" in message
    assert SECRET not in message


def test_a_symbolic_link_named_like_a_package_is_no_package(tmp_path):
    """``robot/evil -> ..`` with a ``package.xml`` there: the URDF lies inside the folder it
    leads to, yet a link is not the URDF's own package (it could lead anywhere)."""
    path = issue_layout(tmp_path, "package://evil/private/key.obj")
    (tmp_path / "robot/package.xml").write_text("<package/>")
    (tmp_path / "package.xml").write_text("<package/>")
    (tmp_path / "robot/evil").symlink_to("..")
    with pytest.raises(pf.ModelError, match="leads to .*private/key.obj, outside the model's"):
        pf.load_robot(path, with_visuals=True)
    (tmp_path / "robot/evil").unlink()  # the real folder is the package above: allowed
    path.write_text(path.read_text().replace("package://evil/", f"package://{tmp_path.name}/"))
    robot = pf.load_robot(path, with_visuals=True)
    meshes = [g.meshPath for g in robot.visual_model.geometryObjects]
    assert any(m.endswith("private/key.obj") for m in meshes)


def test_the_folder_the_model_was_unpacked_into_is_not_its_package(tmp_path):
    """``downloads/urdf/arm.urdf`` may read ``downloads/meshes/``, not ``downloads/private/``."""
    folder = tmp_path / "downloads"
    folder.mkdir()
    path = issue_layout(folder, "../private/key.obj")
    (folder / "robot").rename(folder / "urdf")
    path = folder / "urdf/arm.urdf"
    with pytest.raises(pf.ModelError, match="outside the model's folders"):
        pf.load_robot(path, with_visuals=True)
    with pytest.raises(pf.ModelError, match="outside the model's folders"):  # as a package too
        text = path.read_text().replace("../private/key.obj", "package://downloads/private/key.obj")
        path.write_text(text)
        pf.load_robot(path, with_visuals=True)
    (folder / "meshes").mkdir()
    (folder / "meshes/key.obj").write_text((folder / "private/key.obj").read_text())
    path.write_text(path.read_text().replace("package://downloads/private/", "../meshes/"))
    robot = pf.load_robot(path, with_visuals=True)
    meshes = [Path(g.meshPath).resolve() for g in robot.visual_model.geometryObjects]
    assert folder / "meshes/key.obj" in meshes


def test_the_html_export_of_the_issue_layout_embeds_no_private_file(tmp_path, capsys):
    pytest.importorskip("meshcat")
    urdf = issue_layout(tmp_path, "package://../private/key.obj")
    config = tmp_path / "robot/c.yaml"
    config.write_text(PAPER_3LINK.read_text().replace("../urdf/sagittal_arm.urdf", str(urdf)))
    out, page = tmp_path / "run", tmp_path / "page.html"
    argv = ["run", str(config), "--out", str(out), "--no-plot", "--set", "simulation.duration=0.1"]
    assert main(argv) == 0
    capsys.readouterr()
    assert main(["view", str(out), "--html", str(page)]) == 2
    err = capsys.readouterr().err
    assert "names as its package '..', which is not a package name" in err
    assert not page.exists() and SECRET not in err


def zero_velocity_urdf(tmp_path: Path, source: Path, joint: str) -> Path:
    text = source.read_text()
    start = text.index(f'<joint name="{joint}"')
    end = text.index("</joint>", start)
    block = text[start:end]
    i = block.index('velocity="')
    j = block.index('"', i + len('velocity="'))
    path = tmp_path / source.name
    path.write_text(text[:start] + block[:i] + 'velocity="0' + block[j:] + text[end:])
    return path


def test_a_zero_velocity_limit_warns_and_takes_the_fallback(tmp_path):
    urdf = zero_velocity_urdf(tmp_path, ARM_URDF, "elbow")
    assert pf.load_robot(urdf).model.velocityLimit[2] == 0.0  # as Pinocchio reads it
    with pytest.warns(
        pf.PinfollowWarning, match=r"joint 'elbow': the URDF gives velocity=\"0\".*6.28319 rad/s"
    ):
        s = pf.load_config(PAPER_3LINK, {"model.urdf": str(urdf)})
    guard = s.controller
    assert guard.limits.velocity.tolist() == [2 * math.pi]  # the command's limit
    # the xdot bound is on again: factor * sum |J_i| v_i with v_elbow = 2 pi
    guard.reset()
    guard.step(s.q0, None, s.dt)
    with pytest.raises(pf.MeasurementError, match="xdot too fast"):
        guard.step(s.q0, np.array([50.0, 0.0]), s.dt)


def test_a_zero_velocity_limit_of_a_prismatic_joint_takes_one_metre_a_second(tmp_path):
    urdf = zero_velocity_urdf(tmp_path, PRISMATIC_URDF, "q_F")
    with pytest.warns(pf.PinfollowWarning, match=r"joint 'q_F'.*1 m/s"):
        s = pf.load_config(PAPER_1D, {"model.urdf": str(urdf)})
    assert s.controller.limits.velocity.tolist() == [1.0]


def test_a_velocity_override_replaces_the_zero_without_a_warning(tmp_path):
    urdf = zero_velocity_urdf(tmp_path, ARM_URDF, "elbow")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = pf.load_config(PAPER_3LINK, {"model.urdf": str(urdf), "limits.velocity.elbow": 2.5})
    assert s.controller.limits.velocity.tolist() == [2.5]


def test_the_cli_shows_the_zero_velocity_warning(tmp_path):
    urdf = zero_velocity_urdf(tmp_path, ARM_URDF, "hip")
    done = subprocess.run(
        [sys.executable, "-m", "pinfollow", "check", str(PAPER_3LINK), "--set", f"model.urdf={urdf}"],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0
    assert "warning: joint 'hip': the URDF gives velocity=\"0\"" in done.stderr


def textured_mesh(tmp_path: Path, texture: str) -> Path:
    """``pkg/urdf/r.urdf`` showing ``package://pkg/meshes/t.dae``: example-robot-data's
    ANYmal battery (a Collada file with one texture), its texture named ``texture``."""
    from pinfollow.models.catalog import example_robot_data_dir

    try:
        robots = example_robot_data_dir()
    except pf.ModelError as exc:
        pytest.skip(str(exc))
    dae = robots / "anymal_c_simple_description/meshes/battery.dae"
    path = mesh_model(tmp_path, "package://pkg/meshes/t.dae")
    text = dae.read_text()
    assert "<init_from>battery.jpg</init_from>" in text
    (tmp_path / "pkg/meshes/t.dae").write_text(
        text.replace("<init_from>battery.jpg</init_from>", f"<init_from>{texture}</init_from>")
    )
    (tmp_path / "pkg/meshes/t.jpg").write_bytes((dae.parent / "battery.jpg").read_bytes())
    (tmp_path / "outside/secret.jpg").write_bytes(SECRET.encode())
    return path


@pytest.mark.parametrize(
    "texture",
    ["../../outside/secret.jpg", "{tmp}/outside/secret.jpg", "link.obj", "fifo.obj"],
    ids=["climbing out", "absolute", "a symbolic link out", "a pipe"],
)
def test_a_collada_texture_outside_the_model_is_refused(tmp_path, texture):
    """Pinocchio's viewer embeds a ``.dae``'s textures (``library_images``) in the page as
    base64, from any path the file names: they are checked as the meshes are."""
    path = textured_mesh(tmp_path, texture.format(tmp=tmp_path))
    with pytest.raises(pf.ModelError) as info:
        pf.load_robot(path, with_visuals=True)
    message = str(info.value)
    assert f"{path}: link 'a': mesh 'package://pkg/meshes/t.dae': texture " in message
    assert "outside the model's folders" in message or "not a regular file" in message
    assert SECRET not in message


def test_a_collada_texture_inside_the_model_loads(tmp_path):
    path = textured_mesh(tmp_path, "t.jpg")
    robot = pf.load_robot(path, with_visuals=True)
    assert robot.visual_model.geometryObjects[0].meshPath.endswith("t.dae")
