"""YAML configuration → a validated :class:`~pinfollow.scenario.Scenario`.

Every problem is a :class:`~pinfollow.errors.ConfigError` that names the file, the
dotted key and what was expected (``paper.yaml: follower.alpha: expected a positive
number, got -3``). Files are read with ``yaml.safe_load`` only. Paths are relative to
the config file. Unknown keys are rejected with a suggestion.
"""

from __future__ import annotations

import copy
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .attach import Attachment, parse_attachments
from .conditioning import DEFAULT_STALL_WINDOW
from .errors import ConfigError, PinfollowError, UnknownJointError, suggest
from .followers import (
    FOLLOWER_TYPES,
    CentralizedFollower,
    FixedFollower,
    Follower,
    IntentFilterFollower,
    LinearSynergyFollower,
)
from .guard import SATURATION_STRATEGIES, GuardedFollower, GuardSettings
from .human import (
    Participant,
    ParticipantJoints,
    RecordedLeader,
    SimulatedHuman,
    read_recording,
)
from .inverse import DEFAULT_MAX_DAMPING, DEFAULT_SINGULAR_THRESHOLD, Damping
from .leaders import LEADER_ASSUMPTIONS, PaperLeader
from .limits import JointLimits, joint_limits
from .noise import MeasurementModel
from .partition import JointPartition, tangent_vector
from .placement import parse_placement, placement_to_dict
from .posture import posture_from_names
from .robot import Robot, joint_configuration, load_robot
from .scenario import Scenario
from .task import FrameTask

#: The default scenario of ``pinfollow run`` without a config: the 3-D human reaching with
#: a prosthetic elbow.
DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "human_prosthetic_elbow.yaml"
if not DEFAULT_CONFIG.is_file():  # installed as a wheel
    DEFAULT_CONFIG = Path(__file__).resolve().parent / "configs" / "human_prosthetic_elbow.yaml"


class PinfollowWarning(UserWarning):
    """A config that runs but breaks an assumption of the paper's analysis."""


#: Allowed keys per section (None: the section is a free mapping by joint name).
SCHEMA: dict[str, dict[str, Any] | None] = {
    "name": None,
    "description": None,
    "model": {
        "urdf": str,
        "package_dirs": list,
        "locked": dict,
        "free_flyer": bool,
        "base_placement": dict,
        "attach": list,
    },
    "partition": {"leader": list, "follower": list},
    "task": {"frame": str, "axes": list, "gain": float, "targets": list, "target_duration": float},
    "posture": {"reference": dict, "gains": dict},
    "weights": None,
    "leader": {
        "type": str,
        "assumes": str,
        "weights": dict,
        "participant": dict,
        "recording": str,
    },
    "follower": {
        "type": str,
        "alpha": float,
        "weights": dict,
        "synergy": dict,
        "initial_estimate": list,
    },
    "simulation": {
        "dt": float,
        "duration": float,
        "initial": dict,
        "damping": dict,
        "measurement": dict,
    },
    "limits": {
        "enabled": bool,
        "position": dict,
        "velocity": dict,
        "margin": float,
        "saturation": str,
    },
    "guard": {
        "enabled": bool,
        "max_consecutive_faults": int,
        "max_dt_factor": float,
        "range_tolerance": float,
        "max_task_speed": float,
        "task_speed_factor": float,
        "singular_threshold": float,
        "stall_window": float,
    },
}
#: Range of positive finite weights (outside it the weighted solve loses all precision).
WEIGHT_MIN, WEIGHT_MAX = 1e-9, 1e9
#: Most steps a simulation may have (its record is kept in memory).
MAX_STEPS = 10_000_000
#: Default of ``guard.max_consecutive_faults``: the first faulty measurement raises, as a
#: bare follower's check does; hardware loops that should ride out a dropped sample set
#: it to a few ticks.
DEFAULT_MAX_FAULTS = 0
#: Keys of ``simulation.measurement`` (the simulated task-velocity sensor).
MEASUREMENT_KEYS = ("noise", "bias", "delay", "dropout", "seed")
LEADER_TYPES = ("paper", "simulated-human", "recorded")


