"""Bad model input: each case raises a clear error naming the file and the problem.

Some cases Pinocchio rejects itself (malformed XML, unknown joint type, no root link);
others it accepts silently (a zero axis, a link with two parent joints), and pinfollow
detects them.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pinocchio as pin
import pytest

from pinfollow.errors import ModelError, UnknownFrameError, UnknownJointError
from pinfollow.models.attach import Attachment
from pinfollow.models.robot import BUNDLED_URDF_DIR, load_robot

ROOT = Path(__file__).resolve().parents[2]

TEMPLATE = """<robot name="r">
  <link name="a"/>
  <link name="b"/>
  {c_link}
  <joint name="j1" type="{j1_type}">
    <parent link="a"/><child link="b"/><axis xyz="{axis}"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  {extra}
</robot>
"""


def _write(tmp_path: Path, name: str, **kw: str) -> Path:
    values = {"c_link": '<link name="c"/>', "j1_type": "revolute", "axis": "1 0 0", "extra": ""}
    values.update(kw)
    path = tmp_path / f"{name}.urdf"
    path.write_text(TEMPLATE.format(**values))
    return path


def test_template_is_valid(tmp_path) -> None:
    assert load_robot(_write(tmp_path, "ok"), with_visuals=True).model.nq == 2


def test_missing_file(tmp_path) -> None:
    with pytest.raises(ModelError, match=r"nope.urdf: URDF file not found"):
        load_robot(tmp_path / "nope.urdf")


def test_a_model_not_found_shows_where_it_was_looked_for_and_what_can_be_named(tmp_path):
    (tmp_path / "configs").mkdir()
    with pytest.raises(ModelError) as info:
        load_robot("../urdf/sagital_arm.urdf", base_dir=tmp_path / "configs")
    message = str(info.value)
    assert message.startswith("../urdf/sagital_arm.urdf: URDF file not found (looked for ")
    assert f"(looked for {tmp_path.resolve() / 'urdf' / 'sagital_arm.urdf'})" in message  # resolved
    assert "Did you mean 'sagittal_arm'" in message
    assert "example-robot-data:NAME with NAME one of human, ur3, ur5" in message
    with pytest.raises(ModelError, match="Did you mean 'example-robot-data:ur5'"):
        load_robot("ur6.urdf", base_dir=tmp_path)


def test_malformed_xml(tmp_path) -> None:
    path = tmp_path / "malformed.urdf"
    path.write_text(TEMPLATE.format(c_link="", j1_type="revolute", axis="1 0 0", extra="")[:-30])
    with pytest.raises(ModelError, match=r"malformed.urdf: not well-formed XML: .*\(line \d+"):
        load_robot(path)


def test_unknown_joint_type(tmp_path) -> None:
    path = _write(tmp_path, "twisty", j1_type="twisty")
    with pytest.raises(
        ModelError, match=r"twisty.urdf: .*Joint \[j1\] has no known type \[twisty\]"
    ):
        load_robot(path)


def test_joint_loop_without_root(tmp_path) -> None:
    loop = '<joint name="j3" type="fixed"><parent link="c"/><child link="a"/></joint>'
    path = _write(tmp_path, "loop", extra=loop)
    with pytest.raises(
        ModelError, match=r"loop.urdf: the joints 'j1' .*'j2' .*'j3' .* form a cycle"
    ):
        load_robot(path)


def test_closed_loop_pinocchio_accepts_silently(tmp_path) -> None:
    second_parent = '<joint name="j3" type="fixed"><parent link="a"/><child link="c"/></joint>'
    path = _write(tmp_path, "closed", extra=second_parent)
    pin.buildModelFromUrdf(str(path))  # Pinocchio alone says nothing
    with pytest.raises(
        ModelError, match=r"closed.urdf: link 'c' is the child of 2 joints \('j2', 'j3'\)"
    ):
        load_robot(path)


@pytest.mark.parametrize("kind", ["revolute", "prismatic", "continuous"])
def test_zero_axis(tmp_path, kind: str) -> None:
    path = _write(tmp_path, f"zero_{kind}", j1_type=kind, axis="0 0 0")
    pin.buildModelFromUrdf(str(path))  # Pinocchio alone builds a joint that never moves
    with pytest.raises(
        ModelError, match=rf"zero_{kind}.urdf: joint 'j1' \({kind}\) has a zero axis"
    ):
        load_robot(path)


def test_missing_mesh_with_visuals(tmp_path) -> None:
    c_link = '<link name="c"><visual><geometry><mesh filename="package://nope/x.stl"/></geometry></visual></link>'
    path = _write(tmp_path, "mesh", c_link=c_link)
    assert load_robot(path).model.nq == 2  # kinematics alone do not need meshes
    with pytest.raises(
        ModelError, match=r"mesh.urdf: cannot build the visual model: .*package://nope/x.stl"
    ):
        load_robot(path, with_visuals=True)


def test_attach_parent_frame_missing() -> None:
    att = Attachment(
        urdf=str(BUNDLED_URDF_DIR / "transhumeral_prosthesis.urdf"), parent_frame="arm"
    )
    with pytest.raises(UnknownFrameError, match="unknown frame 'arm'"):
        load_robot("sagittal_arm", attach=[att])


def test_attach_clashing_names() -> None:
    att = Attachment(
        urdf=str(BUNDLED_URDF_DIR / "transhumeral_prosthesis.urdf"), parent_frame="universe"
    )
    with pytest.raises(
        ModelError,
        match=r"transhumeral_prosthesis.urdf: attaching it .* would duplicate the names elbow",
    ):
        load_robot("transhumeral_prosthesis", attach=[att])


def test_attach_broken_device_names_the_device(tmp_path) -> None:
    bad = _write(tmp_path, "device", axis="0 0 0")
    with pytest.raises(ModelError, match=r"device.urdf: joint 'j1'"):
        load_robot("sagittal_arm", attach=[Attachment(urdf=str(bad), parent_frame="universe")])


def test_locked_unknown_joint() -> None:
    with pytest.raises(UnknownJointError, match=r"unknown joint 'elbo'.*Did you mean 'elbow'"):
        load_robot("sagittal_arm", locked={"elbo": 0.0})


def test_cli_check_explains_a_bad_urdf(tmp_path) -> None:
    urdf = _write(tmp_path, "zero", axis="0 0 0")
    config = tmp_path / "c.yaml"
    config.write_text(
        "model: {urdf: zero.urdf}\npartition: {leader: [j1], follower: [j2]}\n"
        "task: {frame: c, axes: [x, y], targets: [[0, 0]]}\n"
    )
    proc = subprocess.run(
        [sys.executable, "-m", "pinfollow", "check", str(config)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": ""},
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert f"{config}: model.urdf: {urdf}: joint 'j1' (revolute) has a zero axis" in proc.stderr


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        (
            '<link name="lonely"/>',
            "2 root links (a, lonely), links that are no joint's child; lonely is in no joint",
        ),
        (
            '<link name="x"/><link name="y"/>'
            '<joint name="k" type="fixed"><parent link="x"/><child link="y"/></joint>',
            "2 root links (a, x), links that are no joint's child. A URDF is one tree",
        ),
    ],
    ids=["an isolated link", "a second tree"],
)
def test_two_roots_are_named_not_called_a_loop(tmp_path, extra: str, says: str) -> None:
    path = _write(tmp_path, "roots", extra=extra)
    with pytest.raises(ModelError) as info:
        load_robot(path)
    assert says in str(info.value) and "loop" not in str(info.value)


def test_a_joint_naming_an_undeclared_link_is_named(tmp_path) -> None:
    path = _write(tmp_path, "undeclared", c_link="")  # j2's child 'c' is declared nowhere
    with pytest.raises(ModelError) as info:
        load_robot(path)
    message = str(info.value)
    assert (
        "joint 'j2' (line 9) names the child link 'c', which the URDF does not declare" in message
    )
    assert "loop" not in message


@pytest.mark.parametrize(
    ("origin", "says"),
    [
        ('xyz="1e300 0 0"', "lies 1e+300 m from its parent link"),
        ('xyz="0 0 1001"', "lies 1e+03 m from its parent link"),
        ('xyz="0 nan 0"', "origin xyz='0 nan 0' is not finite"),
        ('xyz="0 0 0" rpy="inf 0 0"', "origin rpy='inf 0 0' is not finite"),
        ('xyz="0 0"', "origin xyz='0 0' is not 3 numbers"),
    ],
)
def test_a_joint_origin_out_of_any_robot_is_refused(tmp_path, origin: str, says: str) -> None:
    text = (
        _write(tmp_path, "ok")
        .read_text()
        .replace('<parent link="b"/>', f'<origin {origin}/><parent link="b"/>')
    )
    path = tmp_path / "far.urdf"
    path.write_text(text)
    with pytest.raises(ModelError, match="far.urdf: joint 'j2' ") as info:
        load_robot(path)
    assert says in str(info.value)


def test_a_joint_at_a_kilometre_is_still_read(tmp_path) -> None:
    text = (
        _write(tmp_path, "ok")
        .read_text()
        .replace('<parent link="b"/>', '<origin xyz="1000 -1e3 0.5"/><parent link="b"/>')
    )
    path = tmp_path / "km.urdf"
    path.write_text(text)
    assert load_robot(path).model.jointPlacements[2].translation[0] == 1000.0


def test_a_100_kB_joint_name_is_cut_in_messages(tmp_path) -> None:
    name = "j" * 100_000
    path = _write(tmp_path, "long", j1_type="revolute", axis="0 0 0")
    path.write_text(path.read_text().replace('name="j1"', f'name="{name}"'))
    with pytest.raises(ModelError) as info:
        load_robot(path)
    message = str(info.value)
    assert len(message) < 1000
    assert f"joint '{'j' * 80}...' (100,000 characters) (revolute) has a zero axis" in message


@pytest.mark.parametrize("xyz", [[1e300, 0, 0], [0, -1001, 0]])
def test_a_base_placement_beyond_a_kilometre_is_refused(xyz) -> None:
    import pinfollow as pf

    config = ROOT / "configs" / "paper_3link.yaml"
    with pytest.raises(
        pf.ConfigError, match=r"model.base_placement.xyz: expected offsets within 1000 m"
    ):
        pf.load_config(config, {"model.base_placement": {"xyz": xyz}})
    s = pf.load_config(config, {"model.base_placement": {"xyz": [0, 0, 1000]}})
    assert s.config["model"]["base_placement"]["xyz"] == [0.0, 0.0, 1000.0]
