"""MJCF models through MuJoCo's compiler: forward kinematics against MuJoCo's own, every gap.

Each test writes its MJCF (root placement, ``<frame>``, default classes, degrees, sites,
joint anchors and references, includes) and compares every body and site with
``mj_kinematics`` at random postures, MuJoCo's ``qpos`` set directly (hinges and slides
by name, ball and free quaternions reordered).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pinfollow.errors import ModelError, PinfollowWarning

mujoco = pytest.importorskip("mujoco", reason="needs the biomech extra (mujoco)")

from pinfollow.models.coupling import random_configurations  # noqa: E402
from pinfollow.models.mjcf import kinematics_error, load_mjcf  # noqa: E402

#: Every gap of Pinocchio's own MJCF parser at once (LABS.md, "MJCF in Pinocchio").
FEATURES = """<mujoco model="features">
  <compiler angle="degree"/>
  <default>
    <joint range="-90 90" limited="true"/>
    <default class="arm">
      <joint axis="0 1 0" range="-45 120"/>
      <geom type="capsule" size="0.02"/>
    </default>
  </default>
  <worldbody>
    <body name="base" pos="0.3 -0.2 1.0" euler="0 0 30">
      <geom type="box" size="0.1 0.1 0.1"/>
      <site name="base_marker" pos="0.05 0 0.1"/>
      <frame pos="0 0 0.1" euler="10 0 0">
        <body name="upper" pos="0 0 0.05" childclass="arm">
          <joint name="shoulder_z" class="main" axis="0 0 1"/>
          <joint name="shoulder_x" axis="1 0 0" pos="0 0.01 0.02" ref="10"/>
          <geom fromto="0 0 0 0 0 0.3"/>
          <site name="upper" pos="0 0 0.15"/>
          <body name="fore" pos="0 0 0.3" xyaxes="0 1 0 -1 0 0">
            <joint name="elbow" pos="0.01 0 0"/>
            <geom fromto="0 0 0 0 0 0.25"/>
            <site name="hand" pos="0 0.02 0.25" zaxis="1 1 0"/>
            <body name="slider" pos="0 0 0.25">
              <joint name="slide" type="slide" axis="1 1 0" range="-0.1 0.1" ref="0.02"/>
              <geom type="sphere" size="0.02"/>
              <body name="tip" pos="0.05 0 0" axisangle="0 1 1 40">
                <joint name="ball" type="ball" limited="false"/>
                <geom type="ellipsoid" size="0.01 0.02 0.03"/>
                <site name="tip_end" pos="0 0 0.04"/>
              </body>
            </body>
          </body>
        </body>
      </frame>
    </body>
    <body name="floating" pos="1 0 0">
      <freejoint name="free"/>
      <geom type="sphere" size="0.05"/>
      <site name="floating_site" pos="0 0.1 0"/>
    </body>
  </worldbody>
</mujoco>
"""

#: A planar 4-link arm whose wrist follows the elbow: wrist - 0.1 = 0.2 + 0.5 (elbow - 0.3).
COUPLED = """<mujoco model="coupled">
  <compiler angle="radian"/>
  <worldbody>
    <body name="l1" pos="0 0 0.2">
      <joint name="hip" axis="0 -1 0" range="-2 2"/><geom type="sphere" size="0.03"/>
      <body name="l2" pos="0 0 0.6">
        <joint name="shoulder" axis="0 -1 0" range="-3 3"/><geom type="sphere" size="0.03"/>
        <body name="l3" pos="0 0 0.3">
          <joint name="elbow" axis="0 -1 0" range="-2 2" ref="0.3"/><geom type="sphere" size="0.03"/>
          <body name="l4" pos="0 0 0.25">
            <joint name="wrist" axis="0 -1 0" range="-0.5 0.6" ref="0.1"/><geom type="sphere" size="0.03"/>
            <site name="hand" pos="0 0 0.1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="wrist_rhythm" joint1="wrist" joint2="elbow" polycoef="{polycoef}"/>
  </equality>
