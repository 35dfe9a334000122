"""MyoSuite's arm (myo-sim): forward kinematics against MuJoCo, meshes from its own package.

MuJoCo's ``qpos`` is set here from the independent coordinates by the models' own
``<equality><joint>`` data (``y = y0 + a0 + a1 (x − x0)``), not by the reader's mapping,
and every body and named site is compared with ``mj_kinematics``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pinfollow as pf
from pinfollow.errors import ModelError, PinfollowWarning

mujoco = pytest.importorskip("mujoco", reason="needs the biomech extra (mujoco)")
myo_sim = pytest.importorskip("myo_sim", reason="needs the biomech extra (myo-sim)")

from pinfollow.models.coupling import random_configurations  # noqa: E402
from pinfollow.models.mjcf import load_mjcf  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MODELS = ["myoarm", "myotorso_arm_r"]


@pytest.fixture(scope="module", params=MODELS)
def loaded(request):
    return load_mjcf(f"myo-sim:{request.param}")


def mujoco_qpos_by_equalities(mj, model: pin.Model, q: np.ndarray) -> np.ndarray:
    """MuJoCo's qpos: independent joints from ``q`` by name, the others by their equality."""
    qpos = np.array(mj.qpos0, dtype=float)
    independent = {}
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nq == 1:
            independent[str(model.names[jid])] = float(q[joint.idx_q])
    for j in range(mj.njnt):
        name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j)
        if name in independent:
            qpos[mj.jnt_qposadr[j]] = independent[name]
    for e in range(mj.neq):
        if not mj.eq_active0[e]:
            continue
        y, x = int(mj.eq_obj1id[e]), int(mj.eq_obj2id[e])
        a = mj.eq_data[e]
        ya = mj.jnt_qposadr[y]
        if x < 0:
            qpos[ya] = mj.qpos0[ya] + a[0]
        else:
            xa = mj.jnt_qposadr[x]
            qpos[ya] = mj.qpos0[ya] + a[0] + a[1] * (qpos[xa] - mj.qpos0[xa])
    return qpos


def test_every_body_and_site_matches_mujoco_at_random_postures(loaded):
    mj, built = loaded.compiled.mj, loaded.built
    model = built.coupled()
    data = mujoco.MjData(mj)
    pdata = model.createData()
    sites = [
        (s, model.getFrameId(built.site_frames[mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_SITE, s)]))
        for s in range(mj.nsite)
    ]
    bodies = [
        (
            b,
            model.getFrameId(
                mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, b), pin.FrameType.BODY
            ),
        )
        for b in range(1, mj.nbody)
    ]
    assert len(sites) == mj.nsite > 1000 and len(bodies) == mj.nbody - 1
    worst = 0.0
    for q in random_configurations(model, 20, seed=11):
        data.qpos[:] = mujoco_qpos_by_equalities(mj, model, q)
        mujoco.mj_kinematics(mj, data)
        pin.framesForwardKinematics(model, pdata, q)
        for b, fid in bodies:
            worst = max(worst, np.abs(pdata.oMf[fid].translation - data.xpos[b]).max())
            worst = max(worst, np.abs(pdata.oMf[fid].rotation - data.xmat[b].reshape(3, 3)).max())
        for s, fid in sites:
            worst = max(worst, np.abs(pdata.oMf[fid].translation - data.site_xpos[s]).max())
    assert worst <= 1e-9


def test_the_shoulder_rhythm_is_kept(loaded):
    """myoarm's 11 couplings (Pinocchio's parser returned none of them), and the coordinates."""
    mj, built = loaded.compiled.mj, loaded.built
    active = int(sum(mj.eq_active0))
    model = built.coupled()
    from_mujoco = [c for c in built.couplings if not c.origin.startswith("the joint of")]
    assert len(from_mujoco) + len(built.fixed) == active > 10
    # nq = MuJoCo's joints less the coupled and the fixed ones (each joint one coordinate)
    assert model.nq == mj.njnt - active


