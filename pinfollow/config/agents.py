"""``follower:`` and ``leader:`` → the two agents, and the paper's α warnings.

Followers: ``intent-filter`` (eq. 6, lines 2–3) and its ablations ``synergy-only`` and
``nullspace-only``, ``centralized``, ``fixed``, ``linear-synergy``. Leaders: ``paper``
(eq. 6, line 1), ``simulated-human`` and ``recorded``.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PinfollowWarning, suggest
from ..followers import (
    FOLLOWER_TYPES,
    CentralizedFollower,
    FixedFollower,
    Follower,
    IntentFilterFollower,
    LinearSynergyFollower,
)
from ..human import Participant, ParticipantJoints, RecordedLeader, SimulatedHuman, read_recording
from ..inverse import Damping
from ..leaders import LEADER_ASSUMPTIONS, PaperLeader
from ..partition import JointPartition
from ..posture import posture_from_names
from .problem import Problem, joint_weights
from .reader import Reader, kind, located

LEADER_TYPES = ("paper", "simulated-human", "recorded")
#: Leaders that model a person and keep to the velocity limits of their joints (a
#: recording is replayed as it was).
SIMULATED_LEADERS = ("paper", "simulated-human")
#: Follower types that filter the leader's intent with a rate α (eq. 6, line 3).
ALPHA_TYPES = ("intent-filter", "synergy-only", "nullspace-only")
#: Default α [1/s].
DEFAULT_ALPHA = 10.0


def build_follower(
    r: Reader, problem: Problem, damping: Damping
) -> tuple[Follower, dict[str, Any]]:
    """``follower:`` → the follower agent and its resolved section.

    Raises:
        ConfigError: An unknown type, a non-positive α, an initial estimate of the
            wrong size, a malformed synergy, invalid weights.
    """
    fol = r.section("follower")
    ftype = r.string(
        "follower.type", r.get("follower", "type", "intent-filter", cfg=fol), list(FOLLOWER_TYPES)
    )
    over = joint_weights(r, "follower.weights", fol.get("weights"), problem.active)
    weights = problem.weight_vector(r, "follower.weights", over)
    p = problem
    resolved: dict[str, Any] = {"type": ftype}
    v0 = _initial_estimate(r, fol, p.task.dim, resolved)
    if ftype in ALPHA_TYPES:
        alpha = r.number(
            "follower.alpha", r.get("follower", "alpha", DEFAULT_ALPHA, cfg=fol), positive=True
        )
        resolved["alpha"] = alpha
        follower: Follower = IntentFilterFollower(
            p.model,
            p.partition,
            p.task,
            p.posture,
            weights,
            alpha,
            use_synergy=ftype != "nullspace-only",
            use_nullspace=ftype != "synergy-only",
            damping=damping,
            v_F0=v0,
        )
    elif ftype == "centralized":
        follower = CentralizedFollower(
            p.model, p.partition, p.task, p.posture, weights, p.gain, damping=damping
        )
    elif ftype == "fixed":
        follower = FixedFollower(p.model, p.partition, p.task, p.posture)
    else:  # linear-synergy
        S = _synergy_matrix(r, fol.get("synergy"), p.partition)
        resolved["synergy"] = copy.deepcopy(dict(fol["synergy"]))
        follower = LinearSynergyFollower(p.model, p.partition, p.task, p.posture, S)
    for key in ("alpha", "synergy"):  # kept for a later change of type
        if fol.get(key) is not None and key not in resolved:
            resolved[key] = copy.deepcopy(fol[key])
    resolved["weights"] = over
    return follower, resolved


def _initial_estimate(
    r: Reader, fol: Mapping[str, Any], dim: int, resolved: dict[str, Any]
) -> np.ndarray | None:
    """``follower.initial_estimate``: v_F at t = 0 [m/s] (``None``: zero)."""
    v0 = fol.get("initial_estimate")
    if v0 is None:
        return None
    if not isinstance(v0, list) or len(v0) != dim:
        raise r.error("follower.initial_estimate", f"expected {dim} numbers, got {kind(v0)}")
    out = np.array([r.number("follower.initial_estimate", v) for v in v0])
    resolved["initial_estimate"] = out.tolist()
    return out


def _synergy_matrix(r: Reader, value: Any, partition: JointPartition) -> np.ndarray:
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


@dataclass
class LeaderSection:
    """The leader of ``leader:`` and what it changes in the scenario.

    Attributes:
        leader: The leader agent.
        follower: The follower (a simulated participant with a centralized follower
            moves the follower joints itself, so this may replace the configured one).
        resolved: The resolved ``leader`` section.
        initial: Initial values by joint name the leader imposes (a recording's start).
    """

    leader: Any
    follower: Follower
    resolved: dict[str, Any]
    initial: dict[str, float] = field(default_factory=dict)


def build_leader(
    r: Reader,
    problem: Problem,
    damping: Damping,
    follower: Follower,
    ftype: str,
    *,
    base: Path,
    dt: float,
    duration: float = np.inf,
) -> LeaderSection:
    """``leader:`` → the leader agent (``paper``, ``simulated-human`` or ``recorded``).

    Args:
        r: The config's reader.
        problem: Partition, task, posture and weights.
        damping: Damping of the inverses near singularities.
        follower: The configured follower (an ``aware`` leader plans with its synergy).
        ftype: The follower's type.
        base: Folder that ``leader.recording`` is relative to.
        dt: The simulation's time step [s].
        duration: The simulation's length [s] (a recording is read up to its end).

    Raises:
        ConfigError: An unknown type or assumption, invalid weights, participant or
            recording.
    """
    lead = r.section("leader", required=False)
    ltype = r.string("leader.type", r.get("leader", "type", "paper", cfg=lead), LEADER_TYPES)
    assumes = r.string(
        "leader.assumes", r.get("leader", "assumes", "paper", cfg=lead), LEADER_ASSUMPTIONS
    )
    over = joint_weights(r, "leader.weights", lead.get("weights"), problem.active)
    weights = problem.weight_vector(r, "leader.weights", over)
    synergy = (
        follower.linear_map() if assumes == "aware" and hasattr(follower, "linear_map") else None
    )
    resolved: dict[str, Any] = {"type": ltype, "assumes": assumes, "weights": over}
    if ltype == "recorded":
        return _recorded_leader(r, lead, problem, follower, base, dt, resolved, duration)
    if ltype == "simulated-human":
        return _simulated_human(
            r, lead, problem, damping, follower, ftype, over, synergy, resolved, dt
        )
    p = problem
    leader = PaperLeader(
        p.model, p.partition, p.task, p.posture, weights, p.gain, synergy=synergy, damping=damping
    )
    return LeaderSection(leader, follower, resolved)


def _recorded_leader(
    r: Reader,
    lead: Mapping[str, Any],
    problem: Problem,
    follower: Follower,
    base: Path,
    dt: float,
    resolved: dict[str, Any],
    duration: float = np.inf,
) -> LeaderSection:
    """``leader.type: recorded``: replays ``leader.recording``, which also sets q0 of its joints."""
    model, partition = problem.model, problem.partition
    rec = r.string("leader.recording", r.get("leader", "recording", cfg=lead))
    path = (base / rec).resolve()
    for name in partition.leader_names:
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1 or joint.nv != 1:
            raise r.error("leader.recording", f"joint {name!r} has more than one coordinate")
    with located(r, "leader.recording"):
        times, angles = read_recording(path, partition.leader_names, until=duration + dt)
        leader = RecordedLeader(partition, times, angles, dt)
    start = leader.position(0.0)
    initial = {
        name: float(value) for name, value in zip(partition.leader_names, start, strict=True)
    }
    resolved["recording"] = str(path)
    return LeaderSection(leader, follower, resolved, initial)


def _simulated_human(
    r: Reader,
    lead: Mapping[str, Any],
    problem: Problem,
    damping: Damping,
    follower: Follower,
    ftype: str,
    over: Mapping[str, Any],
    synergy: np.ndarray | None,
    resolved: dict[str, Any],
    dt: float,
) -> LeaderSection:
    """``leader.type: simulated-human``: a participant model of ``leader.participant``.

    With a centralized follower this is condition HC: the participant moves every
    joint itself, and the follower joints just carry out its command.
    """
    p = problem
    with located(r, "leader.participant"):
        values = r.mapping("leader.participant", lead.get("participant") or {})
        participant = Participant.from_mapping(
            {k: v for k, v in values.items() if v is not None}  # null: the default
        )
        r.only_active("leader.participant.weights", participant.weights, p.active)
        weights = p.weight_vector(r, "leader.participant", {**over, **participant.weights})
        human_posture = posture_from_names(
            p.model, p.reference, {**p.posture_gains, **participant.posture_gains}
        )
        mode = "all" if ftype == "centralized" else ("aware" if synergy is not None else "paper")
        leader = SimulatedHuman(
            p.model,
            p.partition,
            p.task,
            human_posture,
            weights,
            participant.gain or p.gain,
            participant,
            mode=mode,
            synergy=synergy,
            damping=damping,
            dt=dt,
        )
        if mode == "all":
            follower = ParticipantJoints(p.model, p.partition, p.task, human_posture, leader)
    resolved["participant"] = participant.to_mapping()
    return LeaderSection(leader, follower, resolved)


def warn_conditions(
    ftype: str, alpha: float | None, gain: float, gains: np.ndarray, file: str | None
) -> None:
    """Warn when α ≤ γ or α ≤ max(K): the paper's sufficient condition for convergence fails.

    Called by the scenario builder, so that the warning points at its caller.

    Args:
        ftype: The follower's type (only ``intent-filter`` and ``synergy-only`` warn).
        alpha: The follower's α [1/s].
        gain: γ of the task [1/s].
        gains: K of the active joints [1/s].
        file: The config file, named in the message.
    """
    if ftype not in ("intent-filter", "synergy-only") or alpha is None:
        return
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
