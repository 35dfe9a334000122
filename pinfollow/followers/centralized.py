"""HC: the follower's rows of the centralized solution, eq. 4 (it knows the task)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..agents.base import AgentContext
from ..fast import kernels
from ..law.inverse import DEFAULT_DAMPING, Damping, WeightedInverse
from ..law.kinematics import compiled_plan
from ..law.partition import JointPartition
from ..law.posture import Posture
from ..law.task import FrameTask, task_velocity
from .base import Follower, finite_command

if TYPE_CHECKING:
    from typing_extensions import Self


class CentralizedFollower(Follower):
    """The follower's rows of the centralized solution (eq. 4), knowing the task and ``γ``.

    ``q̇_F = [J# v_L + N q̂̇]_F`` with ``v_L = −γ (x − x_d)``; :meth:`set_target` tells it
    the target. ``v_F`` reports the ``v_L`` it used.

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task frame and axes.
        posture: q̂ and K (eq. 3).
        weights: W over the active joints (n,).
        gain: γ of the task [1/s].
        damping: Damping near singular tasks.

    Attributes:
        compiled: The compiled tick's plan, or ``None`` (the plain NumPy path).
    """

    type_name = "centralized"
    condition = "HC"
    knows_target = True

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        weights: np.ndarray,
        gain: float,
        *,
        damping: Damping = DEFAULT_DAMPING,
    ):
        super().__init__(model, partition, task, posture)
        self.gain = float(gain)
        self.inverse = WeightedInverse(weights, damping)
        self.target = np.zeros(task.dim)
        self._active = partition.active_idx
        self._follower = partition.follower_slice
        self.compiled: kernels.TickPlan | None = compiled_plan(
            self.inverse, task.axis_index, self._active,
            np.arange(partition.n_leader, partition.n_active), posture,
        )  # fmt: skip

    @classmethod
    def from_config(cls, ctx: AgentContext, params: Mapping[str, Any]) -> Self:
        """The follower with the config's weights, task gain γ and damping."""
        return cls(
            ctx.model, ctx.partition, ctx.task, ctx.posture, ctx.weights, ctx.gain,
            damping=ctx.damping,
        )  # fmt: skip

    @property
    def weights(self) -> np.ndarray:  # noqa: D102 (see Follower)
        return self.inverse.weights

    @property
    def last_damping(self) -> float:
        """λ² of the last tick: the damping added near a singular task (0 away from it)."""
        plan = self.compiled
        return plan.damping if plan is not None else self.inverse.last_damping

    def set_target(self, x_d: np.ndarray) -> None:
        """The target the leader is reaching for (m,) [m]."""
        self.target = np.asarray(x_d, dtype=float)

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102 (documented in Follower)
        q, xdot, dt = self.check_measurement(q, xdot, dt)
        if self.compiled is not None:
            out = self.kinematics.reach_tick(
                self.compiled, self.posture, q, self.target, self.gain, self.v_F
            )
            if out is not None:
                return finite_command(out, xdot)  # a target of 1e308 overflows
        x, J = self.kinematics.evaluate(q)
        self.v_F = task_velocity(x, self.target, self.gain)
        hat = self.posture.velocity(q)[self._active]
        return finite_command(self.inverse.solve(J, self.v_F, hat)[self._follower], xdot)

    def command_holding(self, q, J, held, held_velocity):  # noqa: D102 (see Follower)
        hat = self.posture.velocity(q)[self._active]
        cols = self.partition.n_leader + np.asarray(held, dtype=np.intp)
        out = self.inverse.solve_holding(J, self.v_F, hat, cols, held_velocity)
        return out[self._follower]
