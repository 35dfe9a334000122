"""MuJoCo MJCF models: MuJoCo compiles the file, the Pinocchio model is built from what it compiled.

MuJoCo's own compiler does the flattening: includes, default classes (``main`` and every
``childclass``), ``<frame>`` elements, ``<compiler angle="degree">`` ranges, Euler angles,
``axisangle``, ``xyaxes``, ``zaxis`` and ``fromto`` are resolved in the ``mjModel``, in
double precision. The Pinocchio model is built from that ``mjModel``, body by body:

* a body's placement in its parent is ``body_pos``/``body_quat``, for the bodies at the
  root too (Pinocchio's MJCF parser drops a jointless root body's ``pos``);
* every hinge, slide, ball and free joint is one Pinocchio joint with its own name
  (Pinocchio's parser merges the joints of a body into one composite joint named after
  the first); a joint's anchor (``pos``) and reference (``ref``) are folded into the
  placements, so a joint's Pinocchio coordinate is MuJoCo's ``qpos``;
* bodies are BODY frames and named sites OP_FRAMEs (a site named like a body is
  ``<name>_site``, a joint's frame named like a body ``<name>_joint``);
* ``<equality><joint>`` constraints are couplings (:mod:`pinfollow.models.coupling`): their
  linear terms; a joint held by an equality with no second joint is fixed at its value.

The flattened file is not written back and read by Pinocchio's parser: MuJoCo's XML writer
keeps six significant digits (1e-7 m on a 0.12 m offset). :func:`kinematics_error`
compares every body and site with MuJoCo's ``mj_kinematics``;
:func:`load_mjcf` runs it on every model it loads.

``model.mjcf`` names a file, or a model of MyoSuite's ``myo-sim`` package:
``myo-sim:myoarm`` (:func:`myo_sim_names`).
"""

from __future__ import annotations

import contextlib
import difflib
import math
import os
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ModelError, PinfollowWarning
from .coupling import (
    Coordinate,
    Coupling,
    TreeBuilder,
    apply_couplings,
    joint_values,
    random_configurations,
    resolve_chains,
)
from .meshes import check_mesh_path

#: Prefix of the models of MyoSuite's myo-sim package (``myo-sim:myoarm``).
MYO_SIM = "myo-sim"
#: What to install for MJCF models.
BIOMECH_EXTRA = "pip install 'pinfollow[biomech]'"
#: Largest distance allowed between Pinocchio's and MuJoCo's bodies and sites [m].
KINEMATICS_TOLERANCE = 1e-9
#: Configurations :func:`load_mjcf` compares with MuJoCo (besides the neutral one).
CHECKED_CONFIGURATIONS = 3
#: Geom groups MuJoCo's viewer shows by default: the visual geometry.
VISUAL_GROUPS = (0, 1, 2)
#: Mesh files the viewer can draw.
MESH_SUFFIXES = (".stl", ".obj", ".dae")

_FREE, _BALL, _SLIDE, _HINGE = 0, 1, 2, 3  # mjtJoint
_EQ_JOINT = 2  # mjtEq
_EQ_NAMES = {0: "connect", 1: "weld", 2: "joint", 3: "tendon", 4: "flex", 5: "distance"}
_SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = 2, 3, 4, 5, 6, 7  # mjtGeom


def import_mujoco() -> Any:
    """The ``mujoco`` module; :class:`ModelError` naming the extra when it is missing."""
    try:
        import mujoco
    except ImportError as exc:
        raise ModelError(
            f"an MJCF model needs MuJoCo, which is not installed: {BIOMECH_EXTRA}"
        ) from exc
    return mujoco


def _myo_sim() -> Any:
    try:
        import myo_sim
    except ImportError as exc:
        raise ModelError(
            f"the {MYO_SIM}:NAME models need MyoSuite's myo-sim, which is not installed: "
            f"{BIOMECH_EXTRA}"
        ) from exc
    return myo_sim


