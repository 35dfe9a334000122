"""An agent's own view of the chain: its Pinocchio data, the task and the active columns.

Each agent owns one Pinocchio data (:class:`TaskKinematics`), and a Pinocchio data holds
the second-order derivatives of the dynamics as four tensors of nv × nv × nv numbers,
whatever the caller computes: about 32·nv³ bytes (:func:`data_bytes`), 0.9 GB for a chain of
300 joints, 4.6 GB for a run that builds five of them. Models are bounded up front
(:data:`MAX_DOF`, :func:`check_model_size`), before any data is made.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from ..fast import kernels
from .inverse import WeightedInverse
from .partition import JointPartition
from .posture import Posture
from .task import FrameTask

#: The most degrees of freedom (nv) of a model an agent builds its kinematics for: a
#: Pinocchio data of it holds about 40 MB (:func:`data_bytes`); humanoids have 30–60.
MAX_DOF = 100


def data_bytes(nv: int) -> int:
    """About what one Pinocchio data of a model of ``nv`` degrees of freedom holds [bytes].

    Four nv × nv × nv tensors of 8-byte floats (the second-order derivatives of the
    dynamics), some 33 nv × nv matrices and about 43 kB per degree of freedom: fitted to
    the resident growth of a chain's data at nv = 50, 100, 200, and held to it within 25 %
    by ``tests/law/test_model_size.py``.
    """
    return 32 * nv**3 + 264 * nv**2 + 42_600 * nv


def check_model_size(model: pin.Model, what: str = "the model") -> None:
    """Refuse a model of more than :data:`MAX_DOF` degrees of freedom, before any data is made.

    A URDF of 60 kB can describe a chain of 300 joints, whose Pinocchio data alone would
    take 0.9 GB per agent (cubic in nv); refused here with what it would cost instead.

    Raises:
        ModelError: ``model.nv > MAX_DOF``.
    """
    nv = int(model.nv)
    if nv <= MAX_DOF:
        return
    raise ModelError(
        f"{what} has {nv} degrees of freedom (nv), more than the {MAX_DOF} pinfollow "
        f"builds agents for: each agent's Pinocchio data grows as nv³ "
        f"(about {data_bytes(nv) / 1e6:,.0f} MB each here, {data_bytes(MAX_DOF) / 1e6:.0f} MB "
        f"at {MAX_DOF}). Remove the joints the run does not move with `model.locked` "
        "(they are held at a value), or load a URDF of the chain the task needs"
    )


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

    Raises:
        ModelError: The model has more than :data:`MAX_DOF` degrees of freedom
            (:func:`check_model_size`).

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints; ``J``'s columns are ``partition.active_idx``.
        task: The task frame and axes.
    """

    def __init__(self, model: pin.Model, partition: JointPartition, task: FrameTask):
        check_model_size(model)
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
        caller then takes its reference (NumPy) path.
        """
        J6 = pin.computeFrameJacobian(
            self.model, self.data, q, self.task.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        if plan.hat_mode == kernels.HAT_GIVEN:
            plan.set_hat(posture.velocity(q)[self._cols])
        position = self.data.oMf[self.task.frame_id].translation
        status = kernels.reach_step(J6, position, q, x_d, gain, v, plan.fbuf, plan.ibuf, plan.out)
        return plan.out.copy() if status == kernels.OK else None