</mujoco>
"""


def write(tmp_path: Path, text: str, name: str = "model.xml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def pinocchio_q(model: pin.Model, mj, qpos: np.ndarray, names: dict[str, str]) -> np.ndarray:
    """Pinocchio's configuration for MuJoCo's ``qpos`` (uncoupled model), by joint name."""
    q = pin.neutral(model)
    for j in range(mj.njnt):
        name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j)
        joint = model.joints[model.getJointId(names.get(name, name))]
        adr, kind = int(mj.jnt_qposadr[j]), int(mj.jnt_type[j])
        if kind in (2, 3):  # slide, hinge: MuJoCo's qpos is the coordinate
            q[joint.idx_q] = qpos[adr]
        elif kind == 1:  # ball: w x y z -> x y z w
            q[joint.idx_q : joint.idx_q + 4] = [*qpos[adr + 1 : adr + 4], qpos[adr]]
        else:  # free
            q[joint.idx_q : joint.idx_q + 7] = [
                *qpos[adr : adr + 3],
                *qpos[adr + 4 : adr + 7],
                qpos[adr + 3],
            ]
    return q


def random_qpos(mj, rng: np.random.Generator) -> np.ndarray:
    """A random ``qpos`` inside MuJoCo's ranges, quaternions of unit norm."""
    qpos = np.array(mj.qpos0, dtype=float)
    for j in range(mj.njnt):
        adr, kind = int(mj.jnt_qposadr[j]), int(mj.jnt_type[j])
        if kind in (2, 3):
            lo, hi = mj.jnt_range[j] if mj.jnt_limited[j] else (-math.pi, math.pi)
            qpos[adr] = rng.uniform(lo, hi)
        else:
            start = adr + (3 if kind == 0 else 0)
            if kind == 0:
                qpos[adr : adr + 3] = rng.uniform(-1, 1, 3)
            quat = rng.normal(size=4)
            qpos[start : start + 4] = quat / np.linalg.norm(quat)
    return qpos


def largest_error(
    model: pin.Model, mj, qpos: np.ndarray, q: np.ndarray, sites: dict[str, str]
) -> float:
    """Largest difference of body positions, body orientations and site positions [m, 1]."""
    data = mujoco.MjData(mj)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(mj, data)
    pdata = model.createData()
    pin.framesForwardKinematics(model, pdata, q)
    worst = 0.0
    for b in range(1, mj.nbody):
        M = pdata.oMf[
            model.getFrameId(mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, b), pin.FrameType.BODY)
        ]
        worst = max(worst, np.abs(M.translation - data.xpos[b]).max())
        worst = max(worst, np.abs(M.rotation - data.xmat[b].reshape(3, 3)).max())
    for s in range(mj.nsite):
        frame = sites[mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_SITE, s)]
        worst = max(
            worst, np.abs(pdata.oMf[model.getFrameId(frame)].translation - data.site_xpos[s]).max()
        )
    return float(worst)


def test_every_body_and_site_matches_mujoco_at_random_postures(tmp_path):
    loaded = load_mjcf(write(tmp_path, FEATURES))
    mj, built = loaded.compiled.mj, loaded.built
    rng = np.random.default_rng(7)
    errors = [
        largest_error(
            built.model,
            mj,
            qpos,
            pinocchio_q(built.model, mj, qpos, built.joint_names),
            built.site_frames,
        )
        for qpos in (random_qpos(mj, rng) for _ in range(50))
    ]
    assert max(errors) <= 1e-9
    # each joint of a body is a joint of its own (Pinocchio's parser merges them)
    assert {"shoulder_z", "shoulder_x", "elbow", "slide", "ball", "free"} <= set(built.model.names)
    assert built.model.nq == 1 + 1 + 1 + 1 + 4 + 7


