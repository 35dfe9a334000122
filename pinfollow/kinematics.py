"""An agent's own view of the chain: its Pinocchio data, the task and the active columns."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from . import kernels
from .partition import JointPartition
from .posture import Posture
from .task import FrameTask


class TaskKinematics:
    """Task position and the Jacobian of the moving joints, ``J = [J_L J_F]`` (eq. 1).

    Each agent owns one (its own ``pin.Data``), as the follower would on hardware.

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints; ``J``'s columns are ``partition.active_idx``.
        task: The task frame and axes.
    """

    def __init__(self, model: pin.Model, partition: JointPartition, task: FrameTask):
        self.model = model
        self.data = model.createData()
        self.partition = partition
        self.task = task
        self._rows = task.axis_index
        self._cols = cols = partition.active_idx
        # J6 is a C-ordered 6 × nv array: one `take` of flat indices selects J = J6[rows][:, cols]
        self._flat = (task.axis_index[:, None] * model.nv + cols[None, :]).ravel()
        self._shape = (task.dim, cols.size)

    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Task position (m,) and ``J`` over the active joints (m × n) at ``q``."""
        J6 = pin.computeFrameJacobian(
            self.model, self.data, q, self.task.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        x = self.data.oMf[self.task.frame_id].translation[self._rows]
        return x, J6.take(self._flat).reshape(self._shape)

    def reach_tick(
        self,
        plan: kernels.TickPlan,
        posture: Posture,
        q: np.ndarray,
        x_d: np.ndarray,
        gain: float,
        v: np.ndarray,
    ) -> np.ndarray | None:
        """The compiled tick of an agent that knows the task (eq. 2 then eq. 4).

        ``v`` receives ``v = −γ (x − x_d)``. Returns the agent's velocities (a new array),
        or ``None`` where the kernel declines (an exactly singular, undamped task): the
        caller then takes its plain path.
        """
        J6 = pin.computeFrameJacobian(
            self.model, self.data, q, self.task.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        if plan.hat_mode == kernels.HAT_GIVEN:
            plan.set_hat(posture.velocity(q)[self._cols])
        position = self.data.oMf[self.task.frame_id].translation
        status = kernels.reach_step(J6, position, q, x_d, gain, v, plan.fbuf, plan.ibuf, plan.out)
        return plan.out.copy() if status == kernels.OK else None
