"""OpenSim models: forward kinematics against OpenSim's own at random postures, couplings, refusals.

The opensim wheel ships no model: each test builds its arm with OpenSim's API (a weld, a
custom shoulder whose third rotation and first translation follow the elevation, pin
elbow and wrist, the wrist coupled to the elbow by a CoordinateCouplerConstraint,
markers) and writes it as an .osim file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pinfollow.errors import ModelError, PinfollowWarning

osim = pytest.importorskip("opensim", reason="needs the opensim extra")

from pinfollow.models.coupling import random_configurations  # noqa: E402
from pinfollow.models.osim import kinematics_error, load_osim  # noqa: E402


def axis(transform, coordinate: str | None, direction, function) -> None:
    if coordinate is not None:
        transform.setCoordinateNames(osim.ArrayStr(coordinate, 1))
    transform.set_axis(osim.Vec3(*direction))
    transform.set_function(function)


def arm(path: Path, coupler=None, elbow_function=None) -> Path:
    """Write the test arm; ``coupler``: the wrist's function of the elbow (linear by default)."""
    m = osim.Model()
    m.setName("arm")

    def body(name):
        b = osim.Body(
            name,
            1.0,
            osim.Vec3(0.01, 0.1, 0.02),
            osim.Inertia(0.01, 0.02, 0.03, 0.001, 0.002, 0.003),
        )
        m.addBody(b)
        return b

    torso, upper, fore, hand = body("torso"), body("upper"), body("fore"), body("hand")
    z = osim.Vec3(0, 0, 0)
    m.addJoint(
        osim.WeldJoint(
            "weld", m.getGround(), osim.Vec3(0.1, 0.9, -0.2), osim.Vec3(0.1, 0.2, 0.3), torso, z, z
        )
    )
    st = osim.SpatialTransform()
    axis(st.get_rotation1(), "sh_elv", (0, 0, 1), osim.LinearFunction(1.0, 0.0))
    axis(st.get_rotation2(), "sh_rot", (1, 0, 0), osim.LinearFunction(1.0, 0.0))
    axis(st.get_rotation3(), "sh_elv", (0, 1, 0), elbow_function or osim.LinearFunction(0.5, 0.1))
    axis(st.get_translation1(), "sh_elv", (1, 0, 0), osim.LinearFunction(0.02, 0.0))
    axis(st.get_translation2(), None, (0, 1, 0), osim.Constant(0.03))
    axis(st.get_translation3(), None, (0, 0, 1), osim.Constant(0.0))
    m.addJoint(
        osim.CustomJoint(
            "shoulder",
            torso,
            osim.Vec3(0, 0.3, 0.1),
            z,
            upper,
            osim.Vec3(0, 0.1, 0),
            osim.Vec3(0.1, 0, 0),
            st,
        )
    )
    m.addJoint(
        osim.PinJoint("elbow", upper, osim.Vec3(0, -0.3, 0), osim.Vec3(0, 0, 0.2), fore, z, z)
    )
    m.addJoint(
        osim.PinJoint("wrist", fore, osim.Vec3(0, -0.25, 0), osim.Vec3(0.1, 0, 0), hand, z, z)
    )
    cc = osim.CoordinateCouplerConstraint()
    cc.setName("wrist_follows_elbow")
    cc.setIndependentCoordinateNames(osim.ArrayStr("elbow_coord_0", 1))
    cc.setDependentCoordinateName("wrist_coord_0")
    cc.setFunction(coupler or osim.LinearFunction(0.4, 0.05))
    m.addConstraint(cc)
    m.addMarker(osim.Marker("HAND", hand, osim.Vec3(0, -0.08, 0.01)))
    m.addMarker(osim.Marker("upper", upper, osim.Vec3(0.02, -0.1, 0.0)))
    m.finalizeConnections()
    m.printToXML(str(path))
    return path


def transform(t) -> pin.SE3:
    R = t.R()
    return pin.SE3(
        np.array([[R.get(i, j) for j in range(3)] for i in range(3)]),
        np.array([t.p().get(i) for i in range(3)]),
    )