def test_an_unknown_myo_sim_name_says_did_you_mean():
    with pytest.raises(
        ModelError, match="myo-sim has no model 'myoarn'. Did you mean 'myo-sim:myoarm'"
    ):
        load_mjcf("myo-sim:myoarn")


def test_the_meshes_come_from_the_package_and_joints_locked_keep_their_frames():
    robot = pf.load_robot(
        mjcf="myo-sim:myotorso_arm_r", with_visuals=True, locked={"pro_sup_r": 0.0}
    )
    own = Path(os.path.realpath(myo_sim.MODELS_DIR))
    objects = robot.visual_model.geometryObjects
    assert len(objects) > 40
    for obj in objects:
        assert own in Path(os.path.realpath(obj.meshPath)).parents
        # a geometry's frame is a frame of the reduced model, on the geometry's joint
        assert obj.parentFrame < robot.model.nframes
        assert robot.model.frames[obj.parentFrame].parentJoint == obj.parentJoint


def a_myo_sim_mesh() -> Path:
    return next(Path(os.path.realpath(myo_sim.MODELS_DIR)).rglob("*.stl"))


@pytest.mark.parametrize("how", ["absolute", "symlink"])
def test_a_mesh_outside_the_models_own_folder_is_refused(tmp_path, how):
    """The mesh rules of docs/safety.md: a user's MJCF reads meshes from its own folder only."""
    mesh = a_myo_sim_mesh()
    if how == "symlink":
        (tmp_path / "bone.stl").symlink_to(mesh)
        file = "bone.stl"
    else:
        file = str(mesh)
    (tmp_path / "m.xml").write_text(
        f'<mujoco><asset><mesh name="bone" file="{file}"/></asset><worldbody><body name="b">'
        '<joint name="j"/><geom type="mesh" mesh="bone"/></body></worldbody></mujoco>'
    )
    pf.load_robot(mjcf=tmp_path / "m.xml")  # the kinematics reads no mesh file
    with pytest.raises(ModelError, match=r"m\.xml.*outside the model's folders"):
        pf.load_robot(mjcf=tmp_path / "m.xml", with_visuals=True)


def test_no_model_file_is_in_the_repository():
    """MJCF, OpenSim models and meshes come from the installed packages."""
    import subprocess

    files = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True
    ).stdout.split()
    assert files
    assert not [f for f in files if f.endswith((".osim", ".vtp", ".mjb"))]
    mjcf = [
        f
        for f in files
        if f.endswith(".xml") and "<mujoco" in (ROOT / f).read_text(errors="ignore")
    ]
    assert mjcf == []


def test_myo_sims_knee_is_a_nonlinear_coupling_refused_by_name_or_linearised():
    """myolegs26's knee translation follows the knee angle by a 4th-degree polynomial."""
    with pytest.raises(ModelError, match="equality 'equality0' couples 'knee_r_translation1' to "
                       "'knee_angle_r' by a polynomial of degree 4"):  # fmt: skip
        load_mjcf("myo-sim:myolegs26")
    with pytest.warns(PinfollowWarning) as record:
        loaded = load_mjcf("myo-sim:myolegs26", linearise=True)
    said = next(str(w.message) for w in record if "'equality0'" in str(w.message))
    stated = float(said.split("off by up to ")[1].split()[0])
    # the error over the knee's range, from MuJoCo's own polynomial and the line kept
    mj = loaded.compiled.mj
    e = 0  # unnamed: the reader calls it by its index, equality0
    y, x = int(mj.eq_obj1id[e]), int(mj.eq_obj2id[e])
    y0, x0 = mj.qpos0[mj.jnt_qposadr[y]], mj.qpos0[mj.jnt_qposadr[x]]
    xs = np.linspace(*mj.jnt_range[x], 2001)
    exact = y0 + np.polyval(mj.eq_data[e][:5][::-1], xs - x0)
    c = next(c for c in loaded.built.couplings if c.joint == "knee_r_translation1")
    assert np.abs(c.scaling * xs + c.offset - exact).max() == pytest.approx(stated, rel=0.01)
