"""How far the task frame can reach: a sound bound from the chain's geometry.

The moving joints on the way from the root to the task frame are ``j_1 … j_k`` (the
leader and follower joints among its ancestors; every other joint keeps its initial
value; a coupled joint moves when the coordinate it follows does). The origin ``o_1`` of
``j_1`` never moves. A joint that only rotates (revolute,
continuous, spherical, universal) keeps the distance from its origin to the next moving
joint's origin — or, for ``j_k``, to the frame — whatever the joints do, so by the
triangle inequality the frame stays within

    ``R = Σ_i |o_{i+1} − o_i|``    (``o_{k+1}`` the frame's origin)

of ``o_1``: for the 3-link arm the sum of its link lengths, 0.6 + 0.3 + 0.25 = 1.15 m
from the hip. A target ``x_d`` on the task axes is out of reach when
``|o_1[axes] − x_d| > R``. The bound is *sound*: it never calls a reachable target
unreachable (joint limits only shrink the reachable set). It is not tight (a target
inside ``R`` may still be out of reach), and a chain with a joint that translates
(prismatic, planar, free-flyer) gets ``R = inf``: no verdict.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..models.coupling import mimic_of, source_of
from .kinematics import check_model_size

#: Joint types that only rotate about a point fixed in their parent (Pinocchio names).
_ROTATING = ("JointModelSpherical", "JointModelSphericalZYX", "JointModelUniversal")
#: Relative slack on the comparison (rounding of the placements).
_SLACK = 1e-9


@dataclass(frozen=True)
class ReachBound:
    """A ball in which the task frame stays, whatever the moving joints do.

    Attributes:
        center: ``o_1``, the origin of the first moving joint [m], world frame (3,).
        radius: ``R`` [m]; ``inf`` when the chain can translate.
        first_joint: The name of ``j_1`` (``None`` when no moving joint moves the frame).
        joints: The moving joints between the root and the frame, root first.
    """

    center: np.ndarray
    radius: float
    first_joint: str | None
    joints: tuple[str, ...]

    def distance(self, target: np.ndarray, axis_index: Sequence[int] | np.ndarray) -> float:
        """Distance [m] from ``center`` to ``target`` (given on the task axes)."""
        diff = self.center[np.asarray(axis_index, dtype=np.intp)] - np.asarray(target, float)
        return float(np.linalg.norm(diff))

    def out_of_reach(
        self, targets: np.ndarray, axis_index: Sequence[int] | np.ndarray
    ) -> list[int]:
        """Indices of the targets (G × m) farther from ``center`` than ``radius``."""
        if math.isinf(self.radius):
            return []
        limit = self.radius * (1 + _SLACK) + _SLACK
        return [
            i for i, target in enumerate(np.atleast_2d(targets))
            if self.distance(target, axis_index) > limit
        ]  # fmt: skip


def _rotates_only(joint: pin.JointModel) -> bool:
    name = joint.shortname()
    return name.startswith("JointModelR") or name in _ROTATING


def _rotates(model: pin.Model, data: pin.Data, q0: np.ndarray, jid: int) -> bool:
    """Whether joint ``jid`` only rotates about a point fixed in its parent.

    A coupled (mimic) joint does when its placement in its parent keeps its origin as its
    source coordinate moves (a revolute joint does, a prismatic one does not).
    """
    if mimic_of(model, jid) is None:
        return _rotates_only(model.joints[jid])
    q1 = np.array(q0, dtype=float)
    q1[model.joints[source_of(model, jid)].idx_q] += 0.5
    moved = model.createData()
    pin.forwardKinematics(model, moved, q1)
    return bool(np.allclose(moved.liMi[jid].translation, data.liMi[jid].translation, atol=1e-12))


def reach_bound(
    model: pin.Model, frame_id: int, moving: Sequence[str], q0: np.ndarray
) -> ReachBound:
    """The ball of the module docstring for a frame of ``model``.

    Args:
        model: The model.
        frame_id: The task frame.
        moving: Names of the joints that move (leader and follower joints).
        q0: The configuration the other joints keep.

    Returns:
        The bound (``radius`` 0 and the frame's position when nothing moves it).
    """
    check_model_size(model)
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q0, dtype=float))
    frame_pos = np.array(data.oMf[frame_id].translation)
    moving_set = set(moving)
    chain = []
    jid = int(model.frames[frame_id].parentJoint)
    while jid > 0:
        chain.append(jid)
        jid = int(model.parents[jid])
    ids = [j for j in reversed(chain) if str(model.names[source_of(model, j)]) in moving_set]
    if not ids:
        return ReachBound(frame_pos, 0.0, None, ())
    names = tuple(str(model.names[j]) for j in ids)
    if not all(_rotates(model, data, q0, j) for j in ids):
        return ReachBound(np.array(data.oMi[ids[0]].translation), math.inf, names[0], names)
    origins = [np.array(data.oMi[j].translation) for j in ids] + [frame_pos]
    radius = float(
        sum(np.linalg.norm(b - a) for a, b in zip(origins[:-1], origins[1:], strict=True))
    )
    return ReachBound(origins[0], radius, names[0], names)
