"""Which joints the leader moves, which the follower moves (eq. 1: ``J = [J_L J_F]``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import PartitionError, UnknownJointError
from ..models.coupling import coupled_description


class JointPartition:
    """Leader and follower joints as index arrays into the tangent space.

    A joint with several velocity coordinates (a spherical or free-flyer joint)
    contributes all of them; configuration and tangent sizes may differ (a continuous
    joint has nq = 2, nv = 1). Joints in neither list do not move. An existing partition
    is valid: both sides are non-empty, disjoint and name real joints.

    Attributes:
        leader_names: Leader joint names, in the order given.
        follower_names: Follower joint names, in the order given.
        leader_idx: Tangent indices of the leader's coordinates (``v[leader_idx]``).
        follower_idx: Tangent indices of the follower's coordinates.
        active_idx: ``leader_idx`` then ``follower_idx``: the columns of ``J``.
        nv: Size of the model's tangent space.
    """

    def __init__(self, model: pin.Model, leader: Sequence[str], follower: Sequence[str]):
        valid = [str(n) for n in model.names[1:]]
        self.leader_names = self._names(leader, "leader")
        self.follower_names = self._names(follower, "follower")
        both = sorted(set(self.leader_names) & set(self.follower_names))
        if both:
            raise PartitionError(
                f"joint(s) {', '.join(both)} are in both the leader and the follower list; "
                "each joint belongs to one agent"
            )
        for name in (*self.leader_names, *self.follower_names):
            if not model.existJointName(name):
                raise UnknownJointError(name, valid)
            if model.joints[model.getJointId(name)].nv == 0:
                coupled = coupled_description(model, model.getJointId(name))
                raise PartitionError(
                    coupled or f"joint {name!r} has no velocity coordinate to command"
                )
        self.nv = int(model.nv)
        self.leader_idx = self._indices(model, self.leader_names)
        self.follower_idx = self._indices(model, self.follower_names)
        self.active_idx = np.concatenate([self.leader_idx, self.follower_idx])
        for arr in (self.leader_idx, self.follower_idx, self.active_idx):
            arr.setflags(write=False)
        #: Slices of the active columns: ``J_active[:, leader_slice]`` is J_L.
        self.leader_slice = slice(0, self.n_leader)
        self.follower_slice = slice(self.n_leader, self.n_active)

    @staticmethod
    def _names(names: Sequence[str], side: str) -> list[str]:
        if isinstance(names, str):
            names = [names]
        out = [str(n) for n in names]
        if not out:
            raise PartitionError(f"the {side} has no joints; give at least one joint name")
        dup = sorted({n for n in out if out.count(n) > 1})
        if dup:
            raise PartitionError(f"joint(s) {', '.join(dup)} listed twice for the {side}")
        return out

    @staticmethod
    def _indices(model: pin.Model, names: list[str]) -> np.ndarray:
        idx: list[int] = []
        for name in names:
            joint = model.joints[model.getJointId(name)]
            idx.extend(range(joint.idx_v, joint.idx_v + joint.nv))
        return np.array(idx, dtype=np.intp)

    @property
    def n_leader(self) -> int:
        """Number of leader tangent coordinates (l)."""
        return int(self.leader_idx.size)

    @property
    def n_follower(self) -> int:
        """Number of follower tangent coordinates (n - l)."""
        return int(self.follower_idx.size)

    @property
    def n_active(self) -> int:
        """Number of tangent coordinates that move (n)."""
        return int(self.active_idx.size)

    def split(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Split a full Jacobian (m × nv) into ``J_L`` (m × l) and ``J_F`` (m × (n-l)), eq. 1."""
        J = np.asarray(J)
        if J.ndim != 2 or J.shape[1] != self.nv:
            raise PartitionError(f"expected a Jacobian with {self.nv} columns, got shape {J.shape}")
        return J[:, self.leader_idx], J[:, self.follower_idx]

    def assemble(self, qdot_L: np.ndarray, qdot_F: np.ndarray) -> np.ndarray:
        """Full tangent velocity (nv) from the two agents' blocks; other joints get 0."""
        v = np.zeros(self.nv)
        v[self.leader_idx] = qdot_L
        v[self.follower_idx] = qdot_F
        return v

    def __repr__(self) -> str:
        return f"JointPartition(leader={self.leader_names}, follower={self.follower_names})"


def tangent_vector(
    model: pin.Model,
    values: dict[str, float | list[float]],
    joints: list[str] | None = None,
    default: float = 0.0,
) -> np.ndarray:
    """A per-tangent-coordinate vector from values given by joint name.

    Args:
        model: The model.
        values: Joint name → a number (every coordinate of the joint) or a list of the
            joint's nv numbers.
        joints: The joints the vector runs over, in order; ``None`` for the whole
            tangent space (nv) in model order.
        default: Value of the coordinates of joints not in ``values``.

    Raises:
        UnknownJointError: A name in ``values`` is not a joint of the model.
        PartitionError: A list does not have the joint's nv entries.
    """
    valid = [str(n) for n in model.names[1:]]
    for name in values:
        if not model.existJointName(name):
            raise UnknownJointError(name, valid)
        coupled = coupled_description(model, model.getJointId(name))
        if coupled is not None:
            raise PartitionError(coupled)
    order = valid if joints is None else joints
    out: list[float] = []
    for name in order:
        nv = model.joints[model.getJointId(name)].nv
        val = values.get(name, default)
        arr = np.atleast_1d(np.asarray(val, dtype=float))
        if arr.size == 1:
            out.extend([float(arr[0])] * nv)
        elif arr.size == nv:
            out.extend(arr.tolist())
        else:
            raise PartitionError(
                f"joint {name!r} has {nv} velocity coordinate(s); got {arr.size} values"
            )
    return np.array(out)
