"""Named models, example-robot-data, base placement and attachments."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pinfollow as pf
from pinfollow.cli import main
from pinfollow.errors import ConfigError, ModelError, UnknownFrameError
from pinfollow.models.attach import Attachment, parse_attachments
from pinfollow.models.catalog import (
    ENV_EXAMPLE_ROBOT_DATA,
    EXAMPLE_ROBOT_DATA_MODELS,
    example_robot_data_dir,
    list_models,
    resolve_named_model,
)
from pinfollow.models.placement import parse_placement, place_base
from pinfollow.models.robot import BUNDLED_URDF_DIR, load_robot

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
PROSTHESIS = BUNDLED_URDF_DIR / "transhumeral_prosthesis.urdf"
Z_UP = parse_placement({"xyz": [0.0, 0.0, 1.05], "rpy": [np.pi / 2, 0.0, 0.0]})


def _position(robot, frame: str, q=None) -> np.ndarray:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.neutral() if q is None else q)
    return data.oMf[robot.model.getFrameId(frame, pin.FrameType.BODY)].translation


def test_example_robot_data_dir_found_from_metadata(monkeypatch) -> None:
    monkeypatch.delenv(ENV_EXAMPLE_ROBOT_DATA, raising=False)
    root = example_robot_data_dir()
    assert root.name == "robots"
    assert (root / EXAMPLE_ROBOT_DATA_MODELS["ur5"]).is_file()


def test_the_usual_layout_is_the_folder_the_distribution_lists(monkeypatch) -> None:
    """The quick look beside the installed packages finds what the file-list scan finds."""
    from pinfollow.models import catalog as models

    monkeypatch.delenv(ENV_EXAMPLE_ROBOT_DATA, raising=False)
    models._installed_robots_dir.cache_clear()
    quick = models._installed_robots_dir()
    assert models._CMEEL_PREFIX in quick.parts  # the quick look found it (pip's layout)
    monkeypatch.setattr(models, "_CMEEL_PREFIX", "no-such-prefix-folder")
    models._installed_robots_dir.cache_clear()
    try:
        scanned = models._installed_robots_dir()
    finally:
        models._installed_robots_dir.cache_clear()
    assert quick == scanned
    assert (quick / EXAMPLE_ROBOT_DATA_MODELS["human"]).is_file()


def test_every_named_example_robot_data_model_loads() -> None:
    for name in EXAMPLE_ROBOT_DATA_MODELS:
        robot = load_robot(f"example-robot-data:{name}")
        assert robot.model.nq > 0, name


def test_human_has_36_revolute_joints() -> None:
    robot = load_robot("example-robot-data:human")
    assert robot.model.njoints - 1 == 36
    assert all(j.shortname().startswith("JointModelR") for j in robot.model.joints[1:])


def test_env_override_wins(monkeypatch, tmp_path) -> None:
    robots = tmp_path / "robots"
    (robots / "ur_description" / "urdf").mkdir(parents=True)
    src = example_robot_data_dir() / EXAMPLE_ROBOT_DATA_MODELS["ur5"]
    shutil.copy(src, robots / "ur_description" / "urdf" / src.name)
    monkeypatch.setenv(ENV_EXAMPLE_ROBOT_DATA, str(robots))
    assert (
        resolve_named_model("example-robot-data:ur5")
        == (robots / EXAMPLE_ROBOT_DATA_MODELS["ur5"]).resolve()
    )


def test_env_override_must_be_a_folder(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv(ENV_EXAMPLE_ROBOT_DATA, str(tmp_path / "nope"))
    with pytest.raises(ModelError, match=ENV_EXAMPLE_ROBOT_DATA):
        resolve_named_model("example-robot-data:ur5")


def test_unknown_name_lists_known_names() -> None:
    with pytest.raises(ModelError, match=r"Did you mean 'ur5'.*Known names: human, ur3, ur5"):
        load_robot("example-robot-data:ur6")


def test_unknown_source() -> None:
    with pytest.raises(ModelError, match="unknown model source 'robot-data'"):
        load_robot("robot-data:ur5")


def test_list_models_has_bundled_and_example_robot_data() -> None:
    specs = {m.spec: m for m in list_models()}
    assert "bundled:transhumeral_prosthesis" in specs
    assert "example-robot-data:human" in specs
    assert all(m.path is not None and m.path.is_file() for m in specs.values())


def test_cli_models(capsys) -> None:
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "example-robot-data:z1" in out and "bundled:sagittal_arm" in out


@pytest.mark.parametrize(
    "spec", ["example-robot-data:ur5", "example-robot-data:human", "example-robot-data:z1"]
)
def test_package_meshes_resolve(spec: str) -> None:
    robot = load_robot(spec, with_visuals=True)
    assert robot.visual_model.ngeoms > 0
    assert all(Path(g.meshPath).is_file() for g in robot.visual_model.geometryObjects if g.meshPath)


def test_base_placement_stands_the_human_up() -> None:
    robot = load_robot("example-robot-data:human", base_placement=Z_UP)
    head, pelvis, foot = (
        _position(robot, f) for f in ("middle_head", "middle_pelvis", "right_foot")
    )
    np.testing.assert_allclose(pelvis, [0.0, 0.0, 1.05], atol=1e-12)
    assert head[2] > pelvis[2] + 0.4 > foot[2] + 0.4
    # ISB +z is the body's right: in the Z-up world the right side is -y.
    assert _position(robot, "right_hand")[1] < -0.15


def test_place_base_moves_every_frame_and_geometry() -> None:
    robot = load_robot("example-robot-data:ur5", with_visuals=True)
    model, visual = robot.model, robot.visual_model
    q = pin.randomConfiguration(model)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    before = [data.oMf[i].copy() for i in range(model.nframes)]
    gdata = pin.GeometryData(visual)
    pin.updateGeometryPlacements(model, data, visual, gdata)
    gbefore = [gdata.oMg[i].copy() for i in range(visual.ngeoms)]
    M = parse_placement({"xyz": [0.1, -0.2, 0.3], "rpy": [0.3, -0.2, 1.0]})
    place_base(model, M, visual)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    gdata = pin.GeometryData(visual)
    pin.updateGeometryPlacements(model, data, visual, gdata)
    for i in range(1, model.nframes):
        np.testing.assert_allclose(data.oMf[i].homogeneous, (M * before[i]).homogeneous, atol=1e-12)
    for i in range(visual.ngeoms):
        np.testing.assert_allclose(
            gdata.oMg[i].homogeneous, (M * gbefore[i]).homogeneous, atol=1e-12
        )


def test_placement_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"model.base_placement.rpy: expected a list of 3"):
        parse_placement({"rpy": [1, 2]}, "model.base_placement")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) xzy"):
        parse_placement({"xzy": [0, 0, 0]}, "model.base_placement")


def test_prosthesis_has_its_own_limits_and_mass() -> None:
    robot = load_robot(PROSTHESIS)
    model = robot.model
    assert robot.joint_names == ["elbow"]
    assert model.upperPositionLimit[0] == pytest.approx(2.4)
    assert model.velocityLimit[0] == pytest.approx(2.5)
    assert model.effortLimit[0] == pytest.approx(12.0)
    assert sum(model.inertias[i].mass for i in range(model.njoints)) == pytest.approx(1.35)
    # Flexion moves the palm forward (+x): at 90 degrees it is level with the elbow.
    palm = _position(robot, "palm", np.array([np.pi / 2]))
    np.testing.assert_allclose(palm, [0.34, 0.0, -0.176], atol=1e-12)


def _attached(*attachments: Attachment, locked=None):
    return load_robot(
        "example-robot-data:human", base_placement=Z_UP, attach=attachments, locked=locked
    )


def test_attach_puts_the_device_elbow_where_the_human_elbow_was() -> None:
    att = parse_attachments(
        [
            {
                "urdf": str(PROSTHESIS),
                "parent_frame": "right_upperarm",
                "placement": {"xyz": [0, -0.1, 0], "rpy": [-np.pi / 2, 0, 0]},
                "prefix": "p_",
            }
        ]
    )
    robot = _attached(*att)
    assert robot.model.nq == 37
    assert robot.model.existJointName("p_elbow")
    np.testing.assert_allclose(
        _position(robot, "p_forearm"), _position(robot, "right_lowerarm_virtual"), atol=1e-12
    )
    # Mass of the device is in the composed model.
    jid = robot.model.getJointId("p_elbow")
    assert robot.model.inertias[jid].mass == pytest.approx(0.55 + 0.45)


def test_attach_with_visuals_appends_geometry() -> None:
    att = Attachment(urdf=str(PROSTHESIS), parent_frame="right_upperarm", prefix="p_")
    plain = load_robot("example-robot-data:human", with_visuals=True)
    robot = load_robot("example-robot-data:human", with_visuals=True, attach=[att])
    assert robot.visual_model.ngeoms == plain.visual_model.ngeoms + 4
    assert any(g.name.startswith("p_") for g in robot.visual_model.geometryObjects)


def test_joint_indices_by_name_after_composition() -> None:
    scenario = pf.load_config(CONFIGS / "human_prosthesis_attached.yaml")
    model = scenario.robot.model
    follower = scenario.partition.follower_names
    assert follower == ["prosthesis_elbow"]
    jid = model.getJointId("prosthesis_elbow")
    assert model.names[jid] == "prosthesis_elbow"
    assert not model.existJointName("right_elbow_Z")  # locked away


def test_attach_unknown_parent_frame() -> None:
    with pytest.raises(
        UnknownFrameError, match=r"unknown frame 'right_upper_arm'.*Did you mean 'right_upperarm'"
    ):
        _attached(Attachment(urdf=str(PROSTHESIS), parent_frame="right_upper_arm"))


def test_two_attachments_with_clashing_names() -> None:
    att = Attachment(urdf=str(PROSTHESIS), parent_frame="right_upperarm", prefix="p_")
    with pytest.raises(
        ModelError,
        match=r"transhumeral_prosthesis.urdf: attaching it \(prefix 'p_'\) would duplicate the names p_elbow",
    ):
        _attached(att, att)
    # Different prefixes coexist.
    other = Attachment(urdf=str(PROSTHESIS), parent_frame="left_upperarm", prefix="q_")
    assert _attached(att, other).model.nq == 38


def test_attach_config_errors_name_the_key() -> None:
    with pytest.raises(
        ConfigError, match=r"model.attach\[0\].parent_frame: expected a non-empty string"
    ):
        parse_attachments([{"urdf": "x.urdf"}])
    with pytest.raises(ConfigError, match=r"model.attach\[0\]: unknown key\(s\) frame"):
        parse_attachments([{"urdf": "x.urdf", "parent_frame": "a", "frame": "b"}])
    with pytest.raises(ConfigError, match=r"model.attach: expected a list"):
        parse_attachments({"urdf": "x.urdf"})


def test_config_attach_error_is_located(tmp_path) -> None:
    text = (CONFIGS / "human_prosthesis_attached.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        text.replace("parent_frame: right_upperarm", "parent_frame: right_uperarm").replace(
            "../urdf/transhumeral_prosthesis.urdf", str(PROSTHESIS)
        )
    )
    with pytest.raises(ConfigError, match=r"bad.yaml: model.attach: unknown frame 'right_uperarm'"):
        pf.load_config(bad)


def test_duplicate_frame_names_are_made_unique() -> None:
    robot = load_robot("example-robot-data:z1")
    names = robot.frame_names
    assert len(names) == len(set(names))
    assert "gripperStator" in names and "gripperStator_joint" in names
