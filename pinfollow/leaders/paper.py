"""The paper's leader: the model-based leader of eq. 6, line 1."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..agents.base import AgentContext
from ..errors import PinfollowError
from ..fast import kernels
from ..followers.base import Follower
from ..law.inverse import DEFAULT_DAMPING, Damping, WeightedInverse
from ..law.kinematics import compiled_plan
from ..law.partition import JointPartition
from ..law.posture import Posture
from ..law.task import FrameTask, task_velocity
from .base import ASSUMES, Leader

if TYPE_CHECKING:
    from typing_extensions import Self


class PaperLeader(Leader):
    """The model-based leader of eq. 6 line 1.

    The paper's leader knows the task (``v_L = −γ (x − x_d)``, eq. 2) and solves the
    inverse kinematics with its own W. What it assumes about the follower is its own
    choice (``leader.assumes``):

    * ``paper``: the follower does its share of eq. 4, so the leader keeps its rows of the
      centralized solution: ``q̇_L = J_L# v_L + N_L q̂̇`` (eq. 6 line 1);
    * ``aware``: it plans with what the follower really does. For a follower that is a
      linear map of the leader, ``q̇_F = S q̇_L`` (fixed: ``S = 0``; a linear synergy),
      the task Jacobian seen by the leader is ``J_L + J_F S`` and it solves eq. 4 on its
      own joints. Other followers are not a fixed map of ``q̇_L``; with them ``aware``
      is ``paper``.

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task frame and axes.
        posture: q̂ and K (eq. 3).
        weights: The leader's W over the active joints (n,).
        gain: γ of ``v_L = −γ (x − x_d)`` [1/s], > 0.
        synergy: For ``assumes="aware"``: ``S`` with ``q̇_F = S q̇_L``, or ``None`` when
            the follower is not a linear map of the leader (then ``aware`` = ``paper``).
        damping: Damping near singular tasks.

    Attributes:
        compiled: The compiled tick's plan, or ``None`` (the plain NumPy path).
    """

    type_name = "paper"
    keeps_speed_limits = True
    parameters = (ASSUMES,)

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        weights: np.ndarray,
        gain: float,
        *,
        synergy: np.ndarray | None = None,
        damping: Damping = DEFAULT_DAMPING,
    ):
        super().__init__(model, partition, task, posture)
        if not (gain > 0 and np.isfinite(gain)):
            raise PinfollowError(f"the task gain must be a positive number; got {gain!r}")
        self.gain = float(gain)
        self._active = partition.active_idx
        weights = np.asarray(weights, dtype=float)
        self.synergy = None if synergy is None else np.asarray(synergy, dtype=float)
        self.compiled: kernels.TickPlan | None = None
        if self.synergy is None:
            self.inverse = WeightedInverse(weights, damping)
            self.compiled = compiled_plan(
                self.inverse, task.axis_index, self._active,
                np.arange(partition.n_leader), posture,
            )  # fmt: skip
        else:
            self.inverse = WeightedInverse(weights[partition.leader_slice], damping)
        self._v_L = np.zeros(task.dim)

    @classmethod
    def from_config(cls, ctx: AgentContext, params: Mapping[str, Any]) -> Self:
        """The leader with its weights, the task gain γ and, if ``aware``, the follower's S."""
        follower = ctx.follower
        aware = params["assumes"] == "aware" and isinstance(follower, Follower)
        synergy = follower.linear_map() if isinstance(follower, Follower) and aware else None
        return cls(
            ctx.model, ctx.partition, ctx.task, ctx.posture, ctx.weights, ctx.gain,
            synergy=synergy, damping=ctx.damping,
        )  # fmt: skip

    def task_velocity(self, x: np.ndarray, x_d: np.ndarray) -> np.ndarray:
        """``v_L = −γ (x − x_d)`` (eq. 2)."""
        return task_velocity(x, x_d, self.gain)

    def command(self, q: np.ndarray, x_d: np.ndarray, t: float) -> np.ndarray:
        """The leader's tangent velocity (l,) at ``q`` reaching for ``x_d``."""
        if self.compiled is not None:
            out = self.kinematics.reach_tick(
                self.compiled, self.posture, q, x_d, self.gain, self._v_L
            )
            if out is not None:
                return out
        x, J = self.kinematics.evaluate(q)
        v_L = self.task_velocity(x, x_d)
        hat = self.posture.velocity(q)[self._active]
        if self.synergy is None:
            return self.inverse.solve(J, v_L, hat)[self.partition.leader_slice]
        ls, fs = self.partition.leader_slice, self.partition.follower_slice
        J_seen = J[:, ls] + J[:, fs] @ self.synergy
        return self.inverse.solve(J_seen, v_L, hat[ls])
