"""Coupled joints: joints that follow fewer coordinates, ``q = q0 + C q_r``, as Pinocchio mimic joints.

A biomechanical model drives several joints by one coordinate (the shoulder rhythm of
MoBL-ARMS: ten clavicle and scapula rotations follow the shoulder elevation). Each such
joint is a :class:`Coupling`: ``q_joint = scaling * q_source + offset``. The model keeps
one configuration coordinate per independent coordinate only: a coupled joint becomes a
Pinocchio mimic joint (``pin.transformJointIntoMimic``), with no coordinate of its own, so
``model.nq``, ``model.nv``, the Jacobians (``J_r = J C``: the mimic's motion is added to
its source's column), the limits and the integration are those of the independent
coordinates, and every layer above works on them unchanged.

Pinocchio's mimic joints follow a joint of a smaller index (one added before them). A
coupled joint may come first in the tree (the clavicle before the shoulder elevation
that drives it): then the coordinate gets a joint of its own, a leaf on the tree that
moves nothing, added just before the first joint it drives; the joint of that name is
renamed ``<name>_joint`` and follows it at scaling 1 (:class:`TreeBuilder`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from ..errors import ModelError


@dataclass(frozen=True)
class Coupling:
    """One joint following a coordinate: ``q_joint = scaling * q_source + offset``.

    Attributes:
        joint: The coupled joint's name.
        source: The name of the coordinate it follows (an independent joint).
        scaling: ``∂q_joint / ∂q_source`` [1, rad/m or m/rad].
        offset: ``q_joint`` at ``q_source = 0`` [rad or m].
        origin: What declared it, for messages (``MJCF equality 'x'``).
    """

    joint: str
    source: str
    scaling: float
    offset: float
    origin: str = ""

    def describe(self) -> str:
        """``joint = s·source + o`` with the origin."""
        sign = "-" if self.offset < 0 else "+"
        text = f"{self.joint} = {self.scaling:g}·{self.source} {sign} {abs(self.offset):g}"
        return f"{text} ({self.origin})" if self.origin else text


@dataclass(frozen=True)
class Coordinate:
    """An independent coordinate that drives coupled joints.

    Attributes:
        name: Its name (the joint of that name in the model).
        rotational: An angle [rad] (``True``) or a length [m].
        lower: Lower limit [rad or m] (``-inf``: none).
        upper: Upper limit [rad or m] (``inf``: none).
    """

    name: str
    rotational: bool
    lower: float = -math.inf
    upper: float = math.inf


def resolve_chains(couplings: Sequence[Coupling]) -> list[Coupling]:
    """Couplings with every source an independent coordinate.

    A joint that follows a coupled joint follows that joint's source:
    ``a = s1 b + o1, b = s2 c + o2`` gives ``a = s1 s2 c + (s1 o2 + o1)``.

    Raises:
        ModelError: A joint is coupled twice, or couplings form a cycle.
    """
    by_joint: dict[str, Coupling] = {}
    for c in couplings:
        if c.joint == c.source:
            raise ModelError(f"coupling {c.describe()}: a joint cannot follow itself")
        if c.joint in by_joint:
            raise ModelError(
                f"joint {c.joint!r} is coupled twice: {by_joint[c.joint].describe()} and "
                f"{c.describe()}"
            )
        by_joint[c.joint] = c
    out = []
    for c in couplings:
        seen = [c.joint]
        cur = c
        while cur.source in by_joint:
            if cur.source in seen:
                cycle = " -> ".join([*seen, cur.source])
                raise ModelError(f"coupled joints form a cycle: {cycle}")
            seen.append(cur.source)
            up = by_joint[cur.source]
            cur = replace(
                cur,
                source=up.source,
                scaling=cur.scaling * up.scaling,
                offset=cur.scaling * up.offset + cur.offset,
            )
        out.append(cur)
    return out


def _motion_kind(joint: pin.JointModel) -> str:
    name = joint.shortname()
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"):
        return "revolute"
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"):
        return "prismatic"
    return name


@dataclass
class TreeBuilder:
    """Builds a Pinocchio model joint by joint (parents first), coordinates before the joints they follow.

    Args:
        couplings: The couplings of the model (sources independent: :func:`resolve_chains`).
        coordinates: The sources' kinds and limits, by name.
    """

    couplings: Sequence[Coupling]
    coordinates: Mapping[str, Coordinate]
    model: pin.Model = field(default_factory=pin.Model)
    renamed: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._following = {c.joint: c for c in self.couplings}
        self._extra: list[Coupling] = []

    def add_joint(
        self,
        parent: int,
        joint_model: pin.JointModel,
        placement: pin.SE3,
        name: str,
        lower: np.ndarray | None = None,
        upper: np.ndarray | None = None,
    ) -> int:
        """Add a joint (``model.addJoint``) and its JOINT frame; returns its index.

        When ``name`` follows a coordinate that has no joint yet, the coordinate's joint
        (a leaf that moves nothing) is added first, as a child of ``parent`` at
        ``placement``. When ``name`` is a coordinate whose leaf is already there, the
        joint is added as ``<name>_joint`` following it at scaling 1.
        """
        coupling = self._following.get(name)
        if coupling is not None and not self.model.existJointName(coupling.source):
            self._add_coordinate(parent, placement, self.coordinates[coupling.source])
        if name in self.coordinates and self.model.existJointName(name):
            new = f"{name}_joint"
            while self.model.existJointName(new) or new in self._following:
                new += "_"
            self.renamed[name] = new
            self._extra.append(Coupling(new, name, 1.0, 0.0, f"the joint of coordinate {name}"))
            name = new
        nq = joint_model.nq
        lo = np.full(nq, -np.inf) if lower is None else np.asarray(lower, dtype=float)
        hi = np.full(nq, np.inf) if upper is None else np.asarray(upper, dtype=float)
        big = np.full(joint_model.nv, np.inf)
        jid = self.model.addJoint(parent, joint_model, placement, name, big, big, lo, hi)
        self.model.addJointFrame(jid)
        return int(jid)

    def _add_coordinate(self, parent: int, placement: pin.SE3, coordinate: Coordinate) -> None:
        jm = pin.JointModelRX() if coordinate.rotational else pin.JointModelPX()
        lo, hi = np.array([coordinate.lower]), np.array([coordinate.upper])
        big = np.array([np.inf])
        jid = self.model.addJoint(parent, jm, placement, coordinate.name, big, big, lo, hi)
        self.model.addJointFrame(jid)

    def result_couplings(self) -> list[Coupling]:
        """The couplings by the joints' final names (renamed coordinate joints included)."""
        return [*self.couplings, *self._extra]