class _Reader:
    """Reads values out of the config dict, raising located ConfigErrors."""

    def __init__(self, cfg: Mapping[str, Any], file: str | None):
        self.cfg = cfg
        self.file = file

    def error(self, key: str, problem: str) -> ConfigError:
        return ConfigError(problem, key=key, file=self.file)

    def section(self, name: str, required: bool = True) -> dict[str, Any]:
        value = self.cfg.get(name)
        if value is None:
            if required:
                raise self.error(name, "missing section")
            return {}
        if not isinstance(value, Mapping):
            raise self.error(name, f"expected a mapping, got {_kind(value)}")
        return dict(value)

    def get(self, sec: str, key: str, default: Any = ..., *, cfg: Mapping | None = None) -> Any:
        section = self.section(sec, required=default is ...) if cfg is None else cfg
        if key not in section or section[key] is None:
            if default is ...:
                raise self.error(f"{sec}.{key}", "missing key")
            return default
        return section[key]

    def number(
        self,
        key: str,
        value: Any,
        *,
        positive: bool = False,
        minimum: float | None = None,
        allow_inf: bool = False,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            if (
                isinstance(value, str)
                and value.strip().lower() in ("inf", ".inf", "infinity")
                and allow_inf
            ):
                return math.inf
            raise self.error(key, f"expected a number, got {_kind(value)}")
        v = float(value)
        if math.isnan(v) or (math.isinf(v) and not allow_inf):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if positive and not v > 0:
            raise self.error(key, f"expected a positive number, got {value!r}")
        if minimum is not None and v < minimum:
            raise self.error(key, f"expected a number >= {minimum:g}, got {value!r}")
        return v

    def string(self, key: str, value: Any, choices: Sequence[str] | None = None) -> str:
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {_kind(value)}")
        if choices is not None and value not in choices:
            raise self.error(
                key,
                f"expected one of {', '.join(choices)}; got {value!r}.{suggest(value, choices)}",
            )
        return value

    def names(self, key: str, value: Any) -> list[str]:
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.error(key, f"expected a list of joint names, got {_kind(value)}")
        return list(value)

    def mapping(self, key: str, value: Any) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            raise self.error(key, f"expected a mapping of joint name to value, got {_kind(value)}")
        return {str(k): v for k, v in value.items()}

    def joint_numbers(
        self, key: str, value: Any, *, minimum: float | None = None, allow_inf: bool = False
    ) -> dict[str, float | list[float]]:
        out: dict[str, float | list[float]] = {}
        for name, v in self.mapping(key, value).items():
            if isinstance(v, list):
                out[name] = [
                    self.number(f"{key}.{name}", x, minimum=minimum, allow_inf=allow_inf) for x in v
                ]
            else:
                out[name] = self.number(f"{key}.{name}", v, minimum=minimum, allow_inf=allow_inf)
        return out


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, Mapping):
        return "a mapping"
    return type(value).__name__


def read_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a config file with ``yaml.safe_load``.

    Raises:
        ConfigError: The file is missing, not YAML, or not a mapping at the top.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("config file not found", file=str(path))
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"not valid YAML{where}: {problem}", file=str(path)) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not a text file: {exc}", file=str(path)) from None
    if not isinstance(data, dict):
        raise ConfigError(
            f"expected a mapping of sections at the top, got {_kind(data)}", file=str(path)
        )
    return data


def apply_overrides(
    cfg: dict[str, Any],
    overrides: Mapping[str, Any] | Sequence[str] | None,
    file: str | None = None,
) -> dict[str, Any]:
    """Return a copy of ``cfg`` with dotted-key overrides applied.

    ``overrides`` is a mapping ``{"follower.alpha": 20}`` or a list of ``"KEY=VALUE"``
    strings (the CLI's ``--set``), whose values are parsed as YAML (``20`` is a number,
    ``[1, 2]`` a list).
    """
    out = copy.deepcopy(cfg)
    if not overrides:
        return out
    if isinstance(overrides, Mapping):
        items = list(overrides.items())
    else:
        items = []
        for item in overrides:
            if "=" not in item:
                raise ConfigError(f"--set expects KEY=VALUE, got {item!r}", file=file)
            key, _, text = item.partition("=")
            try:
                value = yaml.safe_load(text) if text.strip() else None
            except yaml.YAMLError:
                value = text
            items.append((key.strip(), value))
    for key, value in items:
        parts = key.split(".")
        if not all(parts):
            raise ConfigError(f"not a dotted key: {key!r}", key=key, file=file)
        node = out
        for i, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(
                    f"cannot set {key!r}: {'.'.join(parts[: i + 1])} is not a section",
                    key=key,
                    file=file,
                )
            node = child
        node[parts[-1]] = value
    return out


def check_keys(cfg: Mapping[str, Any], file: str | None) -> None:
    """Reject unknown sections and keys, with a suggestion."""
    for sec, value in cfg.items():
        if sec not in SCHEMA:
            raise ConfigError(
                f"unknown section.{suggest(str(sec), SCHEMA)} Sections: {', '.join(SCHEMA)}",
                key=str(sec),
                file=file,
            )
        keys = SCHEMA[sec]
        if keys is None or not isinstance(value, Mapping):
            continue
        for key in value:
            if key not in keys:
                raise ConfigError(
                    f"unknown key.{suggest(str(key), keys)} Keys of {sec}: {', '.join(keys)}",
                    key=f"{sec}.{key}",
                    file=file,
                )