def test_every_body_and_marker_matches_opensim_at_random_postures(tmp_path):
    loaded = load_osim(arm(tmp_path / "arm.osim"))
    model = loaded.built.coupled()
    assert model.nq == 3  # sh_elv, sh_rot, elbow; the wrist follows the elbow
    m, state = loaded.osim, loaded.state
    cs = m.getCoordinateSet()
    data = model.createData()
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(30):
        elv, rot, elbow = rng.uniform(-2, 2, 3)
        values = {
            "sh_elv": elv,
            "sh_rot": rot,
            "elbow_coord_0": elbow,
            "wrist_coord_0": 0.4 * elbow + 0.05,
        }
        for name, v in values.items():
            cs.get(name).setValue(state, v, False)
        m.realizePosition(state)
        q = np.zeros(model.nq)
        for name in ("sh_elv", "sh_rot", "elbow_coord_0"):
            q[model.joints[model.getJointId(name)].idx_q] = values[name]
        pin.framesForwardKinematics(model, data, q)
        for i in range(m.getBodySet().getSize()):
            b = m.getBodySet().get(i)
            X = transform(b.getTransformInGround(state))
            P = data.oMf[model.getFrameId(b.getName(), pin.FrameType.BODY)]
            worst = max(
                worst,
                np.abs(P.translation - X.translation).max(),
                np.abs(P.rotation - X.rotation).max(),
            )
        for i in range(m.getMarkerSet().getSize()):
            mk = m.getMarkerSet().get(i)
            x = mk.getLocationInGround(state)
            fid = model.getFrameId(loaded.built.marker_frames[mk.getName()])
            worst = max(
                worst, np.abs(data.oMf[fid].translation - [x.get(k) for k in range(3)]).max()
            )
    assert worst <= 1e-9
    # markers are frames; one named like a body gets a suffix
    assert loaded.built.marker_frames == {"HAND": "HAND", "upper": "upper_marker"}


def test_a_custom_joints_linear_axes_and_the_coupler_are_mimic_joints(tmp_path):
    built = load_osim(arm(tmp_path / "arm.osim")).built
    got = {(c.joint, c.source): (c.scaling, c.offset) for c in built.couplings}
    assert got[("shoulder_rotation3", "sh_elv")] == (0.5, 0.1)
    assert got[("shoulder_translation1", "sh_elv")] == (0.02, 0.0)
    assert got[("wrist_coord_0", "elbow_coord_0")] == (0.4, 0.05)


def test_a_spline_coupler_is_refused_by_name(tmp_path):
    spline = osim.SimmSpline()
    for x in np.linspace(-3, 3, 7):
        spline.addPoint(float(x), float(0.3 * x + 0.1 * x * x))
    with pytest.raises(
        ModelError,
        match="constraint 'wrist_follows_elbow': its function is a SimmSpline, not linear",
    ):
        load_osim(arm(tmp_path / "arm.osim", coupler=spline))


def test_a_spline_linearised_says_its_error(tmp_path):
    spline = osim.SimmSpline()
    for x in np.linspace(-3, 3, 7):
        spline.addPoint(float(x), float(0.3 * x + 0.1 * x * x))
    path = arm(tmp_path / "arm.osim", elbow_function=spline)
    with pytest.raises(
        ModelError, match="joint 'shoulder', rotation3: its function is a SimmSpline"
    ):
        load_osim(path)
    with pytest.warns(
        PinfollowWarning, match="rotation3: its SimmSpline is linearised .* off by up to"
    ):
        loaded = load_osim(path, linearise=True)
    assert loaded.built.coupled().nq == 3


def test_the_reader_checks_itself_against_opensim(tmp_path):
    loaded = load_osim(arm(tmp_path / "arm.osim"))
    model = loaded.built.coupled()
    err, _ = kinematics_error(
        loaded.built, loaded.osim, loaded.state, model, random_configurations(model, 10, seed=2)
    )
    assert err <= 1e-9


def test_a_missing_file_and_a_broken_one_are_refused(tmp_path):
    with pytest.raises(ModelError, match="nope.osim: OpenSim model file not found"):
        load_osim(tmp_path / "nope.osim")
    (tmp_path / "bad.osim").write_text("<OpenSimDocument><Model><BodySet>")
    with pytest.raises(ModelError, match="bad.osim: OpenSim cannot read this model"):
        load_osim(tmp_path / "bad.osim")


def test_load_robot_reads_an_osim_file_with_its_couplings(tmp_path):
    import pinfollow as pf

    robot = pf.load_robot(osim=arm(tmp_path / "arm.osim"), locked={"sh_rot": 0.2})
    assert robot.model_format == "osim" and robot.model.nq == 2
    assert {c.joint for c in robot.couplings} >= {"wrist_coord_0", "shoulder_rotation3"}