def myo_sim_names() -> list[str]:
    """The models of myo-sim a config can name as ``myo-sim:NAME``.

    Raises:
        ModelError: myo-sim is not installed.
    """
    myo_sim = _myo_sim()
    from myo_sim.build.compose import ALIASES, MODEL_REGISTRY

    return sorted(set(MODEL_REGISTRY) | set(ALIASES) | set(myo_sim.REGISTRY))


def myo_sim_models_dir() -> Path | None:
    """The folder of myo-sim's model files, or ``None`` when it is not installed."""
    try:
        import myo_sim
    except ImportError:
        return None
    return Path(os.path.realpath(myo_sim.MODELS_DIR))


@contextlib.contextmanager
def _mujoco_quiet(mujoco: Any) -> Iterator[list[str]]:
    """MuJoCo's warnings collected instead of printed (and of written to ``MUJOCO_LOG.TXT``)."""
    said: list[str] = []
    before = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda text: said.append(str(text)))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # myo-sim repeats MuJoCo's warnings as UserWarnings
            yield said
    finally:
        mujoco.set_mju_user_warning(before)


def _reason(exc: Exception) -> str:
    return " ".join(str(exc).split())


@dataclass(frozen=True)
class CompiledMjcf:
    """An MJCF model as MuJoCo compiled it.

    Attributes:
        mj: The ``mjModel``.
        label: The file or the model's name, for messages.
        path: The file (``None`` for a named myo-sim model).
        mesh_roots: The folders its meshes may be read from (the model's own).
    """

    mj: Any
    label: str
    path: Path | None
    mesh_roots: tuple[Path, ...]


def compile_mjcf(
    source: str | os.PathLike[str],
    base_dir: str | os.PathLike[str] | None = None,
    package_dirs: Sequence[Path] = (),
) -> CompiledMjcf:
    """Compile an MJCF file, or a named myo-sim model, with MuJoCo.

    Before MuJoCo compiles the file, every mesh it names must be a regular file (MuJoCo
    reads them; a pipe would block it).

    Args:
        source: A path (relative to ``base_dir``) or ``myo-sim:NAME``.
        base_dir: The config file's folder.
        package_dirs: More folders its meshes may come from (``model.package_dirs``).

    Raises:
        ModelError: MuJoCo or myo-sim is missing, the file or an include is missing, a
            mesh is not a regular file, MuJoCo rejects the model, or it has no body.
    """
    mujoco = import_mujoco()
    text = os.fspath(source)
    if text.startswith(f"{MYO_SIM}:"):
        name = text.split(":", 1)[1]
        names = myo_sim_names()
        if name not in names:
            close = difflib.get_close_matches(name, names, n=3)
            hint = " or ".join(repr(f"{MYO_SIM}:{c}") for c in close)
            raise ModelError(
                f"{text}: myo-sim has no model {name!r}.{f' Did you mean {hint}?' if close else ''}"
                f" Its models: {', '.join(names)}"
            )
        myo_sim = _myo_sim()
        with _mujoco_quiet(mujoco):
            try:
                spec = myo_sim.load_spec(name)
            except (ValueError, KeyError) as exc:
                raise ModelError(f"{text}: myo-sim cannot build it: {_reason(exc)}") from exc
        path: Path | None = None
        label = text
        own = myo_sim_models_dir()
        roots = [own] if own is not None else []
    else:
        p = Path(text).expanduser()
        if not p.is_absolute() and base_dir is not None:
            p = Path(base_dir) / p
        if not p.is_file():
            what = "is not a file" if p.exists() else "not found"
            raise ModelError(f"{text}: MJCF file {what} (looked for {p.resolve()})")
        path = p.resolve()
        label = str(path)
        with _mujoco_quiet(mujoco):
            try:
                spec = mujoco.MjSpec.from_file(str(path))
            except ValueError as exc:
                raise ModelError(f"{label}: MuJoCo cannot read this MJCF: {_reason(exc)}") from exc
        own = myo_sim_models_dir()
        inside = own is not None and (own == path.parent or own in path.parents)
        roots = [own if inside and own is not None else path.parent]
    roots += [Path(os.path.realpath(d)) for d in package_dirs]
    _check_mesh_files(spec, label)
    with _mujoco_quiet(mujoco):
        try:
            mj = spec.compile()
        except ValueError as exc:
            raise ModelError(f"{label}: MuJoCo cannot compile this MJCF: {_reason(exc)}") from exc
    if mj.nbody < 2:
        raise ModelError(f"{label}: the MJCF has no body (its <worldbody> holds no <body>)")
    return CompiledMjcf(mj=mj, label=label, path=path, mesh_roots=tuple(roots))