def load_config(
    path: str | os.PathLike[str],
    overrides: Mapping[str, Any] | Sequence[str] | None = None,
    *,
    with_visuals: bool = False,
) -> Scenario:
    """Read a YAML config and build its scenario.

    Args:
        path: The config file.
        overrides: Dotted-key overrides (``{"follower.alpha": 20}`` or ``["follower.alpha=20"]``).
        with_visuals: Also load the visual model (for the viewer).
    """
    path = Path(path)
    cfg = apply_overrides(read_yaml(path), overrides, file=str(path))
    return build_scenario(cfg, base_dir=path.parent, source=path, with_visuals=with_visuals)


def build_scenario(
    cfg: Mapping[str, Any],
    *,
    base_dir: str | os.PathLike[str] | None = None,
    source: str | os.PathLike[str] | None = None,
    with_visuals: bool = False,
) -> Scenario:
    """Build a scenario from a config mapping (the content of a YAML file).

    Raises:
        ConfigError: Any invalid value, located by file and dotted key.
        ModelError: The model cannot be loaded.
    """
    file = str(source) if source is not None else None
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    check_keys(cfg, file)
    r = _Reader(cfg, file)
    resolved: dict[str, Any] = {
        k: copy.deepcopy(cfg[k]) for k in ("name", "description") if k in cfg
    }

    robot = _build_robot(r, base, with_visuals, resolved)
    model = robot.model

    leader = r.names("partition.leader", r.get("partition", "leader"))
    follower_joints = r.names("partition.follower", r.get("partition", "follower"))
    try:
        partition = JointPartition(model, leader, follower_joints)
    except UnknownJointError as exc:
        side = "leader" if exc.name in leader else "follower"
        raise r.error(f"partition.{side}", str(exc)) from None
    except PinfollowError as exc:
        raise r.error("partition", str(exc)) from None
    resolved["partition"] = {"leader": leader, "follower": follower_joints}

    with _located(r, "task"):
        frame = r.string("task.frame", r.get("task", "frame"))
        axes_value = r.get("task", "axes", ["x", "y", "z"])
        if not isinstance(axes_value, list) or not all(isinstance(a, str) for a in axes_value):
            raise r.error(
                "task.axes", f"expected a list of axis names (x, y, z), got {_kind(axes_value)}"
            )
        try:
            task = FrameTask(model, frame, axes_value)
        except PinfollowError as exc:
            key = "task.frame" if "frame" in str(exc) else "task.axes"
            raise r.error(key, str(exc)) from None
    gain = r.number("task.gain", r.get("task", "gain"), positive=True)
    targets = _targets(r, task.dim)
    target_duration = r.number(
        "task.target_duration", r.get("task", "target_duration"), positive=True
    )
    resolved["task"] = {
        "frame": frame,
        "axes": list(task.axes),
        "gain": gain,
        "targets": targets.tolist(),
        "target_duration": target_duration,
    }

    with _located(r, "posture"):
        post = r.section("posture", required=False)
        reference = r.joint_numbers("posture.reference", post.get("reference") or {})
        gains = r.joint_numbers("posture.gains", post.get("gains") or {}, minimum=0.0)
        posture = posture_from_names(model, reference, gains)
    resolved["posture"] = {"reference": reference, "gains": gains}

    active = partition.leader_names + partition.follower_names
    with _located(r, "weights"):
        weights = r.joint_numbers("weights", cfg.get("weights") or {}, minimum=0.0, allow_inf=True)
        _only_active(r, "weights", weights, active)
        _weight_range(r, "weights", weights)
    resolved["weights"] = weights

    sim = r.section("simulation")
    dt = r.number("simulation.dt", r.get("simulation", "dt"), positive=True)
    duration = r.number(
        "simulation.duration", sim.get("duration", len(targets) * target_duration), positive=True
    )
    if duration < dt:
        raise r.error(
            "simulation.duration", f"expected at least one step of dt = {dt}, got {duration}"
        )
    if duration / dt > MAX_STEPS:
        raise r.error(
            "simulation.dt",
            f"expected at most {MAX_STEPS:.0e} steps; duration / dt = {duration / dt:.3g}",
        )
    with _located(r, "simulation.initial"):
        initial = r.joint_numbers("simulation.initial", sim.get("initial") or {})
        q0 = _configuration(model, initial, r, "simulation.initial")
    damping = _damping(r, sim.get("damping") or {})
    resolved["simulation"] = {
        "dt": dt,
        "duration": duration,
        "initial": initial,
        "damping": {"threshold": damping.threshold, "max": damping.max_damping},
    }

    fol = r.section("follower")
    ftype = r.string("follower.type", fol.get("type", "intent-filter"), list(FOLLOWER_TYPES))
    with _located(r, "follower.weights"):
        f_over = r.joint_numbers(
            "follower.weights", fol.get("weights") or {}, minimum=0.0, allow_inf=True
        )
        _only_active(r, "follower.weights", f_over, active)
        _weight_range(r, "follower.weights", f_over)
        w_follower = tangent_vector(model, {**weights, **f_over}, active, default=1.0)
    follower, f_resolved = _build_follower(
        r, fol, ftype, model, partition, task, posture, w_follower, gain, damping
    )
    resolved["follower"] = {"type": ftype, **f_resolved, "weights": f_over}

    lead = r.section("leader", required=False)
    ltype = r.string("leader.type", lead.get("type", "paper"), LEADER_TYPES)
    assumes = r.string("leader.assumes", lead.get("assumes", "paper"), LEADER_ASSUMPTIONS)
    with _located(r, "leader.weights"):
        l_over = r.joint_numbers(
            "leader.weights", lead.get("weights") or {}, minimum=0.0, allow_inf=True
        )
        _only_active(r, "leader.weights", l_over, active)
        _weight_range(r, "leader.weights", l_over)
        w_leader = tangent_vector(model, {**weights, **l_over}, active, default=1.0)
    synergy = (
        follower.linear_map() if assumes == "aware" and hasattr(follower, "linear_map") else None
    )
    resolved["leader"] = {"type": ltype, "assumes": assumes, "weights": l_over}
    if ltype == "paper":
        leader_agent: Any = PaperLeader(
            model, partition, task, posture, w_leader, gain, synergy=synergy, damping=damping
        )
    else:
        leader_agent, follower = _human_leader(
            r,
            lead,
            ltype,
            base,
            model,
            partition,
            task,
            gain,
            damping,
            weights={**weights, **l_over},
            synergy=synergy,
            ftype=ftype,
            follower=follower,
            q0=q0,
            resolved=resolved,
        )

    _warn_conditions(ftype, fol, gain, posture.gains[partition.active_idx], file)

    observed = _limits(r, cfg, model, partition, resolved)
    if observed is not None:
        _check_initial(r, q0, observed, initial)
    follower, resolved["guard"] = _guard(r, cfg, follower, observed, partition, dt)
    measurement = _measurement(r, sim.get("measurement"), task.dim, dt)
    if measurement is not None:
        resolved["simulation"]["measurement"] = copy.deepcopy(dict(sim["measurement"]))

    return Scenario(
        robot=robot,
        partition=partition,
        task=task,
        posture=posture,
        leader=leader_agent,
        follower=follower,
        targets=targets,
        target_duration=target_duration,
        dt=dt,
        duration=duration,
        q0=q0,
        measurement=measurement,
        config=resolved,
        source=Path(source) if source else None,
    )


