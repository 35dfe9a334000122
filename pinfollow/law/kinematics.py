"""An agent's own view of the chain: its Pinocchio data, the task and the active columns."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..fast import kernels
from .inverse import WeightedInverse
from .partition import JointPartition
from .posture import Posture
from .task import FrameTask


def compiled_plan(
    inverse: WeightedInverse,
    rows: np.ndarray,
    cols: np.ndarray,
    sel: np.ndarray,
    posture: Posture | None,
    *,
    alpha: float = 0.0,
    use_synergy: bool = False,
    require: bool = False,
) -> kernels.TickPlan | None:
    """The compiled tick of an agent (:func:`pinfollow.fast.kernels.make_plan`), or ``None``.

    The kernels apply when the compiled path is on (:func:`pinfollow.fast.kernels.enabled`;
    with ``require``, whenever numba is installed), the weights are positive and finite
    (zero and infinite weights take the KKT path of
    :class:`~pinfollow.law.inverse.WeightedInverse`) and m ≤ 3.

    Args:
        inverse: The agent's weighted inverse (weights over ``cols``, damping).
        rows: Task rows of the 6 × nv frame Jacobian (m,).
        cols: Tangent indices of the active joints (n,).
        sel: Positions in ``0..n-1`` of the velocities the agent outputs.
        posture: The posture term, or ``None`` for none.
        alpha: α of the intent filter (followers) [1/s].
        use_synergy: Whether the estimate is updated (followers).
        require: Compile the kernels even where :func:`pinfollow.fast.kernels.use_compiled`
            switched them off (an agent built with ``fast=True``).
    """
    if inverse.zero or not inverse.all_moving or rows.size > 3:
        return None
    if not (kernels.load() if require else kernels.enabled()):
        return None
    if posture is None:
        hat_mode = kernels.HAT_NONE
    elif posture.is_euclidean:
        hat_mode = kernels.HAT_EUCLIDEAN
    else:
        hat_mode = kernels.HAT_GIVEN
    n = cols.size
    euclidean = posture is not None and hat_mode == kernels.HAT_EUCLIDEAN
    return kernels.make_plan(
        1.0 / inverse.weights,
        inverse.damping.threshold,
        inverse.damping.max_damping,
        rows,
        cols,
        sel,
        hat_mode=hat_mode,
        q_ref=posture.reference[cols] if euclidean and posture is not None else np.zeros(n),
        gains=posture.gains[cols] if posture is not None else np.zeros(n),
        alpha=alpha,
        use_synergy=use_synergy,
    )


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

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """``J`` over the active joints (m × n) at ``q``: :meth:`evaluate` without the position."""
        J6 = pin.computeFrameJacobian(
            self.model, self.data, q, self.task.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        return J6.take(self._flat).reshape(self._shape)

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
