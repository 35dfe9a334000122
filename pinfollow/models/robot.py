"""Robot models: URDF → Pinocchio model, with package dirs, free-flyer root and locked joints.

A :class:`Robot` holds a Pinocchio ``Model`` (after joints were locked), and the visual
model only when it was asked for. Models are read by Pinocchio's strict URDF parser; a
file it rejects raises :class:`~pinfollow.errors.ModelError` naming the file and, where
the parser said why, the reason.
"""

from __future__ import annotations

import contextlib
import difflib
import os
import re
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import ModelError, UnknownJointError
from .catalog import (
    BUNDLED_URDF_DIR,
    EXAMPLE_ROBOT_DATA_DIST,
    EXAMPLE_ROBOT_DATA_MODELS,
    package_dirs_for,
    resolve_named_model,
)
from .coupling import Coupling, apply_couplings, coupled_description, locked_with_followers
from .meshes import check_geometry_paths, check_mesh_files, mesh_roots
from .placement import place_base
from .urdf_check import check_urdf_file

if TYPE_CHECKING:
    from .attach import Attachment


@dataclass(frozen=True)
class Device:
    """A device attached to the main model.

    Attributes:
        attachment: Where and how it is attached (names carry ``attachment.prefix``).
        urdf_path: The device's URDF file.
    """

    attachment: Attachment
    urdf_path: Path