def _check_mesh_files(spec: Any, label: str) -> None:
    """Refuse a mesh file that exists but is not a regular file (before MuJoCo reads it)."""
    folder = Path(spec.modelfiledir or ".")
    meshdir = Path(spec.meshdir or "")
    for mesh in spec.meshes:
        if not mesh.file:
            continue
        f = Path(mesh.file)
        found = (
            f if f.is_absolute() else (meshdir if meshdir.is_absolute() else folder / meshdir) / f
        )
        if found.exists() and not found.is_file():
            raise ModelError(
                f"{label}: mesh {mesh.name!r} leads to {os.path.realpath(found)}, which is "
                "not a regular file"
            )


def _name(mujoco: Any, mj: Any, kind: Any, index: int, fallback: str) -> str:
    return str(mujoco.mj_id2name(mj, kind, index) or f"{fallback}{index}")


def _se3(pos: Any, quat: Any) -> pin.SE3:
    w, x, y, z = (float(v) for v in quat)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.array(pos, dtype=float))


def _unit(v: Any) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return a / np.linalg.norm(a)


def _rotation(axis: np.ndarray, angle: float) -> pin.SE3:
    return pin.SE3(pin.AngleAxis(angle, axis).matrix(), np.zeros(3))


def _axis_joint(kind: int, axis: np.ndarray) -> pin.JointModel:
    for i, letter in enumerate("XYZ"):
        if axis[i] == 1.0:
            return getattr(pin, f"JointModel{'R' if kind == _HINGE else 'P'}{letter}")()
    if kind == _HINGE:
        return pin.JointModelRevoluteUnaligned(axis)
    return pin.JointModelPrismaticUnaligned(axis)


