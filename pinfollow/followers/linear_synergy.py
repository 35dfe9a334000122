"""SS: a linear joint synergy of the leader's joints, ``q̇_F = S q̇_L``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..agents.base import AgentContext
from ..agents.parameters import Parameter
from ..errors import PinfollowError, suggest
from ..law.partition import JointPartition
from ..law.posture import Posture
from ..law.task import FrameTask
from .base import Follower, finite_command

if TYPE_CHECKING:
    from typing_extensions import Self

SYNERGY = Parameter(
    "synergy",
    "mapping",
    "The matrix `S` of `q̇_F = S q̇_L`, as {follower joint: {leader joint: coefficient}} "
    "(one-coordinate joints only), e.g. `{elbow: {shoulder: 1.0}}`.",
)


class LinearSynergyFollower(Follower):
    """``q̇_F = S q̇_L`` with ``follower.synergy`` (the paper: ``q̇_3 = q̇_2``).

    ``q̇_L`` is the measured leader joint velocity (``qdot`` of :meth:`step`); without a
    measurement it is the finite difference of the last two configurations.

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task frame and axes.
        posture: q̂ and K (unused: a synergy has no posture term).
        synergy: ``S``, shape (n − l) × l.
    """

    type_name = "linear-synergy"
    condition = "SS"
    parameters = (SYNERGY,)
    uses_qdot = True

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        synergy: np.ndarray,
    ):
        super().__init__(model, partition, task, posture)
        S = np.array(synergy, dtype=float)
        shape = (partition.n_follower, partition.n_leader)
        if S.shape != shape or not np.all(np.isfinite(S)):
            raise PinfollowError(f"synergy matrix must be finite with shape {shape}; got {S.shape}")
        self.synergy = S
        self._q_prev: np.ndarray | None = None

    @classmethod
    def from_config(cls, ctx: AgentContext, params: Mapping[str, Any]) -> Self:
        """The follower with ``S`` from ``follower.synergy`` (by joint name)."""
        S = synergy_matrix(ctx, params["synergy"])
        return cls(ctx.model, ctx.partition, ctx.task, ctx.posture, S)

    def reset(self) -> None:  # noqa: D102 (documented in Follower)
        super().reset()
        self._q_prev = None

    def linear_map(self) -> np.ndarray:
        """``S`` with ``q̇_F = S q̇_L`` (what an aware leader plans with)."""
        return self.synergy

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102 (documented in Follower)
        q, xdot, dt = self.check_measurement(q, xdot, dt)
        if qdot is not None:
            qdot_L = np.asarray(qdot, dtype=float)[self.partition.leader_idx]
        elif self._q_prev is not None:
            qdot_L = pin.difference(self.model, self._q_prev, q)[self.partition.leader_idx] / dt
        else:
            qdot_L = np.zeros(self.partition.n_leader)
        qdot_F = finite_command(self.synergy @ qdot_L, xdot)  # a dt of 1e-320 s overflows
        self._q_prev = np.array(q, dtype=float)
        return qdot_F


def synergy_matrix(ctx: AgentContext, spec: Mapping[str, Any]) -> np.ndarray:
    """``follower.synergy``: {follower joint: {leader joint: coefficient}} → S.

    Raises:
        ConfigError: An empty synergy, a name that is not a follower (leader) joint, a
            coefficient that is not a number, joints with several coordinates.
    """
    partition = ctx.partition
    S = np.zeros((partition.n_follower, partition.n_leader))
    if not spec:
        raise ctx.error("synergy", "linear-synergy needs a synergy, e.g. {elbow: {shoulder: 1.0}}")
    fol_names, lead_names = partition.follower_names, partition.leader_names
    for fname, row in spec.items():
        key = f"synergy.{fname}"
        if fname not in fol_names:
            raise ctx.error(
                key,
                f"not a follower joint.{suggest(str(fname), fol_names)} "
                f"Follower joints: {', '.join(fol_names)}",
            )
        if not isinstance(row, Mapping):
            raise ctx.error(key, "expected a mapping of leader joint to coefficient")
        i = fol_names.index(fname)
        for lname, coef in row.items():
            if lname not in lead_names:
                raise ctx.error(
                    f"{key}.{lname}",
                    f"not a leader joint.{suggest(str(lname), lead_names)} "
                    f"Leader joints: {', '.join(lead_names)}",
                )
            if (
                isinstance(coef, bool)
                or not isinstance(coef, (int, float))
                or not np.isfinite(coef)
            ):
                raise ctx.error(f"{key}.{lname}", f"expected a finite number, got {coef!r}")
            S[i, lead_names.index(lname)] = float(coef)
    if partition.n_follower != len(fol_names) or partition.n_leader != len(lead_names):
        raise ctx.error("synergy", "a synergy by joint name needs one-coordinate joints")
    return S