def narrowed_limits(
    model: pin.Model, couplings: Sequence[Coupling]
) -> dict[str, tuple[float, float]]:
    """Each source's limits intersected with the preimages of its followers' limits.

    A follower with range ``[lo, hi]`` bounds its source to ``[(lo - o)/s, (hi - o)/s]``
    (bounds swapped for ``s < 0``; no bound for ``s = 0``).

    Raises:
        ModelError: A source is left with an empty range.
    """
    out: dict[str, tuple[float, float]] = {}
    for c in couplings:
        src = model.joints[model.getJointId(c.source)]
        lo, hi = out.get(
            c.source,
            (
                float(model.lowerPositionLimit[src.idx_q]),
                float(model.upperPositionLimit[src.idx_q]),
            ),
        )
        j = model.joints[model.getJointId(c.joint)]
        jlo, jhi = (
            float(model.lowerPositionLimit[j.idx_q]),
            float(model.upperPositionLimit[j.idx_q]),
        )
        if c.scaling != 0:
            a, b = (jlo - c.offset) / c.scaling, (jhi - c.offset) / c.scaling
            if c.scaling < 0:
                a, b = b, a
            lo, hi = max(lo, a), min(hi, b)
        if lo > hi:
            raise ModelError(
                f"coordinate {c.source!r}: no value keeps every coupled joint in its range "
                f"(after {c.describe()}: [{lo:g}, {hi:g}])"
            )
        out[c.source] = (lo, hi)
    return out


def apply_couplings(model: pin.Model, couplings: Sequence[Coupling]) -> pin.Model:
    """A copy of ``model`` whose coupled joints are mimic joints of their sources.

    The sources' limits are narrowed first (:func:`narrowed_limits`), as the coupled
    joints lose theirs. Frames, joint indices and the joint order stay as they are, so a
    geometry model built for ``model`` stays valid.

    Raises:
        ModelError: A coupling names a joint that is not in the model, a joint that is not
            revolute or prismatic, or a source added after its joint.
    """
    for c in couplings:
        for name in (c.joint, c.source):
            if not model.existJointName(name):
                raise ModelError(f"coupling {c.describe()}: no joint {name!r} in the model")
            kind = _motion_kind(model.joints[model.getJointId(name)])
            if kind not in ("revolute", "prismatic"):
                raise ModelError(
                    f"coupling {c.describe()}: joint {name!r} is a {kind}; only revolute "
                    "and prismatic joints can be coupled"
                )
        if model.getJointId(c.source) > model.getJointId(c.joint):
            raise ModelError(
                f"coupling {c.describe()}: the source comes after the joint in the tree"
            )
    limits = narrowed_limits(model, couplings)
    out = model.copy()
    for name, (lo, hi) in limits.items():
        idx = out.joints[out.getJointId(name)].idx_q
        out.lowerPositionLimit[idx] = lo
        out.upperPositionLimit[idx] = hi
    for c in sorted(couplings, key=lambda c: model.getJointId(c.joint)):
        out = pin.transformJointIntoMimic(
            out, out.getJointId(c.source), out.getJointId(c.joint), c.scaling, c.offset
        )
    return out