class _located:
    """Turn a PinfollowError raised inside into a ConfigError at a key (context manager)."""

    def __init__(self, reader: _Reader, key: str):
        self.reader, self.key = reader, key

    def __enter__(self) -> None:
        return None

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc is None or isinstance(exc, ConfigError) or not isinstance(exc, PinfollowError):
            return False
        raise self.reader.error(self.key, str(exc)) from exc


def _human_leader(
    r: _Reader,
    lead: Mapping[str, Any],
    ltype: str,
    base: Path,
    model: Any,
    partition: JointPartition,
    task: FrameTask,
    gain: float,
    damping: Damping,
    *,
    weights: dict[str, Any],
    synergy: np.ndarray | None,
    ftype: str,
    follower: Follower,
    q0: np.ndarray,
    resolved: dict[str, Any],
) -> tuple[Any, Follower]:
    """``leader.type`` simulated-human or recorded (may replace the follower, may set q0).

    A simulated participant with a centralized follower is condition HC: the participant
    moves every joint itself. A recording sets the leader joints' initial values.
    """
    active = partition.leader_names + partition.follower_names
    if ltype == "recorded":
        rec = r.string("leader.recording", r.get("leader", "recording", cfg=lead))
        path = (base / rec).resolve()
        for name in partition.leader_names:
            joint = model.joints[model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise r.error("leader.recording", f"joint {name!r} has more than one coordinate")
        with _located(r, "leader.recording"):
            times, angles = read_recording(path, partition.leader_names)
            leader = RecordedLeader(partition, times, angles, resolved["simulation"]["dt"])
        start = leader.position(0.0)
        for name, value in zip(partition.leader_names, start, strict=True):
            q0[model.joints[model.getJointId(name)].idx_q] = value
            resolved["simulation"]["initial"][name] = float(value)
        resolved["leader"]["recording"] = str(path)
        return leader, follower
    with _located(r, "leader.participant"):
        participant = Participant.from_mapping(
            r.mapping("leader.participant", lead.get("participant") or {})
        )
        _only_active(r, "leader.participant.weights", participant.weights, active)
        w_human = tangent_vector(model, {**weights, **participant.weights}, active, default=1.0)
        post = resolved["posture"]
        human_posture = posture_from_names(
            model, post["reference"], {**post["gains"], **participant.posture_gains}
        )
        mode = "all" if ftype == "centralized" else ("aware" if synergy is not None else "paper")
        leader = SimulatedHuman(
            model,
            partition,
            task,
            human_posture,
            w_human,
            participant.gain or gain,
            participant,
            mode=mode,
            synergy=synergy,
            damping=damping,
        )
        if mode == "all":
            follower = ParticipantJoints(model, partition, task, human_posture, leader)
    resolved["leader"]["participant"] = participant.to_mapping()
    return leader, follower


def _build_robot(r: _Reader, base: Path, with_visuals: bool, resolved: dict[str, Any]) -> Robot:
    mcfg = r.section("model")
    urdf = r.string("model.urdf", r.get("model", "urdf"))
    dirs_value = mcfg.get("package_dirs") or []
    if not isinstance(dirs_value, list) or not all(isinstance(d, str) for d in dirs_value):
        raise r.error("model.package_dirs", f"expected a list of folders, got {_kind(dirs_value)}")
    locked_value = mcfg.get("locked") or {}
    locked = r.joint_numbers("model.locked", locked_value)
    free_flyer = mcfg.get("free_flyer", False)
    if not isinstance(free_flyer, bool):
        raise r.error("model.free_flyer", f"expected true or false, got {_kind(free_flyer)}")
    try:
        placement = mcfg.get("base_placement")
        base_placement = parse_placement(placement, "model.base_placement") if placement else None
        attach = parse_attachments(mcfg.get("attach"), "model.attach")
    except ConfigError as exc:
        raise exc.located(file=r.file) from exc
    try:
        robot = load_robot(
            urdf,
            base_dir=base,
            package_dirs=dirs_value,
            free_flyer=free_flyer,
            locked=locked,
            with_visuals=with_visuals,
            base_placement=base_placement,
            attach=attach,
        )
    except PinfollowError as exc:
        key = "model.locked" if "joint" in str(exc) and locked else "model.urdf"
        if attach and ("frame" in str(exc) or "attach" in str(exc) or _names_device(exc, attach)):
            key = "model.attach"
        raise r.error(key, str(exc)) from exc
    resolved["model"] = {
        "urdf": str(robot.urdf_path),
        "package_dirs": [str((base / d).resolve()) for d in dirs_value],
        "locked": locked,
        "free_flyer": free_flyer,
    }
    if base_placement is not None:
        resolved["model"]["base_placement"] = placement_to_dict(base_placement)
    if attach:
        resolved["model"]["attach"] = [
            {
                "urdf": str(dev.urdf_path),
                "parent_frame": dev.attachment.parent_frame,
                "placement": placement_to_dict(dev.attachment.placement),
                "prefix": dev.attachment.prefix,
            }
            for dev in robot.devices
        ]
    return robot


def _names_device(exc: Exception, attach: list[Attachment]) -> bool:
    """Whether an error message names one of the attached devices' files."""
    return any(Path(a.urdf).name in str(exc) for a in attach)


def _targets(r: _Reader, dim: int) -> np.ndarray:
    value = r.get("task", "targets")
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) for v in value):
        value = [value]  # a single target written flat
    if not isinstance(value, list) or not value:
        raise r.error("task.targets", f"expected a list of targets (each a list of {dim} numbers)")
    out = []
    for i, tgt in enumerate(value):
        key = f"task.targets[{i}]"
        if not isinstance(tgt, list) or len(tgt) != dim:
            raise r.error(
                key,
                f"expected {dim} numbers (one per task axis), got {_kind(tgt)}"
                + (f" of length {len(tgt)}" if isinstance(tgt, list) else ""),
            )
        out.append([r.number(key, v) for v in tgt])
    return np.array(out, dtype=float)


