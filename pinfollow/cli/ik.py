"""``pinfollow ik CONFIG TRIAL [--static STATIC] [--pose JOINT=VALUE ...] [--out DIR]``.

A motion-capture trial (``.c3d``, ``.xdf``, ``.csv``) → the model's joint angles, frame by
frame (:mod:`pinfollow.mocap`), with the config's marker set (``markers:``). The folder
``DIR`` (default ``runs/<trial name>``) gets ``trajectory.csv`` (``t``, ``q.<joint>``: what
``leader.recording`` replays), ``markers.yaml`` (the set, calibrated offsets included),
``ik.json`` and ``residual.png``; it is written as one unit (a run folder,
``docs/outputs.md``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError, ModelError, OutputError, PinfollowError, UnknownJointError
from ..files.atomic import write_json, write_text
from ..files.runfolder import RunFolder, check_writable_folder
from ..sim import outputs
from .common import add_debug, add_overrides, config_path, parse_pairs, positive_number

if TYPE_CHECKING:  # Pinocchio is imported when the command runs, not by `pinfollow --help`
    import pinocchio as pin

#: The files of an IK folder; a folder holding others is not replaced.
IK_FILES = (outputs.TRAJECTORY, "markers.yaml", "ik.json", "residual.png")
#: What reads each trial format, and the extra that brings it.
READERS = {".c3d": "ezc3d", ".xdf": "pyxdf"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``ik`` to the subcommands of ``pinfollow``."""
    ik = sub.add_parser(
        "ik", help="motion capture in: a trial's markers (.c3d, .xdf, .csv) to joint angles"
    )
    ik.add_argument(
        "config", help="YAML config with a markers: section, or a bundled config's name"
    )
    ik.add_argument("trial", help="the trial: a .c3d, .xdf (its Mocap stream) or .csv file")
    ik.add_argument(
        "--static",
        metavar="STATIC",
        help="a static trial at the starting posture: calibrates the offsets left out of markers.set",
    )
    ik.add_argument(
        "--pose",
        action="append",
        default=[],
        metavar="JOINT=VALUE",
        help="the static trial's posture by joint (default: simulation.initial) [rad or m]",
    )
    ik.add_argument("--out", help="output folder (default: runs/<trial name>)")
    ik.add_argument(
        "--stream", metavar="NAME", help="the Mocap stream of an XDF file that has several"
    )
    ik.add_argument(
        "--static-tolerance",
        type=positive_number,
        default=0.01,
        metavar="M",
        help="how far a marker may move in the static trial (default 0.01) [m]",
    )
    add_overrides(
        ik, help="override a config key by dotted path, e.g. --set markers.world.rpy=[1.5708,0,0]"
    )
    add_debug(ik)
    ik.set_defaults(handler=cmd_ik)


def _check_readers(paths: list[Path]) -> None:
    """Each file's reader must be installed: else exit 2 saying what to install."""
    for path in paths:
        module = READERS.get(path.suffix.lower())
        if module is None:
            continue
        try:
            __import__(module)
        except ImportError:
            raise PinfollowError(
                f"{path}: reading a {path.suffix} file needs {module}, which is not installed; "
                "install it with: pip install 'pinfollow[mocap]'"
            ) from None