def test_root_placement_frame_and_orientations_are_kept(tmp_path):
    """The jointless root body's pos (Pinocchio's parser drops it), the <frame>, euler/xyaxes."""
    built = load_mjcf(write(tmp_path, FEATURES)).built
    data = built.model.createData()
    q = pin.neutral(built.model)
    q[built.model.joints[built.model.getJointId("shoulder_x")].idx_q] = math.radians(10)  # its ref
    pin.framesForwardKinematics(built.model, data, q)
    base = data.oMf[built.model.getFrameId("base", pin.FrameType.BODY)]
    np.testing.assert_allclose(base.translation, [0.3, -0.2, 1.0], atol=1e-15)
    np.testing.assert_allclose(
        base.rotation, pin.rpy.rpyToMatrix(0, 0, math.radians(30)), atol=1e-15
    )
    upper = data.oMf[built.model.getFrameId("upper", pin.FrameType.BODY)]
    inside = pin.SE3(pin.rpy.rpyToMatrix(math.radians(10), 0, 0), np.array([0, 0, 0.1]))
    expect = base * inside * pin.SE3(np.eye(3), np.array([0, 0, 0.05]))
    np.testing.assert_allclose(upper.translation, expect.translation, atol=1e-15)


def test_degrees_and_default_classes_give_the_limits(tmp_path):
    model = load_mjcf(write(tmp_path, FEATURES)).built.model

    def limits(name):
        i = model.joints[model.getJointId(name)].idx_q
        return model.lowerPositionLimit[i], model.upperPositionLimit[i]

    assert limits("shoulder_z") == pytest.approx((-math.pi / 2, math.pi / 2), abs=1e-15)  # main
    assert limits("elbow") == pytest.approx(
        (math.radians(-45), math.radians(120)), abs=1e-15
    )  # arm
    assert limits("slide") == pytest.approx((-0.1, 0.1), abs=1e-15)  # lengths are not angles


def test_sites_are_frames_and_a_site_named_like_a_body_gets_a_suffix(tmp_path):
    built = load_mjcf(write(tmp_path, FEATURES)).built
    assert built.site_frames == {
        "base_marker": "base_marker",
        "upper": "upper_site",
        "hand": "hand",
        "tip_end": "tip_end",
        "floating_site": "floating_site",
    }
    for frame in built.site_frames.values():
        assert built.model.frames[built.model.getFrameId(frame)].type == pin.FrameType.OP_FRAME


def test_an_include_is_flattened_by_mujoco(tmp_path):
    (tmp_path / "parts").mkdir()
    part = (
        '<mujocoinclude><body name="b" pos="0 0 1"><joint name="j" axis="1 0 0"/>'
        '<geom size="0.1"/><site name="s" pos="0 0.2 0"/></body></mujocoinclude>'
    )
    write(tmp_path / "parts", part, "arm.xml")
    main = write(
        tmp_path, '<mujoco><worldbody><include file="parts/arm.xml"/></worldbody></mujoco>'
    )
    loaded = load_mjcf(main)
    model = loaded.built.model
    assert model.names[1] == "j"
    err, _ = kinematics_error(
        loaded.compiled.mj, loaded.built, model, random_configurations(model, 10)
    )
    assert err <= 1e-9


def test_a_missing_include_names_the_file(tmp_path):
    main = write(
        tmp_path, '<mujoco><worldbody><include file="parts/arm.xml"/></worldbody></mujoco>'
    )
    with pytest.raises(ModelError, match=r"model\.xml: MuJoCo cannot read this MJCF: .*arm\.xml"):
        load_mjcf(main)


def test_an_mjcf_with_no_body_is_refused(tmp_path):
    main = write(
        tmp_path, '<mujoco><worldbody><geom type="plane" size="1 1 1"/></worldbody></mujoco>'
    )
    with pytest.raises(ModelError, match=r"model\.xml: the MJCF has no body"):
        load_mjcf(main)