@dataclass
class MjcfModel:
    """A Pinocchio model built from a compiled MJCF model.

    Attributes:
        model: The full model, couplings not applied (see :meth:`coupled`).
        couplings: The coupled joints, by their Pinocchio names (sources independent).
        fixed: Joints held by an equality with no second joint, at their value [rad or m];
            folded into the placements, they are not joints of ``model``.
        joint_names: MuJoCo joint name → Pinocchio joint name (a coordinate's own joint
            may be ``<name>_joint``: :class:`~pinfollow.models.coupling.TreeBuilder`).
        site_frames: MuJoCo site name → frame name.
        body_joint: MuJoCo body index → the Pinocchio joint that carries it.
        body_placement: MuJoCo body index → its placement in that joint's frame.
        body_frame: MuJoCo body index → its BODY frame in ``model``.
        notes: What was approximated (linearised couplings), as warned.
    """

    model: pin.Model
    couplings: list[Coupling]
    fixed: dict[str, float]
    joint_names: dict[str, str]
    site_frames: dict[str, str]
    body_joint: dict[int, int] = field(default_factory=dict)
    body_placement: dict[int, pin.SE3] = field(default_factory=dict)
    body_frame: dict[int, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def coupled(self) -> pin.Model:
        """The model with its couplings applied (mimic joints)."""
        return apply_couplings(self.model, self.couplings)


def joint_couplings(
    mj: Any, label: str, *, linearise: bool = False
) -> tuple[list[Coupling], dict[str, float], list[str]]:
    """The ``<equality><joint>`` constraints of ``mj``: couplings, fixed joints, notes.

    MuJoCo's joint equality reads ``y − y0 = a0 + a1 (x − x0) + … + a4 (x − x0)⁴``, with
    ``y0``, ``x0`` the joints' reference values (``qpos0``); linear, it is
    ``y = a1 x + (y0 + a0 − a1 x0)``. With ``linearise``, a non-linear one is replaced by
    the least-squares line over ``x``'s range, and the largest error over that range is
    said in a note. Inactive equalities (``active="false"``) are left out, as MuJoCo
    leaves them out at the start.

    Raises:
        ModelError: An active equality of another kind (a closed loop), a joint equality
            with non-linear terms (unless ``linearise``: then also one whose ``x`` has no
            range), one on a ball or free joint, or couplings that form a cycle.
    """
    mujoco = import_mujoco()
    joint_kind = mujoco.mjtObj.mjOBJ_JOINT
    couplings: list[Coupling] = []
    fixed: dict[str, float] = {}
    notes: list[str] = []
    for e in range(mj.neq):
        if not mj.eq_active0[e]:
            continue
        name = _name(mujoco, mj, mujoco.mjtObj.mjOBJ_EQUALITY, e, "equality")
        kind = int(mj.eq_type[e])
        if kind != _EQ_JOINT:
            raise ModelError(
                f"{label}: equality {name!r} ({_EQ_NAMES.get(kind, kind)}) closes a loop or "
                "couples more than joints; pinfollow reads kinematic trees whose joints are "
                'coupled by <equality><joint> only (set active="false" on it to leave it out)'
            )
        j1, j2 = int(mj.eq_obj1id[e]), int(mj.eq_obj2id[e])
        a = np.array(mj.eq_data[e][:5], dtype=float)
        y = _name(mujoco, mj, joint_kind, j1, "joint")
        y0 = float(mj.qpos0[mj.jnt_qposadr[j1]])
        for j in (j1, j2):
            if j >= 0 and int(mj.jnt_type[j]) not in (_HINGE, _SLIDE):
                jn = _name(mujoco, mj, joint_kind, j, "joint")
                raise ModelError(
                    f"{label}: equality {name!r} couples joint {jn!r}, which is neither a "
                    "hinge nor a slide joint"
                )
        if j2 < 0:
            fixed[y] = y0 + float(a[0])
            continue
        x = _name(mujoco, mj, joint_kind, j2, "joint")
        x0 = float(mj.qpos0[mj.jnt_qposadr[j2]])
        slope, intercept = float(a[1]), float(a[0])
        if np.any(a[2:] != 0):
            degree = int(np.flatnonzero(a)[-1])
            lo, hi = (float(v) for v in mj.jnt_range[j2]) if mj.jnt_limited[j2] else (-1.0, -1.0)
            refusal = (
                f"{label}: equality {name!r} couples {y!r} to {x!r} by a polynomial of degree "
                f"{degree} (polycoef {' '.join(f'{v:g}' for v in a)}); pinfollow takes linear "
                "couplings, q = q0 + C q_r"
            )
            if not linearise:
                raise ModelError(
                    f"{refusal}. Set model.nonlinear_couplings: linearise to use the "
                    "least-squares line over the range of the joint it follows"
                )
            if not lo < hi:
                raise ModelError(f"{refusal}, and {x!r} has no range to linearise it over")
            xs = np.linspace(lo - x0, hi - x0, 401)
            ys = np.polyval(a[::-1], xs)
            fit = np.polyfit(xs, ys, 1)
            slope, intercept = float(fit[0]), float(fit[1])
            err = float(np.max(np.abs(np.polyval(fit, xs) - ys)))
            notes.append(
                f"{label}: equality {name!r} ({y} from {x}) is a polynomial of degree {degree}, "
                f"linearised over {x} in [{lo:g}, {hi:g}]: {y} = {slope:.6g}·{x} + "
                f"{y0 + intercept - slope * x0:.6g}, off by up to {err:.3g} "
                f"{'rad' if int(mj.jnt_type[j1]) == _HINGE else 'm'} over that range"
            )
        offset = y0 + intercept - slope * x0
        couplings.append(Coupling(y, x, slope, offset, f"MJCF equality {name!r}"))
    couplings = resolve_chains(couplings)
    for c in couplings:
        if c.source in fixed:
            fixed[c.joint] = c.scaling * fixed[c.source] + c.offset
    return [c for c in couplings if c.joint not in fixed], fixed, notes


def build_model(compiled: CompiledMjcf, *, linearise: bool = False) -> MjcfModel:
    """The Pinocchio model of a compiled MJCF model (see the module docstring).

    Raises:
        ModelError: See :func:`joint_couplings`.
    """
    mujoco = import_mujoco()
    mj, label = compiled.mj, compiled.label
    couplings, fixed, notes = joint_couplings(mj, label, linearise=linearise)
    for note in notes:
        warnings.warn(note, PinfollowWarning, stacklevel=2)
    kinds = mujoco.mjtObj
    coordinates = {}
    for c in couplings:
        j = mujoco.mj_name2id(mj, kinds.mjOBJ_JOINT, c.source)
        lo, hi = (float(v) for v in mj.jnt_range[j]) if mj.jnt_limited[j] else (-math.inf, math.inf)
        coordinates[c.source] = Coordinate(c.source, int(mj.jnt_type[j]) == _HINGE, lo, hi)
    builder = TreeBuilder(couplings, coordinates)
    model = builder.model
    body_names = {_name(mujoco, mj, kinds.mjOBJ_BODY, b, "body") for b in range(mj.nbody)}
    body_joint: dict[int, int] = {0: 0}
    body_frame: dict[int, int] = {0: 0}
    body_M: dict[int, pin.SE3] = {0: pin.SE3.Identity()}
    names: dict[str, str] = {}
    for b in range(1, mj.nbody):
        parent = int(mj.body_parentid[b])
        M = body_M[parent] * _se3(mj.body_pos[b], mj.body_quat[b])
        jid = body_joint[parent]
        for j in range(int(mj.body_jntadr[b]), int(mj.body_jntadr[b] + mj.body_jntnum[b])):
            jid, M = _add_joint(mujoco, mj, builder, b, j, jid, M, fixed, names, label)
        body_joint[b], body_M[b] = jid, M
        bname = _name(mujoco, mj, kinds.mjOBJ_BODY, b, "body")
        body_frame[b] = model.addFrame(
            pin.Frame(bname, jid, body_frame[parent], M, pin.FrameType.BODY)
        )
        if mj.body_mass[b] > 0:
            R = _se3(np.zeros(3), mj.body_iquat[b]).rotation
            inertia = np.diag(np.asarray(mj.body_inertia[b], dtype=float))
            model.appendBodyToJoint(
                jid,
                pin.Inertia(
                    float(mj.body_mass[b]),
                    np.array(mj.body_ipos[b], dtype=float),
                    R @ inertia @ R.T,
                ),
                M,
            )
    site_frames = _add_sites(mujoco, mj, model, body_joint, body_frame, body_M)
    _rename_joint_frames(model, body_names)
    return MjcfModel(
        model=model,
        couplings=builder.result_couplings(),
        fixed=fixed,
        joint_names=names,
        site_frames=site_frames,
        body_joint=body_joint,
        body_placement=body_M,
        body_frame=body_frame,
        notes=notes,
    )


def _add_joint(
    mujoco: Any,
    mj: Any,
    builder: TreeBuilder,
    body: int,
    j: int,
    parent_joint: int,
    M: pin.SE3,
    fixed: dict[str, float],
    names: dict[str, str],
    label: str,
) -> tuple[int, pin.SE3]:
    """Add MuJoCo joint ``j`` of ``body`` after placement ``M``; the new joint and placement after it.

    MuJoCo moves a body by its joints in order, each about its anchor ``p`` in the frame
    the previous ones moved: ``Trans(p) · Rot(axis, q − ref) · Trans(−p)`` for a hinge,
    ``Trans(axis · (q − ref))`` for a slide, ``Trans(p) · Rot(quat) · Trans(−p)`` for a
    ball; a free joint sets the body's pose in the world.
    """
    jname = _name(mujoco, mj, mujoco.mjtObj.mjOBJ_JOINT, j, "joint")
    kind = int(mj.jnt_type[j])
    p = np.array(mj.jnt_pos[j], dtype=float)
    axis = _unit(mj.jnt_axis[j]) if kind in (_HINGE, _SLIDE) else np.zeros(3)
    ref = float(mj.qpos0[mj.jnt_qposadr[j]]) if kind in (_HINGE, _SLIDE) else 0.0
    if kind == _HINGE:
        pre, post = pin.SE3(np.eye(3), p) * _rotation(axis, -ref), pin.SE3(np.eye(3), -p)
    elif kind == _SLIDE:
        pre, post = pin.SE3(np.eye(3), -ref * axis), pin.SE3.Identity()
    elif kind == _BALL:
        pre, post = pin.SE3(np.eye(3), p), pin.SE3(np.eye(3), -p)
    else:
        if int(mj.body_parentid[body]) != 0:
            raise ModelError(f"{label}: free joint {jname!r} is on a body below another body")
        pre, post, M = pin.SE3.Identity(), pin.SE3.Identity(), pin.SE3.Identity()
    if jname in fixed:  # held by an equality: a rigid placement at its value
        v = fixed[jname]
        move = _rotation(axis, v) if kind == _HINGE else pin.SE3(np.eye(3), v * axis)
        return parent_joint, M * pre * move * post
    if kind in (_HINGE, _SLIDE):
        jm = _axis_joint(kind, axis)
        lo, hi = (float(v) for v in mj.jnt_range[j]) if mj.jnt_limited[j] else (-np.inf, np.inf)
        lower, upper = np.array([lo]), np.array([hi])
    elif kind == _BALL:
        jm, lower, upper = pin.JointModelSpherical(), None, None
    else:
        jm, lower, upper = pin.JointModelFreeFlyer(), None, None
    jid = builder.add_joint(parent_joint, jm, M * pre, jname, lower, upper)
    names[jname] = str(builder.model.names[jid])
    return jid, post


def _add_sites(
    mujoco: Any,
    mj: Any,
    model: pin.Model,
    body_joint: dict[int, int],
    body_frame: dict[int, int],
    body_M: dict[int, pin.SE3],
) -> dict[str, str]:
    """Every named site as an OP_FRAME; returns site name → frame name."""
    taken = {str(f.name) for f in model.frames}
    out: dict[str, str] = {}
    for s in range(mj.nsite):
        sname = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_SITE, s)
        if not sname:
            continue
        b = int(mj.site_bodyid[s])
        fname = sname
        if fname in taken:
            fname = f"{sname}_site"
            while fname in taken:
                fname += "_"
        taken.add(fname)
        out[str(sname)] = fname
        placement = body_M[b] * _se3(mj.site_pos[s], mj.site_quat[s])
        model.addFrame(
            pin.Frame(fname, body_joint[b], body_frame[b], placement, pin.FrameType.OP_FRAME)
        )
    return out


