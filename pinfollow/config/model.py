"""``model:`` → a :class:`~pinfollow.models.robot.Robot`, and configurations by joint name.

The section names a URDF (or a bundled model), an MJCF model (``model.mjcf``: a file or
``myo-sim:NAME``) or an OpenSim model (``model.osim``), its package dirs, locked joints, a
free-flyer base, the base placement and attached devices.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, PinfollowError, UnknownJointError
from ..law.kinematics import check_model_size
from ..models.attach import Attachment, parse_attachments
from ..models.placement import parse_placement, placement_to_dict
from ..models.robot import Robot, joint_configuration, load_robot
from .reader import Reader, kind

#: The keys that name the model, one of which a config gives.
MODEL_FORMATS = ("urdf", "mjcf", "osim")
#: What ``model.nonlinear_couplings`` may say: refuse a non-linear coupling, or fit a line.
NONLINEAR_COUPLINGS = ("refuse", "linearise")


def build_robot(r: Reader, base: Path, with_visuals: bool) -> tuple[Robot, dict[str, Any]]:
    """Load the model of ``model:``.

    Args:
        r: The config's reader.
        base: Folder that relative paths start from (the config file's).
        with_visuals: Also load the visual model.

    Returns:
        The robot and the resolved ``model`` section (absolute paths).

    Raises:
        ConfigError: An invalid key, or the model cannot be loaded (located at
            ``model.urdf``, ``model.locked`` or ``model.attach``).
    """
    mcfg = r.section("model")
    formats = [k for k in MODEL_FORMATS if mcfg.get(k) is not None]
    if not formats:
        raise r.error(
            "model.urdf",
            "missing key: the model, as model.urdf (a URDF or a model's name), model.mjcf "
            "(a MuJoCo MJCF file, or myo-sim:NAME) or model.osim (an OpenSim .osim file)",
        )
    if len(formats) > 1:
        raise r.error(
            "model",
            f"expected one of model.urdf, model.mjcf and model.osim; got {' and '.join(formats)}",
        )
    fmt = formats[0]
    source = r.string(f"model.{fmt}", mcfg[fmt])
    nonlinear = r.string(
        "model.nonlinear_couplings",
        r.get("model", "nonlinear_couplings", "refuse", cfg=mcfg),
        NONLINEAR_COUPLINGS,
    )
    if nonlinear == "linearise" and fmt == "urdf":
        raise r.error("model.nonlinear_couplings", "applies to model.mjcf and model.osim only")
    dirs_value = mcfg.get("package_dirs") or []
    if not isinstance(dirs_value, list) or not all(isinstance(d, str) for d in dirs_value):
        raise r.error("model.package_dirs", f"expected a list of folders, got {kind(dirs_value)}")
    locked = r.joint_numbers("model.locked", mcfg.get("locked") or {})
    free_flyer = r.flag("model.free_flyer", r.get("model", "free_flyer", False, cfg=mcfg))
    try:
        placement = mcfg.get("base_placement")
        base_placement = parse_placement(placement, "model.base_placement") if placement else None
        attach = parse_attachments(mcfg.get("attach"), "model.attach")
    except ConfigError as exc:
        raise exc.located(file=r.file) from exc
    try:
        robot = load_robot(
            **{fmt: source},
            base_dir=base,
            package_dirs=dirs_value,
            free_flyer=free_flyer,
            locked=locked,
            with_visuals=with_visuals,
            base_placement=base_placement,
            attach=attach,
            linearise=nonlinear == "linearise",
        )
    except PinfollowError as exc:
        key = "model.locked" if "joint" in str(exc) and locked else f"model.{fmt}"
        if attach and ("frame" in str(exc) or "attach" in str(exc) or _names_device(exc, attach)):
            key = "model.attach"
        raise r.error(key, str(exc)) from exc
    try:  # before any Pinocchio data is made (cubic in nv)
        check_model_size(robot.model, f"the model of {robot.urdf_path.name}")
    except PinfollowError as exc:
        raise r.error("model.urdf", str(exc)) from exc
    resolved: dict[str, Any] = {
        fmt: robot.model_spec or str(robot.urdf_path),
        "package_dirs": [str((base / d).resolve()) for d in dirs_value],
        "locked": locked,
        "free_flyer": free_flyer,
    }
    if fmt != "urdf":
        resolved["nonlinear_couplings"] = nonlinear
    if base_placement is not None:
        resolved["base_placement"] = placement_to_dict(base_placement)
    if attach:
        resolved["attach"] = [
            {
                "urdf": str(dev.urdf_path),
                "parent_frame": dev.attachment.parent_frame,
                "placement": placement_to_dict(dev.attachment.placement),
                "prefix": dev.attachment.prefix,
            }
            for dev in robot.devices
        ]
    return robot, resolved


def _names_device(exc: Exception, attach: list[Attachment]) -> bool:
    """Whether an error message names one of the attached devices' files."""
    return any(Path(a.urdf).name in str(exc) for a in attach)


def configuration(r: Reader, key: str, model: Any, values: dict[str, Any]) -> np.ndarray:
    """A configuration ``q``: the neutral one with the given joints set by name.

    Args:
        r: The config's reader.
        key: Dotted key of ``values`` (``simulation.initial``).
        model: The Pinocchio model.
        values: Joint name → a value, or the joint's nq coordinates.

    Raises:
        ConfigError: At ``key.<name>`` for a name that is not a joint of the model.
    """
    import pinocchio as pin

    q = pin.neutral(model)
    valid = [str(n) for n in model.names[1:]]
    for name, value in values.items():
        if not model.existJointName(name):
            raise r.error(f"{key}.{name}", str(UnknownJointError(name, valid)))
        jid = int(model.getJointId(name))
        try:
            conf = joint_configuration(model, jid, value)
        except PinfollowError as exc:
            raise r.error(f"{key}.{name}", str(exc)) from exc
        idx = model.joints[jid].idx_q
        q[idx : idx + conf.size] = conf
    return q