def _only_active(r: _Reader, key: str, values: Mapping[str, Any], active: list[str]) -> None:
    for name in values:
        if name not in active:
            raise r.error(
                f"{key}.{name}",
                "weights are for the leader and follower joints only; "
                f"{name!r} is neither.{suggest(name, active)} Active joints: {', '.join(active)}",
            )


def _configuration(model: Any, values: Mapping[str, Any], r: _Reader, key: str) -> np.ndarray:
    import pinocchio as pin

    q = pin.neutral(model)
    valid = [str(n) for n in model.names[1:]]
    for name, value in values.items():
        if not model.existJointName(name):
            raise r.error(f"{key}.{name}", str(UnknownJointError(name, valid)))
        jid = int(model.getJointId(name))
        conf = joint_configuration(model, jid, value)
        idx = model.joints[jid].idx_q
        q[idx : idx + conf.size] = conf
    return q


def _damping(r: _Reader, value: Any) -> Damping:
    d = r.mapping("simulation.damping", value)
    for k in d:
        if k not in ("threshold", "max"):
            raise r.error(
                f"simulation.damping.{k}",
                f"unknown key.{suggest(k, ['threshold', 'max'])} Keys: threshold, max",
            )
    return Damping(
        threshold=r.number(
            "simulation.damping.threshold",
            d.get("threshold", DEFAULT_SINGULAR_THRESHOLD),
            minimum=0.0,
        ),
        max_damping=r.number(
            "simulation.damping.max", d.get("max", DEFAULT_MAX_DAMPING), minimum=0.0
        ),
    )


