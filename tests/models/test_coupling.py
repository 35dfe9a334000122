"""Coupled joints, q = q0 + C q_r: a planar arm against a closed-form oracle of eq. 4–6.

The arm is written in MJCF: hip, shoulder, elbow and wrist turn about the world −y axis
(links 0.6, 0.3, 0.25 and 0.1 m along +z at rest, the hip 0.2 m above the ground) and the
wrist follows the elbow, ``wrist = 0.5 elbow + 0.1``. The independent coordinates are
``q_r = (hip, shoulder, elbow)``; the joints are ``q = q0 + C q_r`` with
``q0 = (0, 0, 0, 0.1)`` and ``C = [I₃; (0, 0, 0.5)]``. The hand is
``x = −Σ lᵢ sin φᵢ``, ``z = 0.2 + Σ lᵢ cos φᵢ`` with ``φ = cumsum(q)``; the Jacobian
on the independent coordinates is ``J_r = J C``, and eq. 4–6 are computed from it here by
hand, step after step of the run.
"""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from conftest import weighted_pinv, write_config

import pinfollow as pf
from pinfollow.errors import ConfigError, ModelError
from pinfollow.law.limits import joint_limits
from pinfollow.models.coupling import coupling_matrix

pytest.importorskip("mujoco", reason="needs the biomech extra (mujoco)")

from pinfollow.models.mjcf import load_mjcf  # noqa: E402
from pinfollow.viz.scene import Role, joint_roles  # noqa: E402

LENGTHS = np.array([0.6, 0.3, 0.25, 0.1])
Q0 = np.array([0.0, 0.0, 0.0, 0.1])
C = np.vstack([np.eye(3), [0.0, 0.0, 0.5]])
W = np.diag([1.0, 0.1, 0.5])
K = np.diag([2.0, 0.0, 0.0])
GAMMA, ALPHA, DT = 1.0, 10.0, 0.01
X_D = np.array([0.45, 0.75])
START = [0.1, -2.5, 0.6]

ARM = """<mujoco model="planar_coupled">
  <compiler angle="radian"/>
  <worldbody>
    <body name="l1" pos="0 0 0.2">
      <joint name="hip" axis="0 -1 0" range="-2 2"/><geom size="0.03"/>
      <body name="l2" pos="0 0 0.6">
        <joint name="shoulder" axis="0 -1 0" range="-3.1 3.1"/><geom size="0.03"/>
        <body name="l3" pos="0 0 0.3">
          <joint name="elbow" axis="0 -1 0" range="-2.5 2.5"/><geom size="0.03"/>
          <body name="l4" pos="0 0 0.25">
            <joint name="wrist" axis="0 -1 0" range="-1 1.2"/><geom size="0.03"/>
            <site name="hand" pos="0 0 0.1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="wrist_rhythm" joint1="wrist" joint2="elbow" polycoef="0.1 0.5 0 0 0"/>
  </equality>
</mujoco>
"""


def hand(q: np.ndarray) -> np.ndarray:
    """(x, z) of the hand for the four joint angles [m]."""
    phi = np.cumsum(q)
    return np.array([-(LENGTHS * np.sin(phi)).sum(), 0.2 + (LENGTHS * np.cos(phi)).sum()])


def jacobian(q: np.ndarray) -> np.ndarray:
    """∂(x, z)/∂q over the four joints (2 × 4)."""
    phi = np.cumsum(q)
    c, s = LENGTHS * np.cos(phi), LENGTHS * np.sin(phi)
    return np.array([[-c[j:].sum() for j in range(4)], [-s[j:].sum() for j in range(4)]])


def config(tmp_path, **changes) -> dict:
    (tmp_path / "arm.xml").write_text(ARM)
    cfg = {
        "model": {"mjcf": "arm.xml"},
        "partition": {"leader": ["hip", "shoulder"], "follower": ["elbow"]},
        "task": {"frame": "hand", "axes": ["x", "z"], "gain": GAMMA, "targets": [X_D.tolist()],
                 "target_duration": 6.0},
        "posture": {"reference": {"hip": 0.0}, "gains": {"hip": 2.0}},
        "weights": {"hip": 1.0, "shoulder": 0.1, "elbow": 0.5},
        "leader": {"type": "paper", "assumes": "paper"},
        "follower": {"type": "intent-filter", "alpha": ALPHA},
        "simulation": {"dt": DT, "initial": {"hip": START[0], "shoulder": START[1], "elbow": START[2]}},
    }  # fmt: skip
    for dotted, value in changes.items():
        node = cfg
        *parents, last = dotted.split("__")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return cfg


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("coupled")
    return pf.simulate(pf.load_config(write_config(folder, config(folder))))


