"""Independent check of the models: Pinocchio's frame positions against yourdfpy's FK.

yourdfpy parses the same URDF files with its own code and orders joints differently, so
configurations are mapped by joint name. For composed models (attachments), the device's
pose is composed by hand: base placement x parent link pose x placement x device FK.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

yourdfpy = pytest.importorskip("yourdfpy", reason="the independent FK check needs yourdfpy")

import pinfollow as pf  # noqa: E402
from pinfollow.models.robot import BUNDLED_URDF_DIR, Robot, load_robot  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
N_SAMPLES = 5


def _yourdfpy(path: Path) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)


def _random_q(robot: Robot, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, float]]:
    """A random configuration within limits, and every joint's value by name (locked ones too)."""
    model = robot.model
    q = pin.neutral(model)
    values: dict[str, float] = {name: float(v[0]) for name, v in robot.locked.items()}
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        assert joint.nq == 1, "these models have one-coordinate joints only"
        lo = model.lowerPositionLimit[joint.idx_q]
        hi = model.upperPositionLimit[joint.idx_q]
        lo, hi = max(lo, -np.pi), min(hi, np.pi)
        q[joint.idx_q] = rng.uniform(lo, hi)
        values[str(model.names[jid])] = float(q[joint.idx_q])
    return q, values


def _pin_position(robot: Robot, q: np.ndarray, frame: str) -> np.ndarray:
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(frame, pin.FrameType.BODY)].translation.copy()


def _cfg(urdf: yourdfpy.URDF, values: dict[str, float], prefix: str = "") -> dict[str, float]:
    cfg = {}
    for name in urdf.actuated_joint_names:
        cfg[name] = values.get(prefix + name, 0.0)
    return cfg


def _yourdfpy_position(robot: Robot, values: dict[str, float], frame: str) -> np.ndarray:
    """World position of link ``frame`` computed with yourdfpy alone (plus the placements)."""
    main = _yourdfpy(robot.urdf_path)
    main.update_cfg(_cfg(main, values))
    base = robot.base_placement.homogeneous
    for device in robot.devices:
        att = device.attachment
        if att.prefix and frame.startswith(att.prefix):
            dev = _yourdfpy(device.urdf_path)
            dev.update_cfg(_cfg(dev, values, att.prefix))
            parent = main.get_transform(att.parent_frame, main.base_link)
            local = dev.get_transform(frame[len(att.prefix) :], dev.base_link)
            return (base @ parent @ att.placement.homogeneous @ local)[:3, 3]
    return (base @ main.get_transform(frame, main.base_link))[:3, 3]


BUNDLED = sorted(p.name for p in BUNDLED_URDF_DIR.glob("*.urdf"))


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_models_every_link(name: str) -> None:
    robot = load_robot(BUNDLED_URDF_DIR / name)
    links = [str(f.name) for f in robot.model.frames if f.type == pin.FrameType.BODY]
    rng = np.random.default_rng(0)
    for _ in range(N_SAMPLES):
        q, values = _random_q(robot, rng)
        for link in links:
            np.testing.assert_allclose(
                _pin_position(robot, q, link), _yourdfpy_position(robot, values, link), atol=1e-9
            )


@pytest.mark.parametrize(
    "spec,frame",
    [
        ("example-robot-data:ur5", "tool0"),
        ("example-robot-data:z1", "gripperStator"),
        ("example-robot-data:panda", "panda_hand"),
    ],
)
def test_example_robot_data_models(spec: str, frame: str) -> None:
    robot = load_robot(spec)
    rng = np.random.default_rng(1)
    for _ in range(N_SAMPLES):
        q, values = _random_q(robot, rng)
        np.testing.assert_allclose(
            _pin_position(robot, q, frame), _yourdfpy_position(robot, values, frame), atol=1e-9
        )


CONFIG_FILES = [
    "human_prosthetic_elbow.yaml",
    "human_prosthesis_attached.yaml",
    "human_supernumerary_arm.yaml",
    "ur5_base_leader.yaml",
]


@pytest.mark.parametrize("config", CONFIG_FILES)
def test_config_task_frame(config: str) -> None:
    """The task frame of each wearable config (placed, composed, reduced) matches yourdfpy."""
    scenario = pf.load_config(CONFIGS / config)
    robot = scenario.robot
    frame = scenario.task.frame
    rng = np.random.default_rng(2)
    for _ in range(N_SAMPLES):
        q, values = _random_q(robot, rng)
        np.testing.assert_allclose(
            _pin_position(robot, q, frame), _yourdfpy_position(robot, values, frame), atol=1e-9
        )


def test_composition_is_not_trivially_equal() -> None:
    """The check can fail: a wrong attachment placement is caught."""
    scenario = pf.load_config(CONFIGS / "human_prosthesis_attached.yaml")
    robot = scenario.robot
    q, values = _random_q(robot, np.random.default_rng(3))
    att = robot.devices[0].attachment
    shifted = type(att)(
        urdf=att.urdf,
        parent_frame=att.parent_frame,
        placement=att.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.01])),
        prefix=att.prefix,
    )
    wrong = Robot(
        model=robot.model,
        urdf_path=robot.urdf_path,
        locked=robot.locked,
        base_placement=robot.base_placement,
        devices=[type(robot.devices[0])(attachment=shifted, urdf_path=robot.devices[0].urdf_path)],
    )
    err = np.linalg.norm(
        _pin_position(robot, q, "prosthesis_palm")
        - _yourdfpy_position(wrong, values, "prosthesis_palm")
    )
    assert err == pytest.approx(0.01, abs=1e-9)