def _weight_range(r: _Reader, key: str, values: Mapping[str, Any]) -> None:
    """Positive finite weights must stay within [WEIGHT_MIN, WEIGHT_MAX] (0 and inf are limits)."""
    for name, value in values.items():
        for w in value if isinstance(value, list) else [value]:
            if 0 < w < WEIGHT_MIN or WEIGHT_MAX < w < math.inf:
                raise r.error(
                    f"{key}.{name}",
                    f"expected 0, inf or a weight between {WEIGHT_MIN:g} and {WEIGHT_MAX:g}, "
                    f"got {w:g} (0 is the limit w -> 0, inf a joint that does not move)",
                )


def _flag(r: _Reader, key: str, value: Any, default: bool) -> bool:
    if value is None:
        return default
    if not isinstance(value, bool):
        raise r.error(key, f"expected true or false, got {_kind(value)}")
    return value


def _limits(
    r: _Reader,
    cfg: Mapping[str, Any],
    model: Any,
    partition: JointPartition,
    resolved: dict[str, Any],
) -> JointLimits | None:
    """``limits:``: the URDF's limits of the active joints with overrides, or ``None`` if off."""
    sec = r.section("limits", required=False)
    enabled = _flag(r, "limits.enabled", sec.get("enabled"), True)
    saturation = r.string(
        "limits.saturation", sec.get("saturation", "redistribute"), SATURATION_STRATEGIES
    )
    active = partition.leader_names + partition.follower_names
    position: dict[str, list[float]] = {}
    for name, value in r.mapping("limits.position", sec.get("position") or {}).items():
        key = f"limits.position.{name}"
        _only_active(r, "limits.position", {name: value}, active)
        if not isinstance(value, list) or len(value) != 2:
            raise r.error(key, f"expected [lower, upper] (two numbers), got {_kind(value)}")
        lo, hi = (r.number(key, v, allow_inf=True) for v in value)
        if not lo <= hi:
            raise r.error(key, f"expected lower <= upper, got [{lo:g}, {hi:g}]")
        position[name] = [lo, hi]
    velocity: dict[str, float] = {}
    for name, value in r.mapping("limits.velocity", sec.get("velocity") or {}).items():
        _only_active(r, "limits.velocity", {name: value}, active)
        velocity[name] = r.number(f"limits.velocity.{name}", value, positive=True, allow_inf=True)
    margin = r.number("limits.margin", sec.get("margin", 0.0), minimum=0.0)
    resolved["limits"] = {
        "enabled": enabled,
        "position": position,
        "velocity": velocity,
        "margin": margin,
        "saturation": saturation,
    }
    if not enabled:
        return None
    try:
        return joint_limits(model, active, position, velocity, margin)
    except PinfollowError as exc:
        raise r.error("limits", str(exc)) from None


def _check_initial(
    r: _Reader, q0: np.ndarray, limits: JointLimits, initial: Mapping[str, Any]
) -> None:
    """The initial configuration must lie inside the position limits."""
    for name in limits.violations(q0):
        i = limits.names.index(name)
        value = q0[limits.q_index[i]]
        where = "simulation.initial." + name if name in initial else "simulation.initial"
        raise r.error(
            where,
            f"expected {name} within its position limits [{limits.lower[i]:g}, "
            f"{limits.upper[i]:g}] (URDF or limits.position), got {value:g}"
            + ("" if name in initial else " (its neutral value; give an initial value)"),
        )