def _posture(model: pin.Model, q0: np.ndarray, pose: dict[str, Any]) -> np.ndarray:
    """``q0`` with the joints of ``--pose`` set [rad or m], each within its limits."""
    from ..models.robot import joint_configuration

    q = q0.copy()
    names = [str(n) for n in model.names[1:]]
    for name, value in pose.items():
        key = f"--pose {name}"
        if not model.existJointName(name):
            raise ConfigError(str(UnknownJointError(name, names)), key=key)
        if isinstance(value, bool) or not isinstance(value, (int, float, list)):
            raise ConfigError(f"expected a number [rad or m], got {value!r}", key=key)
        jid = model.getJointId(name)
        joint = model.joints[jid]
        try:
            values = joint_configuration(model, jid, value)
        except (ModelError, TypeError, ValueError) as exc:
            raise ConfigError(str(exc), key=key) from None
        lo = model.lowerPositionLimit[joint.idx_q : joint.idx_q + joint.nq]
        hi = model.upperPositionLimit[joint.idx_q : joint.idx_q + joint.nq]
        if not np.isfinite(values).all():
            raise ConfigError(f"expected finite numbers, got {value!r}", key=key)
        if joint.nq == 1 and not lo[0] <= values[0] <= hi[0]:
            raise ConfigError(
                f"{values[0]:g} is beyond the joint's limits [{lo[0]:g}, {hi[0]:g}]", key=key
            )
        q[joint.idx_q : joint.idx_q + joint.nq] = values
    return q


def cmd_ik(args: argparse.Namespace) -> int:
    """``pinfollow ik``: solve the trial, write the angles, the marker set, the report, the plot."""
    from ..config import dump_config, load_config
    from ..mocap import MarkerSet, read_trial
    from ..mocap.conversion import convert
    from ..mocap.report import plot_residuals, summary, write_angles

    path = config_path(args.config)
    trial_path = Path(args.trial)
    static_path = Path(args.static) if args.static else None
    _check_readers([trial_path] + ([static_path] if static_path else []))
    out = Path(args.out) if args.out else Path("runs") / trial_path.stem
    check_writable_folder(out, "--out", IK_FILES)
    pose = parse_pairs(args.pose, "--pose")
    scenario = load_config(path, args.overrides)
    model = scenario.robot.model
    markers = MarkerSet.from_config(scenario.config, file=str(path))
    posture = _posture(model, scenario.q0, pose)
    trial = read_trial(trial_path, stream=args.stream)
    static = read_trial(static_path, stream=args.stream) if static_path else None
    try:
        conv = convert(
            model, markers, trial, posture, static=static, static_tolerance=args.static_tolerance
        )
    except ConfigError as exc:
        raise exc.located(file=str(path)) from None
    report = summary(conv, model)
    try:
        with RunFolder(out, key="--out", replaces=IK_FILES) as folder:
            write_angles(folder.file(outputs.TRAJECTORY), model, conv.result.t, conv.result.q)
            write_text(
                folder.file("markers.yaml"), dump_config({"markers": conv.markers.to_mapping()})
            )
            write_json(folder.file("ik.json"), report)
            plot_residuals(
                conv, folder.file("residual.png"), title=f"{trial_path.name}: marker errors"
            )
    except OutputError as exc:
        if exc.path == out or exc.key is not None:
            raise
        raise OutputError(f"{exc.path.name} {exc.problem}", out, "--out") from None
    _print_summary(trial_path, report)
    print(f"wrote {out}/trajectory.csv, markers.yaml, ik.json, residual.png")
    return 0


def _print_summary(trial: Path, report: dict) -> None:
    rms = report["rms_m"]
    print(
        f"{trial}: {report['frames']} frames at {report['rate_hz']:.4g} Hz, "
        f"{len(report['markers'])} markers; RMS error "
        + ("none (every frame held)" if rms is None else f"{1e3 * rms:.3g} mm")
    )
    width = max(len(n) for n in report["markers"])
    for name, value in report["rms_per_marker_m"].items():
        seen = 100 * report["seen_fraction"][name]
        shown = "never used" if value is None else f"{1e3 * value:.3g} mm"
        print(f"  {name:{width}s} {shown}, seen in {seen:.4g} % of the frames")
    flagged = report["flagged"]
    print(
        f"  frames: {flagged['held'] + flagged['no_markers']} held (the seen markers did not "
        f"determine the joints), {flagged['occluded']} with markers hidden, "
        f"{flagged['at_limit']} at a joint limit, {flagged['not_converged']} not converged"
    )
