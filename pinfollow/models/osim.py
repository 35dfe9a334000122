"""OpenSim ``.osim`` models: bodies, weld, pin, slider and custom joints, linear couplings.

The file is read by the ``opensim`` package (``opensim.Model``); the Pinocchio model is
built from its joints, parents first:

* a joint places its child body at ``X_parent · X_pf · X_joint(q) · X_cf⁻¹`` (``X_pf``,
  ``X_cf``: its parent and child frames in their bodies);
* a weld joint is ``X_joint = I``, a pin joint turns about the frames' z axis, a slider
  joint slides along their x axis;
* a custom joint's spatial transform is the translation ``Σ f_k(q) a_k`` along its three
  translation axes (fixed in the parent frame), then the rotations ``f_1, f_2, f_3``
  about its rotation axes, each in the frame the previous ones turned (body-fixed); every
  axis whose function is not a constant is one Pinocchio joint;
* a coordinate is the Pinocchio joint of its name: the first axis (parents first) it
  drives with the identity function; its other axes follow it
  (``q_axis = a·q + b`` for ``f(q) = a q + b``), and so does a linear
  ``CoordinateCouplerConstraint``'s dependent coordinate (mimic joints:
  :mod:`pinfollow.models.coupling`); a locked coordinate is fixed at its default value;
* bodies are BODY frames, markers OP_FRAMEs (a marker named like a body is
  ``<name>_marker``).

Not converted: muscles, forces, wrapping surfaces, contact geometry and meshes (OpenSim's
``.vtp`` files): the kinematics only. A non-linear function (a spline) is refused by name,
or, when asked, replaced by its least-squares line over the coordinate's range with the
largest error said in a warning. :func:`kinematics_error` compares every body and marker
with OpenSim's own forward kinematics; :func:`load_osim` runs it on every model it loads.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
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

#: What to install for OpenSim models.
OPENSIM_EXTRA = "pip install 'pinfollow[opensim]'"
#: Largest distance allowed between Pinocchio's and OpenSim's bodies and markers [m].
KINEMATICS_TOLERANCE = 1e-9
#: Configurations :func:`load_osim` compares with OpenSim.
CHECKED_CONFIGURATIONS = 3
#: The joint types converted.
JOINT_TYPES = ("WeldJoint", "PinJoint", "SliderJoint", "CustomJoint")

_AXES = ("rotation1", "rotation2", "rotation3", "translation1", "translation2", "translation3")
_TRANSLATIONAL = 2  # Coordinate.MotionType


def import_opensim() -> Any:
    """The ``opensim`` module, quiet; :class:`ModelError` naming the extra when it is missing."""
    try:
        import opensim
    except ImportError as exc:
        raise ModelError(
            f"an OpenSim model needs OpenSim, which is not installed: {OPENSIM_EXTRA}"
        ) from exc
    opensim.Logger.setLevelString("error")  # no "[info] Loaded model ..." lines
    opensim.Logger.removeFileSink()  # and no opensim.log in the working folder
    return opensim


def _vec(v: Any) -> np.ndarray:
    return np.array([v.get(i) for i in range(3)], dtype=float)


def _transform(t: Any) -> pin.SE3:
    R = t.R()
    return pin.SE3(np.array([[R.get(i, j) for j in range(3)] for i in range(3)]), _vec(t.p()))


def _move(rotational: bool, axis: np.ndarray, value: float) -> pin.SE3:
    if rotational:
        return pin.SE3(pin.AngleAxis(value, axis).matrix(), np.zeros(3))
    return pin.SE3(np.eye(3), value * axis)


@dataclass(frozen=True)
class _Axis:
    """One moving axis of a joint: ``value = scaling * coordinate + offset``."""

    joint: str
    name: str
    rotational: bool
    axis: np.ndarray
    coordinate: str
    scaling: float
    offset: float


#: A joint's motion, in order: moving axes and rigid placements between them.
_Motion = list["_Axis | pin.SE3"]


@dataclass
class OsimModel:
    """A Pinocchio model built from an OpenSim model.

    Attributes:
        model: The full model, couplings not applied (see :meth:`coupled`).
        couplings: The coupled joints, by their Pinocchio names (sources independent).
        coordinates: The coordinates of the model: each is the Pinocchio joint of its
            name (the joint of the axis it drives may then be ``<name>_joint``).
        derived: Coordinates with no joint of their own (every axis they drive is scaled)
            that follow another: name → ``(source, scaling, offset)``.
        fixed: Locked coordinates (and those following them) at their values [rad or m].
        marker_frames: Marker name → frame name.
        notes: What was approximated (linearised functions), as warned.
    """

    model: pin.Model
    couplings: list[Coupling]
    coordinates: list[str]
    derived: dict[str, tuple[str, float, float]]
    fixed: dict[str, float]
    marker_frames: dict[str, str]
    notes: list[str] = field(default_factory=list)

    def coupled(self) -> pin.Model:
        """The model with its couplings applied (mimic joints)."""
        return apply_couplings(self.model, self.couplings)


def read_osim(path: Path) -> tuple[Any, Any]:
    """``(opensim.Model, state)`` of an .osim file, after ``initSystem``.

    Raises:
        ModelError: OpenSim is missing, the file is missing, or OpenSim rejects it.
    """
    opensim = import_opensim()
    if not path.is_file():
        what = "is not a file" if path.exists() else "not found"
        raise ModelError(f"{path}: OpenSim model file {what}")
    try:
        model = opensim.Model(str(path))
        state = model.initSystem()
    except RuntimeError as exc:
        reason = " ".join(str(exc).split())
        raise ModelError(f"{path}: OpenSim cannot read this model: {reason}") from exc
    return model, state


def _linear(
    fn: Any, where: str, span: tuple[float, float], linearise: bool, notes: list[str]
) -> tuple[float, float]:
    """``(a, b)`` with ``fn(x) = a x + b``; a non-linear function refused, or fitted over ``span``."""
    opensim = import_opensim()
    kind = str(fn.getConcreteClassName())
    if kind == "LinearFunction":
        f = opensim.LinearFunction.safeDownCast(fn)
        return float(f.getSlope()), float(f.getIntercept())
    if kind == "Constant":
        return 0.0, float(opensim.Constant.safeDownCast(fn).getValue())
    if kind == "MultiplierFunction":
        f = opensim.MultiplierFunction.safeDownCast(fn)
        a, b = _linear(f.getFunction(), where, span, linearise, notes)
        return float(f.getScale()) * a, float(f.getScale()) * b
    if kind == "PolynomialFunction":
        c = opensim.PolynomialFunction.safeDownCast(fn).getCoefficients()
        coefs = [float(c.get(i)) for i in range(c.size())]  # highest degree first
        if all(v == 0 for v in coefs[:-2]):
            a, b = ([0.0, 0.0] + coefs)[-2:]
            return a, b
    lo, hi = span
    if not linearise:
        raise ModelError(
            f"{where}: its function is a {kind}, not linear; pinfollow takes linear couplings, "
            "q = q0 + C q_r. Set model.nonlinear_couplings: linearise to use the "
            "least-squares line over the coordinate's range"
        )
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ModelError(f"{where}: its function is a {kind} over no range to linearise it over")
    xs = np.linspace(lo, hi, 401)
    arg = opensim.Vector(1, 0.0)
    ys = np.empty_like(xs)
    for i, v in enumerate(xs):
        arg.set(0, float(v))
        ys[i] = fn.calcValue(arg)
    fit = np.polyfit(xs, ys, 1)
    err = float(np.max(np.abs(np.polyval(fit, xs) - ys)))
    notes.append(
        f"{where}: its {kind} is linearised over the coordinate's range [{lo:g}, {hi:g}] "
        f"as {fit[0]:.6g}·q + {fit[1]:.6g}, off by up to {err:.3g} over that range"
    )
    return float(fit[0]), float(fit[1])


def _tree_order(osim: Any, label: str) -> list[Any]:
    """The joints, each after the joint of its parent body."""
    joints = [osim.getJointSet().get(i) for i in range(osim.getJointSet().getSize())]
    placed = {osim.getGround().getName()}
    ordered = []
    while joints:
        ready = [j for j in joints if j.getParentFrame().findBaseFrame().getName() in placed]
        if not ready:
            left = ", ".join(str(j.getName()) for j in joints)
            raise ModelError(f"{label}: joints {left} do not hang from the ground")
        for j in ready:
            ordered.append(j)
            placed.add(j.getChildFrame().findBaseFrame().getName())
            joints.remove(j)
    return ordered


def _joint_motion(
    joint: Any,
    label: str,
    ranges: dict[str, tuple[float, float]],
    linearise: bool,
    notes: list[str],
) -> _Motion:
    """The moving axes and rigid placements of a joint, in order (see the module docstring)."""
    opensim = import_opensim()
    kind = str(joint.getConcreteClassName())
    name = str(joint.getName())
    where = f"{label}: joint {name!r}"
    if kind == "WeldJoint":
        return []
    if kind in ("PinJoint", "SliderJoint"):
        rot = kind == "PinJoint"
        axis = np.array([0.0, 0.0, 1.0]) if rot else np.array([1.0, 0.0, 0.0])
        coord = str(joint.get_coordinates(0).getName())
        return [_Axis(name, "rotation" if rot else "translation", rot, axis, coord, 1.0, 0.0)]
    if kind != "CustomJoint":
        raise ModelError(f"{where} is a {kind}; pinfollow converts {', '.join(JOINT_TYPES)}")
    st = opensim.CustomJoint.safeDownCast(joint).getSpatialTransform()
    translations: _Motion = []
    rotations: _Motion = []
    for i in range(6):
        ax = st.getTransformAxis(i)
        if not ax.hasFunction():
            continue
        rotational = i < 3
        axis = _vec(ax.getAxis())
        axis = axis / np.linalg.norm(axis)
        arr = ax.getCoordinateNamesInArray()
        coords = [str(arr.get(k)) for k in range(arr.getSize())]
        axis_where = f"{where}, {_AXES[i]}"
        if len(coords) > 1:
            raise ModelError(
                f"{axis_where}: driven by {len(coords)} coordinates ({', '.join(coords)}); "
                "pinfollow takes one"
            )
        item: _Axis | pin.SE3
        if not coords:
            _, b = _linear(ax.get_function(), axis_where, (0.0, 0.0), False, notes)
            item = _move(rotational, axis, b)
        else:
            a, b = _linear(ax.get_function(), axis_where, ranges[coords[0]], linearise, notes)
            item = _Axis(name, _AXES[i], rotational, axis, coords[0], a, b)
        (rotations if rotational else translations).append(item)
    return translations + rotations


def _couplers(
    osim: Any, label: str, ranges: dict[str, tuple[float, float]], linearise: bool, notes: list[str]
) -> dict[str, tuple[str, float, float]]:
    """The enforced constraints: dependent coordinate → ``(independent, a, b)``."""
    opensim = import_opensim()
    out: dict[str, tuple[str, float, float]] = {}
    cset = osim.getConstraintSet()
    for i in range(cset.getSize()):
        con = cset.get(i)
        if not con.get_isEnforced():
            continue
        kind = str(con.getConcreteClassName())
        where = f"{label}: constraint {con.getName()!r}"
        if kind != "CoordinateCouplerConstraint":
            raise ModelError(
                f"{where} is a {kind}; pinfollow takes CoordinateCouplerConstraint only "
                "(the others close loops)"
            )
        cc = opensim.CoordinateCouplerConstraint.safeDownCast(con)
        arr = cc.getIndependentCoordinateNames()
        independent = [str(arr.get(k)) for k in range(arr.getSize())]
        if len(independent) != 1:
            raise ModelError(
                f"{where}: {len(independent)} independent coordinates "
                f"({', '.join(independent)}); pinfollow takes one"
            )
        a, b = _linear(cc.getFunction(), where, ranges[independent[0]], linearise, notes)
        out[str(cc.getDependentCoordinateName())] = (independent[0], a, b)
    return out


def build_model(osim: Any, label: str, *, linearise: bool = False) -> OsimModel:
    """The Pinocchio model of an OpenSim model (see the module docstring).

    Raises:
        ModelError: A joint type other than :data:`JOINT_TYPES`, an axis driven by several
            coordinates, a non-linear function or coupler (unless ``linearise``), a
            constraint other than a coupler with one independent coordinate.
    """
    opensim = import_opensim()
    notes: list[str] = []
    cs = osim.getCoordinateSet()
    coords = {str(cs.get(i).getName()): cs.get(i) for i in range(cs.getSize())}
    ranges = {n: (float(c.getRangeMin()), float(c.getRangeMax())) for n, c in coords.items()}
    fixed = {n: float(c.getDefaultValue()) for n, c in coords.items() if c.get_locked()}
    ordered = _tree_order(osim, label)
    motions = {str(j.getName()): _joint_motion(j, label, ranges, linearise, notes) for j in ordered}
    coupler = _couplers(osim, label, ranges, linearise, notes)
    for dep, (src, a, b) in coupler.items():
        if src in fixed and dep not in fixed:
            fixed[dep] = a * fixed[src] + b

    # a coordinate's own joint: its first axis with the identity function
    own: dict[str, tuple[str, str]] = {}
    for jname, motion in motions.items():
        for m in motion:
            if isinstance(m, _Axis) and (m.scaling, m.offset) == (1.0, 0.0):
                own.setdefault(m.coordinate, (jname, m.name))
    axis_names: dict[tuple[str, str], str] = {}
    couplings: list[Coupling] = []
    for jname, motion in motions.items():
        for m in motion:
            if not isinstance(m, _Axis) or m.coordinate in fixed:
                continue
            if own.get(m.coordinate) == (jname, m.name):
                axis_names[(jname, m.name)] = m.coordinate
            else:
                axis_names[(jname, m.name)] = f"{jname}_{m.name}"
                origin = f"custom joint {jname!r}, {m.name}"
                couplings.append(
                    Coupling(axis_names[(jname, m.name)], m.coordinate, m.scaling, m.offset, origin)
                )
    for dep, (src, a, b) in coupler.items():
        if dep not in fixed:
            couplings.append(Coupling(dep, src, a, b, f"CoordinateCouplerConstraint on {dep!r}"))
    couplings = resolve_chains(couplings)
    joints = set(axis_names.values())
    derived = {c.joint: (c.source, c.scaling, c.offset) for c in couplings if c.joint not in joints}
    couplings = [c for c in couplings if c.joint in joints]
    coordinates = {
        c.source: Coordinate(
            c.source, coords[c.source].getMotionType() != _TRANSLATIONAL, *ranges[c.source]
        )
        for c in couplings
    }

    builder = TreeBuilder(couplings, coordinates)
    model = builder.model
    ground = str(osim.getGround().getName())
    body_joint: dict[str, int] = {ground: 0}
    body_M: dict[str, pin.SE3] = {ground: pin.SE3.Identity()}
    body_frame: dict[str, int] = {ground: 0}
    for j in ordered:
        pf, cf = j.getParentFrame(), j.getChildFrame()
        parent, child = str(pf.findBaseFrame().getName()), str(cf.findBaseFrame().getName())
        M = body_M[parent] * _transform(pf.findTransformInBaseFrame())
        jid = body_joint[parent]
        for m in motions[str(j.getName())]:
            if isinstance(m, pin.SE3):
                M = M * m
            elif m.coordinate in fixed:
                M = M * _move(m.rotational, m.axis, m.scaling * fixed[m.coordinate] + m.offset)
            else:
                name = axis_names[(str(j.getName()), m.name)]
                jm = (
                    pin.JointModelRevoluteUnaligned(m.axis)
                    if m.rotational
                    else pin.JointModelPrismaticUnaligned(m.axis)
                )
                lo, hi = ranges[m.coordinate] if name == m.coordinate else (-np.inf, np.inf)
                jid = builder.add_joint(jid, jm, M, name, np.array([lo]), np.array([hi]))
                M = pin.SE3.Identity()
        M = M * _transform(cf.findTransformInBaseFrame()).inverse()
        body_joint[child], body_M[child] = jid, M
        body_frame[child] = model.addFrame(
            pin.Frame(child, jid, body_frame[parent], M, pin.FrameType.BODY)
        )
        body = opensim.Body.safeDownCast(cf.findBaseFrame())
        if body is not None and body.getMass() > 0:
            inertia = body.getInertia()
            mo, pr = _vec(inertia.getMoments()), _vec(inertia.getProducts())
            rot = np.array([[mo[0], pr[0], pr[1]], [pr[0], mo[1], pr[2]], [pr[1], pr[2], mo[2]]])
            model.appendBodyToJoint(
                jid, pin.Inertia(float(body.getMass()), _vec(body.getMassCenter()), rot), M
            )
    marker_frames = _add_markers(osim, model, body_joint, body_frame, body_M)
    for note in notes:
        warnings.warn(note, PinfollowWarning, stacklevel=2)
    return OsimModel(
        model=model,
        couplings=builder.result_couplings(),
        coordinates=[n for n in coords if n not in fixed and n not in derived],
        derived=derived,
        fixed=fixed,
        marker_frames=marker_frames,
        notes=notes,
    )


def _add_markers(
    osim: Any,
    model: pin.Model,
    body_joint: dict[str, int],
    body_frame: dict[str, int],
    body_M: dict[str, pin.SE3],
) -> dict[str, str]:
    """Every marker as an OP_FRAME; returns marker name → frame name."""
    taken = {str(f.name) for f in model.frames}
    out: dict[str, str] = {}
    ms = osim.getMarkerSet()
    for i in range(ms.getSize()):
        marker = ms.get(i)
        frame = marker.getParentFrame()
        base = str(frame.findBaseFrame().getName())
        X = _transform(frame.findTransformInBaseFrame()) * pin.SE3(
            np.eye(3), _vec(marker.get_location())
        )
        name = str(marker.getName())
        fname = name if name not in taken else f"{name}_marker"
        taken.add(fname)
        out[name] = fname
        model.addFrame(
            pin.Frame(
                fname, body_joint[base], body_frame[base], body_M[base] * X, pin.FrameType.OP_FRAME
            )
        )
    return out


def coordinate_values(built: OsimModel, model: pin.Model, q: np.ndarray) -> dict[str, float]:
    """The value of every OpenSim coordinate at ``q`` of ``model`` [rad or m]."""
    values = joint_values(model, q)
    out = dict(built.fixed)
    for name in built.coordinates:
        out[name] = values[name]
    for name, (src, a, b) in built.derived.items():
        out[name] = a * out[src] + b
    return out


def kinematics_error(
    built: OsimModel, osim: Any, state: Any, model: pin.Model, configurations: Sequence[np.ndarray]
) -> tuple[float, str]:
    """Largest difference between Pinocchio's and OpenSim's forward kinematics, and where.

    Each configuration sets every coordinate (a dependent one by its coupler, so that the
    state meets the constraints) and realises the positions; compared: every body's
    position [m] and orientation (element-wise [1]) and every marker's position [m].
    """
    pdata = model.createData()
    cs = osim.getCoordinateSet()
    bodies = osim.getBodySet()
    markers = osim.getMarkerSet()
    worst, where = 0.0, "nothing"
    for k, q in enumerate(configurations):
        values = coordinate_values(built, model, q)
        for i in range(cs.getSize()):
            c = cs.get(i)
            c.setValue(state, values[str(c.getName())], False)
        osim.realizePosition(state)
        pin.framesForwardKinematics(model, pdata, q)
        for i in range(bodies.getSize()):
            b = bodies.get(i)
            X = _transform(b.getTransformInGround(state))
            P = pdata.oMf[model.getFrameId(str(b.getName()), pin.FrameType.BODY)]
            e = max(
                float(np.abs(P.translation - X.translation).max()),
                float(np.abs(P.rotation - X.rotation).max()),
            )
            if e > worst:
                worst, where = e, f"body {b.getName()!r} at configuration {k}"
        for i in range(markers.getSize()):
            mk = markers.get(i)
            x = _vec(mk.getLocationInGround(state))
            fid = model.getFrameId(built.marker_frames[str(mk.getName())])
            e = float(np.abs(pdata.oMf[fid].translation - x).max())
            if e > worst:
                worst, where = e, f"marker {mk.getName()!r} at configuration {k}"
    return worst, where


@dataclass
class LoadedOsim:
    """What :func:`load_osim` read: the OpenSim model, its state and the Pinocchio model."""

    path: Path
    osim: Any
    state: Any
    built: OsimModel


def load_osim(path: Path, *, linearise: bool = False) -> LoadedOsim:
    """Read an .osim file, build its Pinocchio model and check it against OpenSim.

    The check: every body and marker at :data:`CHECKED_CONFIGURATIONS` random
    configurations within the limits, to :data:`KINEMATICS_TOLERANCE` (left out when a
    function was linearised: the model then differs from OpenSim's by design).

    Raises:
        ModelError: See :func:`read_osim` and :func:`build_model`; the check fails.
    """
    osim, state = read_osim(path)
    built = build_model(osim, str(path), linearise=linearise)
    if not built.notes:
        coupled = built.coupled()
        qs = random_configurations(coupled, CHECKED_CONFIGURATIONS)
        err, where = kinematics_error(built, osim, state, coupled, qs)
        if not err <= KINEMATICS_TOLERANCE:
            raise ModelError(
                f"{path}: Pinocchio's forward kinematics differs from OpenSim's by {err:.3g} "
                f"(on {where}); this model uses a feature pinfollow does not convert"
            )
    return LoadedOsim(path=path, osim=osim, state=state, built=built)