def _guard(
    r: _Reader,
    cfg: Mapping[str, Any],
    follower: Follower,
    observed: JointLimits | None,
    partition: JointPartition,
    dt: float,
) -> tuple[Follower, dict[str, Any]]:
    """``guard:`` wraps the follower in a :class:`GuardedFollower` (unless disabled)."""
    sec = r.section("guard", required=False)
    enabled = _flag(r, "guard.enabled", sec.get("enabled"), True)
    n_faults = sec.get("max_consecutive_faults", DEFAULT_MAX_FAULTS)
    if isinstance(n_faults, bool) or not isinstance(n_faults, int) or n_faults < 0:
        raise r.error(
            "guard.max_consecutive_faults", f"expected an integer >= 0, got {_kind(n_faults)}"
        )
    speed = sec.get("max_task_speed")
    settings = GuardSettings(
        nominal_dt=dt,
        max_dt_factor=r.number("guard.max_dt_factor", sec.get("max_dt_factor", 5.0), minimum=1.0),
        max_consecutive_faults=n_faults,
        range_tolerance=r.number(
            "guard.range_tolerance",
            sec.get("range_tolerance", math.inf),
            minimum=0.0,
            allow_inf=True,
        ),
        max_task_speed=None
        if speed is None
        else r.number("guard.max_task_speed", speed, positive=True, allow_inf=True),
        task_speed_factor=r.number(
            "guard.task_speed_factor", sec.get("task_speed_factor", 2.0), minimum=1.0
        ),
        singular_threshold=r.number(
            "guard.singular_threshold", sec.get("singular_threshold", 1e-3), minimum=0.0
        ),
        saturation=(cfg.get("limits") or {}).get("saturation", "redistribute"),
        stall_window=r.number(
            "guard.stall_window", sec.get("stall_window", DEFAULT_STALL_WINDOW), positive=True
        ),
    )
    resolved = {
        "enabled": enabled,
        "max_consecutive_faults": n_faults,
        "max_dt_factor": settings.max_dt_factor,
        "range_tolerance": settings.range_tolerance,
        "max_task_speed": settings.max_task_speed,
        "task_speed_factor": settings.task_speed_factor,
        "singular_threshold": settings.singular_threshold,
        "stall_window": settings.stall_window,
    }
    if not enabled:
        return follower, resolved
    limits = None
    if observed is not None:
        n_l = partition.n_leader
        limits = JointLimits(
            names=observed.names[n_l:],
            q_index=observed.q_index[n_l:].copy(),
            lower=observed.lower[n_l:].copy(),
            upper=observed.upper[n_l:].copy(),
            velocity=observed.velocity[n_l:].copy(),
            margin=observed.margin,
        )
    return GuardedFollower(follower, settings, limits=limits, observed=observed), resolved


def _measurement(r: _Reader, value: Any, dim: int, dt: float) -> MeasurementModel | None:
    """``simulation.measurement``: noise, bias, delay, dropout and seed of the ẋ sensor."""
    if value is None:
        return None
    spec = r.mapping("simulation.measurement", value)
    for k in spec:
        if k not in MEASUREMENT_KEYS:
            raise r.error(
                f"simulation.measurement.{k}",
                f"unknown key.{suggest(k, MEASUREMENT_KEYS)} Keys: {', '.join(MEASUREMENT_KEYS)}",
            )

    def per_axis(key: str, minimum: float | None) -> list[float]:
        v = spec.get(key, 0.0)
        full = f"simulation.measurement.{key}"
        values = v if isinstance(v, list) else [v]
        if len(values) not in (1, dim):
            raise r.error(full, f"expected a number or {dim} numbers (one per task axis)")
        return [r.number(full, x, minimum=minimum) for x in values]

    seed = spec.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise r.error("simulation.measurement.seed", f"expected an integer >= 0, got {_kind(seed)}")
    dropout = r.number("simulation.measurement.dropout", spec.get("dropout", 0.0), minimum=0.0)
    if dropout >= 1:
        raise r.error(
            "simulation.measurement.dropout", f"expected a probability below 1, got {dropout:g}"
        )
    model = MeasurementModel(
        dim,
        dt,
        noise=per_axis("noise", 0.0),
        bias=per_axis("bias", None),
        delay=r.number("simulation.measurement.delay", spec.get("delay", 0.0), minimum=0.0),
        dropout=dropout,
        seed=seed,
    )
    return None if model.is_identity else model