def _rename_joint_frames(model: pin.Model, body_names: set[str]) -> None:
    """A JOINT frame named like a body becomes ``<name>_joint`` (lookups by name need unique names)."""
    taken = {str(f.name) for f in model.frames}
    for fid in range(1, model.nframes):
        frame = model.frames[fid]
        if frame.type != pin.FrameType.JOINT or frame.name not in body_names:
            continue
        new = f"{frame.name}_joint"
        while new in taken:
            new += "_"
        taken.add(new)
        frame.name = new
        model.frames[fid] = frame


def mujoco_qpos(mj: Any, built: MjcfModel, model: pin.Model, q: np.ndarray) -> np.ndarray:
    """MuJoCo's ``qpos`` for ``q`` of ``model`` (``built.model`` after couplings, joints locked).

    Coupled joints take ``scaling · q_source + offset``; joints not in ``model`` (held by
    an equality, or locked with a value in ``built.fixed``) their fixed value; ball and
    free quaternions are reordered (MuJoCo ``w x y z``, Pinocchio ``x y z w``).
    """
    mujoco = import_mujoco()
    values = joint_values(model, q)
    qpos = np.array(mj.qpos0, dtype=float)
    for j in range(mj.njnt):
        name = _name(mujoco, mj, mujoco.mjtObj.mjOBJ_JOINT, j, "joint")
        adr = int(mj.jnt_qposadr[j])
        kind = int(mj.jnt_type[j])
        pname = built.joint_names.get(name, name)
        if kind in (_HINGE, _SLIDE):
            qpos[adr] = built.fixed[name] if name in built.fixed else values[pname]
            continue
        joint = model.joints[model.getJointId(pname)]
        seg = q[joint.idx_q : joint.idx_q + joint.nq]
        if kind == _BALL:
            qpos[adr : adr + 4] = [seg[3], seg[0], seg[1], seg[2]]
        else:
            qpos[adr : adr + 7] = [*seg[:3], seg[6], seg[3], seg[4], seg[5]]
    return qpos


