"""The shared problem both agents solve: ``partition:``, ``task:``, ``posture:``, ``weights:``.

These are the paper's J = [J_L J_F] (eq. 1), the task x(q) with its feedback gain γ and
targets x_d (eq. 2), the posture q̂ with its gains K and the weights W (eq. 4–5).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import PinfollowError, PinfollowWarning, UnknownJointError
from ..law.partition import JointPartition, tangent_vector
from ..law.posture import Posture, posture_from_names
from ..law.reach import reach_bound
from ..law.task import FrameTask
from .reader import Reader, kind, located

#: Range of positive finite weights (outside it the weighted solve loses all precision).
WEIGHT_MIN, WEIGHT_MAX = 1e-9, 1e9


@dataclass(frozen=True)
class Problem:
    """What a config says about the chain, the task and the agents' shared assumptions.

    Attributes:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task x(q).
        gain: γ of the task feedback ``v_L = -γ (x - x_d)`` [1/s].
        targets: The targets x_d, one row each [m].
        target_duration: How long each target is held [s].
        posture: q̂ and K.
        reference: q̂ by joint name, as configured.
        posture_gains: K by joint name, as configured [1/s].
        weights: W by joint name, as configured (missing joints: 1).
    """

    model: Any
    partition: JointPartition
    task: FrameTask
    gain: float
    targets: np.ndarray
    target_duration: float
    posture: Posture
    reference: dict[str, Any]
    posture_gains: dict[str, Any]
    weights: dict[str, Any]

    @property
    def active(self) -> list[str]:
        """Leader then follower joint names: the joints that move."""
        return self.partition.leader_names + self.partition.follower_names

    def resolved(self) -> dict[str, Any]:
        """The sections ``partition``, ``task``, ``posture`` and ``weights`` as plain values."""
        return {
            "partition": {
                "leader": list(self.partition.leader_names),
                "follower": list(self.partition.follower_names),
            },
            "task": {
                "frame": self.task.frame,
                "axes": list(self.task.axes),
                "gain": self.gain,
                "targets": self.targets.tolist(),
                "target_duration": self.target_duration,
            },
            "posture": {"reference": self.reference, "gains": self.posture_gains},
            "weights": self.weights,
        }

    def weight_vector(self, r: Reader, key: str, overrides: Mapping[str, Any]) -> np.ndarray:
        """The diagonal of an agent's W over the active coordinates.

        Args:
            r: The config's reader.
            key: Dotted key of ``overrides``, where a size mismatch is reported.
            overrides: The agent's own weights by joint name, over the common ones.
        """
        with located(r, key):
            return tangent_vector(
                self.model, {**self.weights, **overrides}, self.active, default=1.0
            )


def build_problem(r: Reader, model: Any) -> Problem:
    """Read ``partition:``, ``task:``, ``posture:`` and ``weights:``, in that order."""
    partition = build_partition(r, model)
    task, gain, targets, target_duration = build_task(r, model)
    posture, reference, posture_gains = build_posture(r, model)
    active = partition.leader_names + partition.follower_names
    weights = joint_weights(r, "weights", r.cfg.get("weights"), active)
    return Problem(
        model=model,
        partition=partition,
        task=task,
        gain=gain,
        targets=targets,
        target_duration=target_duration,
        posture=posture,
        reference=reference,
        posture_gains=posture_gains,
        weights=weights,
    )


def build_partition(r: Reader, model: Any) -> JointPartition:
    """``partition:`` → the leader/follower split, each error at the side it concerns.

    Raises:
        ConfigError: At ``partition.leader`` or ``partition.follower``: an empty or
            repeated list, an unknown joint, or a joint on both sides (reported at
            ``partition.follower``).
    """
    leader = r.names("partition.leader", r.get("partition", "leader"))
    follower = r.names("partition.follower", r.get("partition", "follower"))
    for side, names in (("leader", leader), ("follower", follower)):
        if not names:
            raise r.error(
                f"partition.{side}", f"the {side} has no joints; give at least one joint name"
            )
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise r.error(
                f"partition.{side}", f"joint(s) {', '.join(dup)} listed twice for the {side}"
            )
    both = [n for n in follower if n in leader]
    if both:
        named = ", ".join(repr(n) for n in both)
        raise r.error(
            "partition.follower",
            f"joint {named} is in both lists: it is also a leader joint; "
            "each joint belongs to one agent"
            if len(both) == 1
            else f"joints {named} are in both lists: they are also leader joints; "
            "each joint belongs to one agent",
        )
    try:
        partition = JointPartition(model, leader, follower)
    except UnknownJointError as exc:
        side = "leader" if exc.name in leader else "follower"
        raise r.error(f"partition.{side}", str(exc)) from None
    except PinfollowError as exc:
        raise r.error("partition", str(exc)) from None
    return partition


def build_task(r: Reader, model: Any) -> tuple[FrameTask, float, np.ndarray, float]:
    """``task:`` → the task, its gain γ [1/s], targets x_d [m] and target duration [s].

    Raises:
        ConfigError: An unknown frame or axis, a target of the wrong size, a gain or
            duration that is not positive.
    """
    with located(r, "task"):
        frame = r.string("task.frame", r.get("task", "frame"))
        axes_value = r.get("task", "axes", ["x", "y", "z"])
        if not isinstance(axes_value, list) or not all(isinstance(a, str) for a in axes_value):
            raise r.error(
                "task.axes", f"expected a list of axis names (x, y, z), got {kind(axes_value)}"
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
    return task, gain, targets, target_duration


def _targets(r: Reader, dim: int) -> np.ndarray:
    """``task.targets``: a list of targets of ``dim`` numbers each (one may be written flat)."""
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
                f"expected {dim} numbers (one per task axis), got {kind(tgt)}"
                + (f" of length {len(tgt)}" if isinstance(tgt, list) else ""),
            )
        out.append([r.number(key, v) for v in tgt])
    return np.array(out, dtype=float)


def build_posture(r: Reader, model: Any) -> tuple[Posture, dict[str, Any], dict[str, Any]]:
    """``posture:`` → q̂ and K (``qdot_hat = -K·difference(q_hat, q)``).

    Returns:
        The posture, and q̂ and K by joint name as configured.
    """
    with located(r, "posture"):
        post = r.section("posture", required=False)
        reference = r.joint_numbers("posture.reference", post.get("reference") or {})
        gains = r.joint_numbers("posture.gains", post.get("gains") or {}, minimum=0.0)
        posture = posture_from_names(model, reference, gains)
    return posture, reference, gains


def joint_weights(r: Reader, key: str, value: Any, active: list[str]) -> dict[str, Any]:
    """Weights by joint name (``weights``, ``leader.weights``, ``follower.weights``).

    Each is 0 (the limit w → 0: the joint moves freely), ``inf`` (the joint does not
    move) or within [WEIGHT_MIN, WEIGHT_MAX]; only active joints may be named.
    """
    with located(r, key):
        weights = r.joint_numbers(key, value or {}, minimum=0.0, allow_inf=True)
        r.only_active(key, weights, active)
        _weight_range(r, key, weights)
    return weights


def _weight_range(r: Reader, key: str, values: Mapping[str, Any]) -> None:
    """Positive finite weights must stay within [WEIGHT_MIN, WEIGHT_MAX] (0 and inf are limits)."""
    for name, value in values.items():
        for w in value if isinstance(value, list) else [value]:
            if 0 < w < WEIGHT_MIN or WEIGHT_MAX < w < math.inf:
                raise r.error(
                    f"{key}.{name}",
                    f"expected 0, inf or a weight between {WEIGHT_MIN:g} and {WEIGHT_MAX:g}, "
                    f"got {w:g} (0 is the limit w -> 0, inf a joint that does not move)",
                )


def check_reach(problem: Problem, q0: np.ndarray, file: str | None) -> list[int]:
    """Warn about each target outside the chain's reach (:mod:`pinfollow.law.reach`).

    Returns:
        The indices of those targets.
    """
    bound = reach_bound(problem.model, problem.task.frame_id, problem.active, q0)
    far = bound.out_of_reach(problem.targets, problem.task.axis_index)
    where = f"{file}: " if file else ""
    for i in far:
        target = ", ".join(f"{v:g}" for v in problem.targets[i])
        warnings.warn(
            f"{where}task.targets[{i}] = [{target}] is out of reach: "
            f"{bound.distance(problem.targets[i], problem.task.axis_index):.4g} m from the "
            f"{bound.first_joint} joint on the axes {', '.join(problem.task.axes)}, and frame "
            f"{problem.task.frame!r} stays within {bound.radius:.4g} m of it (the lengths "
            f"from {bound.first_joint} to the frame); the run will end short of it",
            PinfollowWarning,
            stacklevel=4,
        )
    return far