def _synergy_matrix(r: _Reader, value: Any, partition: JointPartition) -> np.ndarray:
    """``follower.synergy``: {follower joint: {leader joint: coefficient}} → S."""
    S = np.zeros((partition.n_follower, partition.n_leader))
    spec = r.mapping("follower.synergy", value)
    if not spec:
        raise r.error(
            "follower.synergy", "linear-synergy needs a synergy, e.g. {elbow: {shoulder: 1.0}}"
        )
    fol_names, lead_names = partition.follower_names, partition.leader_names
    for fname, row in spec.items():
        key = f"follower.synergy.{fname}"
        if fname not in fol_names:
            raise r.error(
                key,
                f"not a follower joint.{suggest(fname, fol_names)} "
                f"Follower joints: {', '.join(fol_names)}",
            )
        i = fol_names.index(fname)
        for lname, coef in r.mapping(key, row).items():
            if lname not in lead_names:
                raise r.error(
                    f"{key}.{lname}",
                    f"not a leader joint.{suggest(lname, lead_names)} "
                    f"Leader joints: {', '.join(lead_names)}",
                )
            S[i, lead_names.index(lname)] = r.number(f"{key}.{lname}", coef)
    if partition.n_follower != len(fol_names) or partition.n_leader != len(lead_names):
        raise r.error("follower.synergy", "a synergy by joint name needs one-coordinate joints")
    return S


def _build_follower(
    r: _Reader,
    fol: Mapping[str, Any],
    ftype: str,
    model: Any,
    partition: JointPartition,
    task: FrameTask,
    posture: Any,
    weights: np.ndarray,
    gain: float,
    damping: Damping,
) -> tuple[Follower, dict[str, Any]]:
    resolved: dict[str, Any] = {}
    v0 = fol.get("initial_estimate")
    if v0 is not None:
        if not isinstance(v0, list) or len(v0) != task.dim:
            raise r.error(
                "follower.initial_estimate", f"expected {task.dim} numbers, got {_kind(v0)}"
            )
        v0 = np.array([r.number("follower.initial_estimate", v) for v in v0])
        resolved["initial_estimate"] = v0.tolist()
    if ftype in ("intent-filter", "synergy-only", "nullspace-only"):
        alpha = r.number("follower.alpha", fol.get("alpha", 10.0), positive=True)
        resolved["alpha"] = alpha
        follower: Follower = IntentFilterFollower(
            model,
            partition,
            task,
            posture,
            weights,
            alpha,
            use_synergy=ftype != "nullspace-only",
            use_nullspace=ftype != "synergy-only",
            damping=damping,
            v_F0=v0,
        )
    elif ftype == "centralized":
        follower = CentralizedFollower(
            model, partition, task, posture, weights, gain, damping=damping
        )
    elif ftype == "fixed":
        follower = FixedFollower(model, partition, task, posture)
    else:  # linear-synergy
        S = _synergy_matrix(r, fol.get("synergy"), partition)
        resolved["synergy"] = copy.deepcopy(dict(fol["synergy"]))
        follower = LinearSynergyFollower(model, partition, task, posture, S)
    for key in ("alpha", "synergy"):
        if key in fol and fol[key] is not None and key not in resolved:
            resolved[key] = copy.deepcopy(fol[key])
    return follower, resolved


def _warn_conditions(
    ftype: str, fol: Mapping[str, Any], gain: float, gains: np.ndarray, file: str | None
) -> None:
    """Warn when α ≤ γ or α ≤ max(K): the paper's sufficient condition for convergence fails."""
    if ftype not in ("intent-filter", "synergy-only"):
        return
    alpha = float(fol.get("alpha", 10.0))
    k_max = float(gains.max()) if gains.size else 0.0
    where = f"{file}: " if file else ""
    if alpha <= gain:
        warnings.warn(
            f"{where}follower.alpha = {alpha:g} <= task.gain = {gain:g}: the paper's "
            "sufficient condition for stable tracking (alpha > gamma) does not hold",
            PinfollowWarning,
            stacklevel=3,
        )
    if alpha <= k_max:
        warnings.warn(
            f"{where}follower.alpha = {alpha:g} <= max posture gain = {k_max:g}: the paper's "
            "sufficient condition (alpha > K) does not hold",
            PinfollowWarning,
            stacklevel=3,
        )


def dump_config(config: Mapping[str, Any]) -> str:
    """The resolved configuration as YAML text."""
    return yaml.safe_dump(_plain(config), sort_keys=False, default_flow_style=None)


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value