def kinematics_error(
    mj: Any, built: MjcfModel, model: pin.Model, configurations: Sequence[np.ndarray]
) -> tuple[float, str]:
    """Largest difference between Pinocchio's and MuJoCo's forward kinematics, and where.

    At each configuration: the position [m] of every body (``xpos``) and named site
    (``site_xpos``) and the orientation of every body (``xmat``, element-wise [1]).

    Returns:
        The largest difference and what it was measured on.
    """
    mujoco = import_mujoco()
    data = mujoco.MjData(mj)
    pdata = model.createData()
    bodies = [
        (
            b,
            model.getFrameId(
                _name(mujoco, mj, mujoco.mjtObj.mjOBJ_BODY, b, "body"), pin.FrameType.BODY
            ),
        )
        for b in range(1, mj.nbody)
    ]
    sites = []
    for s in range(mj.nsite):
        frame = built.site_frames.get(str(mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_SITE, s)))
        if frame is not None:
            sites.append((s, model.getFrameId(frame)))
    worst, where = 0.0, "nothing"
    for k, q in enumerate(configurations):
        data.qpos[:] = mujoco_qpos(mj, built, model, q)
        mujoco.mj_kinematics(mj, data)
        pin.framesForwardKinematics(model, pdata, q)
        for b, fid in bodies:
            P = pdata.oMf[fid]
            e = max(
                float(np.abs(P.translation - data.xpos[b]).max()),
                float(np.abs(P.rotation - data.xmat[b].reshape(3, 3)).max()),
            )
            if e > worst:
                worst, where = e, f"body {model.frames[fid].name!r} at configuration {k}"
        for s, fid in sites:
            e = float(np.abs(pdata.oMf[fid].translation - data.site_xpos[s]).max())
            if e > worst:
                worst, where = e, f"site {model.frames[fid].name!r} at configuration {k}"
    return worst, where