@dataclass
class Robot:
    """A kinematic model ready for the controller.

    Attributes:
        model: The Pinocchio model, locked joints already removed.
        urdf_path: The file the model was read from (a URDF, an MJCF or an .osim file).
        visual_model: The visual geometry model, or ``None`` when not asked for.
        locked: The joints removed from the model and the values they are held at
            (configuration vectors of the joint, length nq of the joint).
        package_dirs: Folders searched for ``package://`` meshes.
        base_placement: Pose of the URDF's root in the world (applied after loading).
        devices: The attached devices, in the order they were attached.
        mesh_roots: Folders the main model's meshes may come from
            (:func:`pinfollow.models.meshes.mesh_roots`).
        model_format: ``urdf``, ``mjcf`` or ``osim``: what the main model was read from.
        model_spec: The model as the config names it, resolved (an absolute path, or a
            name such as ``myo-sim:myoarm``, whose ``urdf_path`` is then the folder of
            the package's models).
        couplings: The coupled joints of the model, mimic joints of their sources
            (:mod:`pinfollow.models.coupling`; MJCF and OpenSim models).
    """

    model: pin.Model
    urdf_path: Path
    visual_model: pin.GeometryModel | None = None
    locked: dict[str, np.ndarray] = field(default_factory=dict)
    package_dirs: list[Path] = field(default_factory=list)
    base_placement: pin.SE3 = field(default_factory=pin.SE3.Identity)
    devices: list[Device] = field(default_factory=list)
    mesh_roots: list[Path] = field(default_factory=list)
    model_format: str = "urdf"
    model_spec: str = ""
    couplings: tuple[Coupling, ...] = ()

    @property
    def joint_names(self) -> list[str]:
        """Names of the model's joints, in model order, without ``universe``."""
        return [str(n) for n in self.model.names[1:]]

    @property
    def frame_names(self) -> list[str]:
        """Names of every frame of the model."""
        return [str(f.name) for f in self.model.frames]

    def joint_id(self, name: str) -> int:
        """Index of joint ``name`` in the model; :class:`UnknownJointError` if absent."""
        if not self.model.existJointName(name):
            raise UnknownJointError(name, self.joint_names)
        return int(self.model.getJointId(name))

    def neutral(self) -> np.ndarray:
        """The neutral configuration of the model."""
        return pin.neutral(self.model)


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 (urdfdom writes its reasons there)."""
    out: list[str] = []
    try:
        fd = os.dup(2)
    except OSError:  # no stderr at all
        yield out
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(fd, 2)
            os.close(fd)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace"))


def _parser_reason(text: str) -> str:
    """The first "Error: ..." line urdfdom printed, without its source location."""
    lines = [ln.strip() for ln in text.splitlines()]
    reasons = [re.sub(r"^Error:\s*", "", ln) for ln in lines if ln.startswith("Error")]
    return reasons[0] if reasons else ""


def joint_configuration(
    model: pin.Model, joint_id: int, value: float | Sequence[float]
) -> np.ndarray:
    """Configuration vector (length nq of the joint) for a joint value given by a user.

    A scalar is an angle or a displacement: for a one-coordinate joint it is the value
    itself, for a continuous joint (nq = 2, nv = 1) it becomes ``[cos, sin]``. A sequence
    must have the joint's nq entries.

    Raises:
        ModelError: When the value does not fit the joint.
    """
    joint = model.joints[joint_id]
    name = model.names[joint_id]
    coupled_error(model, joint_id)
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == joint.nq:
        return arr.copy()
    if arr.size == 1 and joint.nq == 2 and joint.nv == 1:
        return np.array([np.cos(arr[0]), np.sin(arr[0])])
    raise ModelError(
        f"joint {name!r} has {joint.nq} configuration coordinates; got {arr.size} value(s)"
    )


def coupled_error(model: pin.Model, joint_id: int) -> None:
    """Refuse a coupled joint where a coordinate is expected, naming the one it follows.

    Raises:
        ModelError: Joint ``joint_id`` is a mimic joint (it has no coordinate of its own).
    """
    problem = coupled_description(model, joint_id)
    if problem is not None:
        raise ModelError(problem)


def resolve_urdf_path(
    spec: str | os.PathLike[str], base_dir: str | os.PathLike[str] | None
) -> Path:
    """Turn a model spec into a URDF file path.

    ``spec`` is a path (relative paths are relative to ``base_dir``, the folder of the
    config file) or the name of a bundled model (``sagittal_arm``). Named models of other
    sources (``example-robot-data:ur5``) are resolved by :mod:`pinfollow.models.catalog`.

    Raises:
        ModelError: When no file can be found for ``spec``.
    """
    text = os.fspath(spec)
    if ":" in text and not Path(text).exists() and not re.match(r"^[A-Za-z]:[\\/]", text):
        return resolve_named_model(text)
    path = Path(text).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    if path.is_file():
        return path.resolve()
    if path.suffix == "" and (BUNDLED_URDF_DIR / f"{text}.urdf").is_file():
        return (BUNDLED_URDF_DIR / f"{text}.urdf").resolve()
    if path.exists():
        raise ModelError(f"{path.resolve()}: is not a file")
    bundled = sorted(p.stem for p in BUNDLED_URDF_DIR.glob("*.urdf"))
    erd = list(EXAMPLE_ROBOT_DATA_MODELS)
    named = {n: n for n in bundled} | {n: f"{EXAMPLE_ROBOT_DATA_DIST}:{n}" for n in erd}
    close = difflib.get_close_matches(path.stem, list(named), n=3, cutoff=0.5)
    hint = f" Did you mean {' or '.join(repr(named[c]) for c in close)}?" if close else ""
    raise ModelError(
        f"{text}: URDF file not found (looked for {path.resolve()}).{hint} Models a config can "
        f"name: {', '.join(bundled)} (bundled); {EXAMPLE_ROBOT_DATA_DIST}:NAME with NAME one of "
        f"{', '.join(erd)} ('pinfollow models' lists them with their files)"
    )


def load_robot(
    urdf: str | os.PathLike[str] | None = None,
    *,
    mjcf: str | os.PathLike[str] | None = None,
    osim: str | os.PathLike[str] | None = None,
    base_dir: str | os.PathLike[str] | None = None,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    free_flyer: bool = False,
    locked: Mapping[str, float | Sequence[float]] | None = None,
    with_visuals: bool = False,
    base_placement: pin.SE3 | None = None,
    attach: Sequence[Attachment] = (),
    linearise: bool = False,
) -> Robot:
    """Load a URDF, MJCF or OpenSim model into Pinocchio, place it, attach devices, lock joints.

    The steps run in this order: read the model (strictly), move its root by
    ``base_placement``, append each attachment (names prefixed), lock joints, then make
    the coupled joints mimic joints of the coordinates they follow
    (:func:`pinfollow.models.coupling.apply_couplings`). So ``locked`` may name joints of
    the devices (with their prefix); locking a coordinate holds the joints that follow it.

    Args:
        urdf: Path of the URDF file (relative to ``base_dir``) or a model name.
        mjcf: Instead of ``urdf``: an MJCF file or a named myo-sim model
            (``myo-sim:myoarm``; :mod:`pinfollow.models.mjcf`, the ``biomech`` extra).
        osim: Instead of ``urdf``: an OpenSim ``.osim`` file (:mod:`pinfollow.models.osim`,
            the ``opensim`` extra).
        base_dir: Folder relative paths are taken from (the config file's folder).
        package_dirs: Folders searched for ``package://`` mesh URIs (relative to
            ``base_dir``). The URDF's own folder and its parents are always searched.
            For an MJCF model, more folders its meshes may come from.
        free_flyer: Give the model a free-flyer root joint (nq = 7, nv = 6; URDF only).
        locked: Joints to remove from the model, held at the given value
            (see :func:`joint_configuration`), with ``pin.buildReducedModel``.
        with_visuals: Also build the visual geometry model (meshes must be found).
        base_placement: Pose of the model's world in the world of the scene [m, rad]
            (see :func:`pinfollow.models.placement.place_base`); ``None`` for the identity.
        attach: Devices to fix to frames of the model (see :mod:`pinfollow.models.attach`).
        linearise: Replace a non-linear coupling by its least-squares line over its range,
            with a warning that says its largest error (else it is refused).

    Returns:
        The loaded robot.

    Raises:
        ModelError: A file is missing, Pinocchio (or MuJoCo, OpenSim) rejects it, it has a
            zero axis or a closed loop, a mesh is missing, two attachments have clashing
            names, a coupling is not linear, or a coupled joint is locked by itself.
        UnknownJointError: A locked joint is not in the model.
        UnknownFrameError: An attachment's parent frame is not in the model.
    """
    given = [k for k, v in (("urdf", urdf), ("mjcf", mjcf), ("osim", osim)) if v is not None]
    if len(given) != 1:
        raise ModelError(
            "give one model: urdf, mjcf or osim" + (f" (got {', '.join(given)})" if given else "")
        )
    user_dirs = _user_dirs(package_dirs, base_dir)
    couplings: list[Coupling] = []
    if urdf is not None:
        fmt, spec_text = "urdf", ""
        path = resolve_urdf_path(urdf, base_dir)
        dirs = user_dirs + default_package_dirs(path)
        roots = mesh_roots(path, user_dirs)
        model = read_model(path, free_flyer=free_flyer)
        visual = load_visual_model(model, path, dirs, roots) if with_visuals else None
        spec_text = str(path)
    else:
        if free_flyer:
            raise ModelError("free_flyer applies to a URDF model only")
        fmt = "mjcf" if mjcf is not None else "osim"
        model, visual, path, spec_text, roots, couplings = _read_biomech(
            mjcf, osim, base_dir, user_dirs, with_visuals, linearise
        )
        dirs = list(user_dirs)

    placement = pin.SE3.Identity() if base_placement is None else base_placement
    if base_placement is not None:
        place_base(model, placement, visual)

    devices: list[Device] = []
    if attach:
        from .attach import (
            append_device,
            prefix_names,
            resolve_device_dirs,
        )

        for attachment in attach:
            dev_path = resolve_urdf_path(attachment.urdf, base_dir)
            configured = [Path(d) for d in resolve_device_dirs(attachment, base_dir)]
            dev_dirs = configured + default_package_dirs(dev_path)
            device = read_model(dev_path)
            device_visual = None
            if with_visuals:
                dev_roots = mesh_roots(dev_path, configured)
                device_visual = load_visual_model(device, dev_path, dev_dirs, dev_roots)
            prefix_names(device, attachment.prefix, device_visual)
            model, visual = append_device(
                model, visual, device, device_visual, attachment, dev_path
            )
            devices.append(Device(attachment=attachment, urdf_path=dev_path))
            dirs += [d for d in dev_dirs if d not in dirs]

    locked_values: dict[str, np.ndarray] = {}
    if locked:
        held = dict(locked)
        if couplings:
            scalars = {k: float(np.asarray(v, dtype=float).reshape(-1)[0]) for k, v in held.items()}
            followers = locked_with_followers(couplings, scalars)
            held.update({k: v for k, v in followers.items() if k not in held})
        model, visual, locked_values = _lock_joints(model, visual, held)
        couplings = [c for c in couplings if c.joint not in locked_values]
    if couplings:
        model = apply_couplings(model, couplings)
    return Robot(
        model=model,
        urdf_path=path,
        visual_model=visual,
        locked=locked_values,
        package_dirs=dirs,
        base_placement=placement,
        devices=devices,
        mesh_roots=roots,
        model_format=fmt,
        model_spec=spec_text,
        couplings=tuple(couplings),
    )


def _read_biomech(
    mjcf: str | os.PathLike[str] | None,
    osim: str | os.PathLike[str] | None,
    base_dir: str | os.PathLike[str] | None,
    user_dirs: list[Path],
    with_visuals: bool,
    linearise: bool,
) -> tuple[pin.Model, pin.GeometryModel | None, Path, str, list[Path], list[Coupling]]:
    """Read an MJCF or OpenSim model: the full model (couplings not applied) and what goes with it."""
    if mjcf is not None:
        from .mjcf import load_mjcf

        loaded = load_mjcf(
            mjcf,
            base_dir=base_dir,
            package_dirs=user_dirs,
            with_visuals=with_visuals,
            linearise=linearise,
        )
        compiled = loaded.compiled
        path = compiled.path if compiled.path is not None else compiled.mesh_roots[0]
        spec_text = str(compiled.path) if compiled.path is not None else compiled.label
        roots = list(compiled.mesh_roots)
        return loaded.built.model, loaded.visual, path, spec_text, roots, loaded.built.couplings
    from .osim import load_osim

    assert osim is not None
    file = Path(os.fspath(osim)).expanduser()
    if not file.is_absolute() and base_dir is not None:
        file = Path(base_dir) / file
    loaded_osim = load_osim(file.resolve(), linearise=linearise)
    visual = pin.GeometryModel() if with_visuals else None  # OpenSim's meshes are not converted
    path = loaded_osim.path
    built = loaded_osim.built
    return built.model, visual, path, str(path), [path.parent], built.couplings


def _user_dirs(
    package_dirs: Sequence[str | os.PathLike[str]], base_dir: str | os.PathLike[str] | None
) -> list[Path]:
    out = []
    for d in package_dirs:
        path = Path(d).expanduser()
        if base_dir is not None and not path.is_absolute():
            path = Path(base_dir) / path
        out.append(path)
    return out


def read_model(path: Path, *, free_flyer: bool = False) -> pin.Model:
    """Check a URDF's tree (:func:`pinfollow.models.urdf_check.check_urdf_file`), then read it with Pinocchio.

    The check runs first, with a parser that expands no entity: a file whose joints
    form a cycle would crash Pinocchio's parser. A joint frame named like a link is
    renamed ``<name>_joint`` (see :func:`disambiguate_frames`), so every
    frame name is unique.

    Raises:
        ModelError: The file cannot be read safely (a DTD, too large, too deep), its
            joints form a cycle or a closed loop, a joint has a zero axis, or Pinocchio
            rejects it (the parser's reason is in the message).
    """
    check_urdf_file(path)
    with _captured_stderr() as err:
        try:
            if free_flyer:
                model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
            else:
                model = pin.buildModelFromUrdf(str(path))
        except (ValueError, RuntimeError) as exc:
            failure: Exception | None = exc
        else:
            failure = None
    if failure is not None:
        reason = _parser_reason(err[0] if err else "") or str(failure)
        if "root link" in reason:
            reason += " (a URDF is one tree of links with exactly one root link)"
        raise ModelError(f"{path}: Pinocchio cannot read this URDF: {reason}") from failure
    disambiguate_frames(model)
    return model


def default_package_dirs(urdf_path: Path) -> list[Path]:
    """Folders from which ``package://NAME/...`` in ``urdf_path`` can be resolved.

    For ``.../robots/ur_description/urdf/ur5.urdf`` these are the URDF's folder and its
    ancestors up to four levels, which covers the usual ``NAME/urdf/file.urdf`` layouts.
    """
    parents = [urdf_path.parent, *list(urdf_path.parents)[1:5]]
    found = [p for p in parents if p.is_dir()]
    return found + [p for p in package_dirs_for(urdf_path) if p not in found]


def load_visual_model(
    model: pin.Model, path: Path, dirs: Sequence[Path], roots: Sequence[Path]
) -> pin.GeometryModel:
    """Build the visual model of a URDF, its meshes read only from inside ``roots``.

    Args:
        model: The model the geometries are attached to (by joint and frame name).
        path: The URDF.
        dirs: Folders searched for ``package://`` and relative mesh names.
        roots: Folders the mesh files may resolve into (:func:`pinfollow.models.meshes.mesh_roots`).

    Raises:
        ModelError: A mesh leads outside ``roots`` or is not a regular file (checked
            before Pinocchio opens it, and on the paths it resolved), or Pinocchio cannot
            build the model (a missing mesh).
    """
    tree = check_urdf_file(path)
    approved = check_mesh_files(tree, dirs, roots)
    with _captured_stderr() as err:
        try:
            visual = pin.buildGeomFromUrdf(
                model, str(path), pin.GeometryType.VISUAL, package_dirs=[str(d) for d in dirs]
            )
        except (ValueError, RuntimeError) as exc:
            failure: Exception | None = exc
        else:
            failure = None
    if failure is not None:
        reason = str(failure).strip() or _parser_reason(err[0] if err else "")
        raise ModelError(
            f"{path}: cannot build the visual model: {reason} "
            f"(searched package dirs: {', '.join(str(d) for d in dirs) or 'none'})"
        ) from failure
    check_geometry_paths(path, visual, roots, approved)
    return visual


def _lock_joints(
    model: pin.Model,
    visual: pin.GeometryModel | None,
    locked: Mapping[str, float | Sequence[float]],
) -> tuple[pin.Model, pin.GeometryModel | None, dict[str, np.ndarray]]:
    valid = [str(n) for n in model.names[1:]]
    q_ref = pin.neutral(model)
    ids = []
    values: dict[str, np.ndarray] = {}
    for name, value in locked.items():
        if not model.existJointName(name):
            raise UnknownJointError(name, valid)
        jid = int(model.getJointId(name))
        conf = joint_configuration(model, jid, value)
        idx = model.joints[jid].idx_q
        q_ref[idx : idx + conf.size] = conf
        ids.append(jid)
        values[name] = conf
    if visual is not None:
        reduced, (reduced_visual,) = pin.buildReducedModel(model, [visual], ids, q_ref)
        return reduced, reduced_visual, values
    return pin.buildReducedModel(model, ids, q_ref), None, values


def disambiguate_frames(model: pin.Model) -> list[tuple[str, str]]:
    """Rename joint frames that share their name with a link, in place.

    URDFs may name a joint like its child link (z1's ``gripperStator``, so100's
    ``gripper``). Pinocchio keeps both frames apart by their type, but ``appendModel``
    and ``getFrameId`` without a type look frames up by name alone and fail on such
    pairs. The joint frame (type JOINT or FIXED_JOINT) becomes ``<name>_joint``; the link
    frame and the joint keep their names.

    Returns:
        The ``(old, new)`` names of the renamed frames.
    """
    bodies = {str(f.name) for f in model.frames if f.type == pin.FrameType.BODY}
    taken = {str(f.name) for f in model.frames}
    renamed = []
    for fid in range(1, model.nframes):
        frame = model.frames[fid]
        if frame.type == pin.FrameType.BODY or frame.name not in bodies:
            continue
        new = f"{frame.name}_joint"
        while new in taken:
            new += "_"
        renamed.append((str(frame.name), new))
        taken.add(new)
        frame.name = new
        model.frames[fid] = frame
    return renamed