def test_the_model_has_the_independent_coordinates_only(tmp_path):
    (tmp_path / "arm.xml").write_text(ARM)
    robot = pf.load_robot(mjcf=tmp_path / "arm.xml")
    assert (robot.model.nq, robot.model.nv) == (3, 3)
    assert [str(n) for n in robot.model.names[1:]] == ["hip", "shoulder", "elbow", "wrist"]
    q0, matrix = coupling_matrix(robot.model, ["hip", "shoulder", "elbow", "wrist"])
    np.testing.assert_allclose(q0, Q0, atol=1e-15)  # q = q0 + C q_r, as by hand
    np.testing.assert_allclose(matrix, C, atol=1e-15)
    (coupling,) = robot.couplings
    assert (coupling.joint, coupling.source, coupling.scaling, coupling.offset) == (
        "wrist", "elbow", 0.5, pytest.approx(0.1, abs=1e-15),
    )  # fmt: skip


def test_hand_and_jacobian_split_match_the_closed_form(tmp_path):
    (tmp_path / "arm.xml").write_text(ARM)
    model = pf.load_robot(mjcf=tmp_path / "arm.xml").model
    data = model.createData()
    fid = model.getFrameId("hand")
    rng = np.random.default_rng(0)
    for _ in range(20):
        q_r = rng.uniform(-1.5, 1.5, 3)
        q = Q0 + C @ q_r
        pin.computeJointJacobians(model, data, q_r)
        pin.updateFramePlacements(model, data)
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(data.oMf[fid].translation[[0, 2]], hand(q), atol=1e-12)
        np.testing.assert_allclose(J6[[0, 2]], jacobian(q) @ C, atol=1e-12)  # J_r = J C


def test_the_run_is_eq4_to_6_by_hand_on_the_independent_coordinates(run):
    traj = run
    assert len(traj) == 601
    np.testing.assert_array_equal(traj.v_F[0], 0.0)
    for k in range(len(traj)):
        q_r = traj.q[k]
        q = Q0 + C @ q_r
        np.testing.assert_allclose(traj.x[k], hand(q), atol=1e-12)
        J_r = jacobian(q) @ C
        Jp, N = weighted_pinv(J_r, W)  # eq. 5, on J_r
        v_L = -GAMMA * (hand(q) - X_D)  # eq. 2
        qdot_hat = -K @ q_r  # eq. 3, q̂ = 0
        np.testing.assert_allclose(traj.qdot[k, :2], (Jp @ v_L + N @ qdot_hat)[:2], atol=1e-12)
        follower = Jp[2] @ traj.v_F[k] + N[2] @ qdot_hat  # eq. 6, line 2
        assert traj.qdot[k, 2] == pytest.approx(follower, abs=1e-12)
        np.testing.assert_allclose(traj.xdot[k], J_r @ traj.qdot[k], atol=1e-12)
        if k + 1 < len(traj):
            np.testing.assert_allclose(traj.q[k + 1], q_r + DT * traj.qdot[k], atol=1e-12)
            v_next = traj.v_F[k] - DT * ALPHA * (traj.v_F[k] - traj.xdot[k])  # eq. 6, line 3
            np.testing.assert_allclose(traj.v_F[k + 1], v_next, atol=1e-12)
    assert np.linalg.norm(traj.x[-1] - X_D) < 0.01  # and the coupled arm gets there


def test_limits_are_the_sources_narrowed_by_their_followers(tmp_path):
    """wrist = 0.5 elbow + 0.1 ∈ [−1, 1.2] bounds the elbow to [−2.2, 2.2] inside its [−2.5, 2.5]."""
    scenario = pf.load_config(write_config(tmp_path, config(tmp_path)))
    limits = joint_limits(scenario.robot.model, ["elbow"])
    assert limits.names == ("elbow",)
    np.testing.assert_allclose([limits.lower[0], limits.upper[0]], [-2.2, 2.2], atol=1e-12)