def mesh_paths(mj: Any) -> list[Path]:
    """The file of every mesh of ``mj``, as MuJoCo resolved it."""
    raw = bytes(mj.paths)
    out = []
    for i in range(mj.nmesh):
        start = int(mj.mesh_pathadr[i])
        out.append(Path(raw[start : raw.index(b"\0", start)].decode()) if start >= 0 else Path())
    return out


def visual_model(compiled: CompiledMjcf, built: MjcfModel) -> pin.GeometryModel:
    """The visual geometry: the geoms of groups 0–2 of the bodies (not the world's).

    A mesh keeps its file (``meshPath``, read by the viewer); MuJoCo moved each mesh's
    vertices into the mesh's own inertial frame (``mesh_pos``, ``mesh_quat``), so the file
    is placed at ``geom · mesh⁻¹``. Meshes must lie in the model's own folders
    (``compiled.mesh_roots``: :func:`pinfollow.models.meshes.check_mesh_path`); formats
    other than STL, OBJ and DAE are left out.

    Raises:
        ModelError: A mesh leads outside the model's folders.
    """
    import coal

    mujoco = import_mujoco()
    mj = compiled.mj
    gm = pin.GeometryModel()
    files = mesh_paths(mj)
    for g in range(mj.ngeom):
        b = int(mj.geom_bodyid[g])
        if b == 0 or int(mj.geom_group[g]) not in VISUAL_GROUPS or mj.geom_rgba[g][3] == 0:
            continue
        kind, size = int(mj.geom_type[g]), np.asarray(mj.geom_size[g], dtype=float)
        M = built.body_placement[b] * _se3(mj.geom_pos[g], mj.geom_quat[g])
        path, scale = "", np.ones(3)
        if kind == _SPHERE:
            shape = coal.Sphere(size[0])
        elif kind == _CAPSULE:
            shape = coal.Capsule(size[0], 2 * size[1])
        elif kind == _CYLINDER:
            shape = coal.Cylinder(size[0], 2 * size[1])
        elif kind == _BOX:
            shape = coal.Box(*(2 * size))
        elif kind == _ELLIPSOID:
            shape = coal.Ellipsoid(size)
        elif kind == _MESH:
            k = int(mj.geom_dataid[g])
            file = files[k]
            if file.suffix.lower() not in MESH_SUFFIXES:
                continue
            body = _name(mujoco, mj, mujoco.mjtObj.mjOBJ_BODY, b, "body")
            check_mesh_path(Path(compiled.label), body, file.name, file, None, compiled.mesh_roots)
            scale = np.asarray(mj.mesh_scale[k], dtype=float)
            shape = coal.MeshLoader().load(str(file), scale)
            M = M * _se3(mj.mesh_pos[k], mj.mesh_quat[k]).inverse()
            path = str(file)
        else:
            continue  # planes, height fields
        name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_GEOM, g) or "geom"
        # the parent frame given: pin.buildReducedModel reads it (unset, it is out of range)
        obj = pin.GeometryObject(f"{name}_{g}", built.body_joint[b], built.body_frame[b], M, shape)
        if path:
            obj.meshPath = path
        obj.meshScale = scale
        mat = int(mj.geom_matid[g])
        obj.meshColor = np.asarray(mj.mat_rgba[mat] if mat >= 0 else mj.geom_rgba[g], dtype=float)
        gm.addGeometryObject(obj)
    return gm