def mimic_of(model: pin.Model, joint_id: int) -> pin.JointModelMimic | None:
    """The mimic joint model of joint ``joint_id``, or ``None`` for an independent joint."""
    joint = model.joints[joint_id]
    if joint.shortname() != "JointModelMimic":
        return None
    return joint.extract()


def source_of(model: pin.Model, joint_id: int) -> int:
    """The joint whose coordinate moves joint ``joint_id`` (itself when it is independent)."""
    mimic = mimic_of(model, joint_id)
    if mimic is None:
        return joint_id
    for i, j in zip(model.mimicking_joints, model.mimicked_joints, strict=True):
        if int(i) == joint_id:
            return int(j)
    raise ModelError(f"joint {model.names[joint_id]!r}: a mimic joint with no source")


def coupled_description(model: pin.Model, joint_id: int) -> str | None:
    """Why joint ``joint_id`` cannot be named as a coordinate, or ``None`` when it can.

    A mimic joint has no coordinate of its own: the message names the one it follows.
    """
    mimic = mimic_of(model, joint_id)
    if mimic is None:
        return None
    name = str(model.names[joint_id])
    source = str(model.names[source_of(model, joint_id)])
    sign = "-" if mimic.offset < 0 else "+"
    return (
        f"joint {name!r} is coupled: it follows {source!r} ({name} = {mimic.scaling:g}·{source}"
        f" {sign} {abs(mimic.offset):g}) and has no coordinate of its own; name {source!r} "
        "instead"
    )


def joint_values(model: pin.Model, q: np.ndarray) -> dict[str, float]:
    """The value of every one-coordinate joint at ``q``, coupled joints included [rad or m].

    ``q_joint = scaling * q_source + offset`` for a mimic joint (``q = q0 + C q_r``).
    """
    out = {}
    for jid in range(1, model.njoints):
        name = str(model.names[jid])
        mimic = mimic_of(model, jid)
        joint = model.joints[jid]
        if mimic is not None:
            out[name] = float(mimic.scaling * q[joint.idx_q] + mimic.offset)
        elif joint.nq == 1:
            out[name] = float(q[joint.idx_q])
    return out


def coupling_matrix(model: pin.Model, joints: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """``q0`` and ``C`` of ``q = q0 + C q_r`` over the one-coordinate ``joints`` (q_r: the model's q).

    Only for models whose every coordinate is a plain one (nq = nv).
    """
    q0 = np.zeros(len(joints))
    C = np.zeros((len(joints), model.nq))
    for i, name in enumerate(joints):
        jid = model.getJointId(name)
        joint = model.joints[jid]
        mimic = mimic_of(model, jid)
        if mimic is not None:
            q0[i] = mimic.offset
            C[i, joint.idx_q] = mimic.scaling
        else:
            C[i, joint.idx_q] = 1.0
    return q0, C


def locked_with_followers(
    couplings: Sequence[Coupling], locked: Mapping[str, float]
) -> dict[str, float]:
    """``locked`` with every joint that follows a locked coordinate, at its coupled value.

    Raises:
        ModelError: A coupled joint is locked by itself (lock its source instead).
    """
    by_joint = {c.joint: c for c in couplings}
    out = dict(locked)
    for name in locked:
        if name in by_joint:
            c = by_joint[name]
            raise ModelError(
                f"joint {name!r} follows {c.source!r} ({c.describe()}); lock {c.source!r} "
                "instead, which holds every joint that follows it"
            )
    for c in couplings:
        if c.source in locked:
            out[c.joint] = c.scaling * float(locked[c.source]) + c.offset
    return out


def random_configurations(model: pin.Model, n: int, seed: int = 0) -> list[np.ndarray]:
    """``n`` configurations inside the limits (in ``[-π, π]`` where a coordinate has none)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -math.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, math.pi)
    out = []
    for _ in range(n):
        q = rng.uniform(np.maximum(lo, -math.pi), np.minimum(hi, math.pi))
        for joint in model.joints[1:]:
            kind = joint.shortname()
            if kind in ("JointModelSpherical", "JointModelFreeFlyer"):
                start = joint.idx_q + (3 if kind == "JointModelFreeFlyer" else 0)
                quat = rng.normal(size=4)
                q[start : start + 4] = quat / np.linalg.norm(quat)
        out.append(q)
    return out