def test_metrics_and_csv_columns_are_the_independent_coordinates(tmp_path):
    path = write_config(tmp_path, config(tmp_path, simulation__duration=0.2))
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "pinfollow", "run", str(path), "--out", str(out)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    with (out / "trajectory.csv").open() as fh:
        header = next(csv.reader(fh))
    assert [h for h in header if h.startswith(("q.", "qdot."))] == [
        "q.hip", "q.shoulder", "q.elbow", "qdot.hip", "qdot.shoulder", "qdot.elbow",
    ]  # fmt: skip
    metrics = (out / "metrics.json").read_text()
    assert "mean_abs_q.elbow" in metrics and "wrist" not in metrics


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("partition__follower", ["wrist"]),
        ("posture__reference", {"wrist": 0.3}),
        ("simulation__initial", {"wrist": 0.3}),
    ],
)
def test_a_coupled_joint_named_as_a_coordinate_is_refused_with_its_source(tmp_path, key, value):
    cfg = config(tmp_path, **{key: value})
    with pytest.raises(ConfigError) as info:
        pf.load_config(write_config(tmp_path, cfg))
    text = str(info.value)
    assert "'wrist'" in text and "follows 'elbow'" in text and "name 'elbow' instead" in text


def test_a_weight_on_a_coupled_joint_is_refused(tmp_path):
    weights = {"hip": 1.0, "shoulder": 0.1, "elbow": 0.5, "wrist": 1.0}
    with pytest.raises(ConfigError, match="weights.wrist: .*'wrist' is neither"):
        pf.load_config(write_config(tmp_path, config(tmp_path, weights=weights)))


def test_locking_the_source_holds_its_follower_and_locking_the_follower_is_refused(tmp_path):
    (tmp_path / "arm.xml").write_text(ARM)
    robot = pf.load_robot(mjcf=tmp_path / "arm.xml", locked={"elbow": 0.8})
    assert robot.model.nq == 2 and not robot.model.existJointName("wrist")
    data = robot.model.createData()
    q_r = np.array([0.3, -0.4])
    pin.framesForwardKinematics(robot.model, data, q_r)
    x = data.oMf[robot.model.getFrameId("hand")].translation[[0, 2]]
    np.testing.assert_allclose(x, hand(np.array([0.3, -0.4, 0.8, 0.5 * 0.8 + 0.1])), atol=1e-12)
    with pytest.raises(ModelError, match="joint 'wrist' follows 'elbow'.*lock 'elbow' instead"):
        pf.load_robot(mjcf=tmp_path / "arm.xml", locked={"wrist": 0.2})


#: A coupled joint before its source: the clavicle follows the shoulder (a rhythm).
RHYTHM = """<mujoco><compiler angle="radian"/><worldbody>
  <body name="clavicle" pos="0 0 1"><joint name="clav" axis="1 0 0"/><geom size="0.02"/>
    <body name="humerus" pos="0 0.2 0"><joint name="shoulder" axis="0 1 0" range="-1 1"/>
      <geom size="0.02"/><site name="elbow_site" pos="0 0 -0.3"/></body></body>
</worldbody><equality><joint joint1="clav" joint2="shoulder" polycoef="0 0.3 0 0 0"/></equality></mujoco>
"""


def test_a_joint_coupled_to_a_later_coordinate_moves_with_it_and_takes_its_role(tmp_path):
    (tmp_path / "rhythm.xml").write_text(RHYTHM)
    loaded = load_mjcf(tmp_path / "rhythm.xml")  # checked against MuJoCo at load
    model = loaded.built.coupled()
    assert model.nq == 1
    # the coordinate is a leaf added before the clavicle; the shoulder's joint follows it
    names = [str(n) for n in model.names[1:]]
    assert names == ["shoulder", "clav", "shoulder_joint"]
    roles = joint_roles(model, leader=[], follower=["shoulder"])
    assert roles[1:] == [Role.FOLLOWER] * 3  # the clavicle moves with the follower
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.array([0.5]))
    clav = data.oMf[model.getFrameId("clavicle", pin.FrameType.BODY)]
    np.testing.assert_allclose(clav.rotation, pin.AngleAxis(0.15, np.array([1.0, 0, 0])).matrix(),
                               atol=1e-15)  # fmt: skip