def test_a_missing_file_and_a_folder_are_refused(tmp_path):
    with pytest.raises(ModelError, match="nope.xml: MJCF file not found"):
        load_mjcf(tmp_path / "nope.xml")
    with pytest.raises(ModelError, match="MJCF file is not a file"):
        load_mjcf(tmp_path)
    bad = write(tmp_path, "<mujoco><worldbody><body>")
    with pytest.raises(ModelError, match="MuJoCo cannot read this MJCF"):
        load_mjcf(bad)


def test_a_closed_loop_equality_is_refused_by_name(tmp_path):
    text = COUPLED.format(polycoef="0 1 0 0 0").replace(
        "</equality>", '<connect name="loop" body1="l1" body2="l4" anchor="0 0 0"/></equality>'
    )
    with pytest.raises(ModelError, match="equality 'loop' \\(connect\\) closes a loop"):
        load_mjcf(write(tmp_path, text))


def test_a_linear_coupling_is_a_mimic_joint_with_mujocos_offsets(tmp_path):
    """MuJoCo: wrist − wrist_ref = a0 + a1 (elbow − elbow_ref); by hand wrist = 0.5 elbow + 0.15."""
    loaded = load_mjcf(write(tmp_path, COUPLED.format(polycoef="0.2 0.5 0 0 0")))
    (coupling,) = loaded.built.couplings
    assert (coupling.joint, coupling.source) == ("wrist", "elbow")
    assert coupling.scaling == pytest.approx(0.5, abs=1e-15)
    assert coupling.offset == pytest.approx(0.1 + 0.2 - 0.5 * 0.3, abs=1e-15)
    model = loaded.built.coupled()
    assert (model.nq, model.nv) == (3, 3)
    # MuJoCo with the wrist set by the equality's own formula, the elbow at random
    mj = loaded.compiled.mj
    rng = np.random.default_rng(3)
    for _ in range(20):
        hip, shoulder, elbow = rng.uniform(-1.5, 1.5, 3)
        wrist = 0.1 + 0.2 + 0.5 * (elbow - 0.3)
        err = largest_error(model, mj, np.array([hip, shoulder, elbow, wrist]),
                            np.array([hip, shoulder, elbow]), loaded.built.site_frames)  # fmt: skip
        assert err <= 1e-9
    # the elbow keeps the wrist in [-0.5, 0.6]: elbow in [(-0.5 - 0.15)/0.5, (0.6 - 0.15)/0.5]
    i = model.joints[model.getJointId("elbow")].idx_q
    assert model.lowerPositionLimit[i] == pytest.approx(-1.3, abs=1e-12)
    assert model.upperPositionLimit[i] == pytest.approx(0.9, abs=1e-12)


def test_a_nonlinear_coupling_is_refused_by_name(tmp_path):
    path = write(tmp_path, COUPLED.format(polycoef="0 1 0.5 0 0"))
    with pytest.raises(ModelError) as info:
        load_mjcf(path)
    text = str(info.value)
    assert "equality 'wrist_rhythm'" in text and "degree 2" in text
    assert "model.nonlinear_couplings: linearise" in text


def test_a_nonlinear_coupling_linearised_says_its_error_over_the_range(tmp_path):
    """0.5 x² on x ∈ [lo, hi]: the least-squares line is off by (hi − lo)²/12 at the ends.

    The line of x² over [0, w] is w x − w²/6 (continuous least squares); the error is
    w²/6 at both ends, so 0.5 x² is off by w²/12: here x = elbow − 0.3 on [−2.3, 1.7],
    w = 4, 16/12 ≈ 1.333 rad (401 samples of the range: within 1 %).
    """
    path = write(tmp_path, COUPLED.format(polycoef="0 1 0.5 0 0"))
    with pytest.warns(PinfollowWarning, match="'wrist_rhythm'.*degree 2, linearised") as record:
        loaded = load_mjcf(path, linearise=True)
    said = str(record[0].message)
    err = float(said.split("off by up to ")[1].split()[0])
    assert err == pytest.approx(16 / 12, rel=0.01)
    (coupling,) = loaded.built.couplings
    assert coupling.scaling == pytest.approx(
        1 + 0.5 * (-2.3 + 1.7), rel=1e-3
    )  # slope 1 + 0.5 (lo + hi)