@dataclass
class LoadedMjcf:
    """What :func:`load_mjcf` read: MuJoCo's model and the Pinocchio one built from it."""

    compiled: CompiledMjcf
    built: MjcfModel
    visual: pin.GeometryModel | None


def load_mjcf(
    source: str | os.PathLike[str],
    *,
    base_dir: str | os.PathLike[str] | None = None,
    package_dirs: Sequence[Path] = (),
    with_visuals: bool = False,
    linearise: bool = False,
) -> LoadedMjcf:
    """Compile an MJCF model, build its Pinocchio model and check it against MuJoCo.

    The check: every body and site at the neutral configuration and at
    :data:`CHECKED_CONFIGURATIONS` random ones within the limits, to
    :data:`KINEMATICS_TOLERANCE` (a MuJoCo feature this reader does not know shows here).

    Raises:
        ModelError: See :func:`compile_mjcf`, :func:`build_model`, :func:`visual_model`;
            the check fails.
    """
    compiled = compile_mjcf(source, base_dir, package_dirs)
    built = build_model(compiled, linearise=linearise)
    if not linearise or not built.notes:
        coupled = built.coupled()
        qs = [pin.neutral(coupled), *random_configurations(coupled, CHECKED_CONFIGURATIONS)]
        err, where = kinematics_error(compiled.mj, built, coupled, qs)
        if not err <= KINEMATICS_TOLERANCE:
            raise ModelError(
                f"{compiled.label}: Pinocchio's forward kinematics differs from MuJoCo's by "
                f"{err:.3g} (on {where}); this MJCF uses a feature pinfollow does not convert"
            )
    visual = visual_model(compiled, built) if with_visuals else None
    return LoadedMjcf(compiled=compiled, built=built, visual=visual)