def test_linearising_needs_a_range(tmp_path):
    text = COUPLED.format(polycoef="0 1 0.5 0 0").replace('range="-2 2" ref="0.3"', 'ref="0.3"')
    with pytest.raises(ModelError, match="'elbow' has no range to linearise it over"):
        load_mjcf(write(tmp_path, text), linearise=True)


def test_an_inactive_equality_is_left_out(tmp_path):
    text = COUPLED.format(polycoef="0 1 0.5 0 0").replace("polycoef=", 'active="false" polycoef=')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loaded = load_mjcf(write(tmp_path, text))
    assert loaded.built.couplings == [] and loaded.built.model.nq == 4


def test_a_joint_fixed_by_an_equality_is_folded_into_the_placements(tmp_path):
    text = COUPLED.format(polycoef="0 1 0 0 0").replace(
        "</equality>", '<joint name="hold" joint1="hip" polycoef="0.4 0 0 0 0"/></equality>'
    )
    loaded = load_mjcf(write(tmp_path, text))
    assert loaded.built.fixed == {"hip": pytest.approx(0.4)}
    assert not loaded.built.model.existJointName("hip")


@pytest.mark.parametrize(
    ("text", "said"),
    [
        (
            '<mujoco><worldbody><geom type="plane" size="1 1 1"/></worldbody></mujoco>',
            "the MJCF has no body",
        ),
        ('<mujoco><worldbody><include file="parts/arm.xml"/></worldbody></mujoco>', "arm.xml"),
        (
            COUPLED.format(polycoef="0 1 0.5 0 0"),
            "equality 'wrist_rhythm' couples 'wrist' to 'elbow'",
        ),
    ],
    ids=["no body", "missing include", "non-linear coupling"],
)
def test_bad_mjcf_models_exit_2_from_the_command_line(tmp_path, text, said):
    import subprocess
    import sys

    import yaml

    write(tmp_path, text)
    cfg = {
        "model": {"mjcf": "model.xml"},
        "partition": {"leader": ["hip"], "follower": ["elbow"]},
        "task": {"frame": "hand", "axes": ["x", "z"], "targets": [[0.3, 0.5]]},
    }
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    res = subprocess.run([sys.executable, "-m", "pinfollow", "check", str(tmp_path / "c.yaml")],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 2
    assert "c.yaml: model.mjcf:" in res.stderr and said in res.stderr
    assert "Traceback" not in res.stderr


def test_nonlinear_couplings_linearise_from_the_config_warns_and_checks(tmp_path):
    import subprocess
    import sys

    import yaml

    write(tmp_path, COUPLED.format(polycoef="0 1 0.5 0 0"))
    cfg = {
        "model": {"mjcf": "model.xml", "nonlinear_couplings": "linearise"},
        "partition": {"leader": ["hip", "shoulder"], "follower": ["elbow"]},
        "task": {"frame": "hand", "axes": ["x", "z"], "gain": 1.0, "targets": [[0.3, 0.9]],
                 "target_duration": 1.0},
        "weights": {"hip": 1.0, "shoulder": 1.0, "elbow": 1.0},
        "leader": {"type": "paper", "assumes": "paper"},
        "follower": {"type": "intent-filter", "alpha": 10.0},
        "simulation": {"dt": 0.01},
    }  # fmt: skip
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    res = subprocess.run([sys.executable, "-m", "pinfollow", "check", str(tmp_path / "c.yaml")],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert (
        "warning:" in res.stderr and "'wrist_rhythm'" in res.stderr and "off by up to" in res.stderr
    )
    assert "(nq=3, nv=3, 4 joints, 1 of them coupled)" in res.stdout
    cfg["model"]["nonlinear_couplings"] = "lineariz"
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    res = subprocess.run([sys.executable, "-m", "pinfollow", "check", str(tmp_path / "c.yaml")],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 2 and "model.nonlinear_couplings" in res.stderr
