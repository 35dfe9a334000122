"""The proposed follower (PC): the intent filter of eq. 6, lines 2–3."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..agents.base import AgentContext
from ..agents.parameters import Parameter
from ..errors import PinfollowError
from ..fast import kernels
from ..law.inverse import DEFAULT_DAMPING, Damping, WeightedInverse
from ..law.kinematics import compiled_plan
from ..law.partition import JointPartition
from ..law.posture import Posture
from ..law.task import FrameTask
from .base import Follower, finite_command
from .plan import IntentPlan, estimate_step

if TYPE_CHECKING:
    from typing_extensions import Self

_F64 = np.dtype(np.float64)
# looked up once: the compiled tick is a few microseconds, each lookup tens of nanoseconds
_ND = np.ndarray
_frame_jacobian = pin.computeFrameJacobian
_LWA = pin.LOCAL_WORLD_ALIGNED
_OK, _HAT_GIVEN, _SINGULAR = kernels.OK, kernels.HAT_GIVEN, kernels.SINGULAR

#: Default α [1/s].
DEFAULT_ALPHA = 10.0

ALPHA = Parameter(
    "alpha",
    "number",
    "α, the rate of the intent estimate `v̇_F = −α (v_F − ẋ)` (eq. 6 line 3) [1/s].",
    default=DEFAULT_ALPHA,
    positive=True,
)
INITIAL_ESTIMATE = Parameter(
    "initial_estimate",
    "numbers",
    "`v_F` at t = 0, m numbers [m/s].",
    default=None,
    default_doc="zeros",
)


class IntentFilterFollower(Follower):
    """Eq. 6 lines 2–3: synergy and null-space terms with the intent estimate ``v_F``.

    ``v̇_F = −α (v_F − ẋ)`` (explicit Euler over the last tick, step ``min(α·dt, 1)``:
    :func:`estimate_step`), then ``q̇_F = J_F# v_F + N_F q̂̇`` with the follower's own W.
    With ``use_synergy=False`` the estimate is held at zero (PC-N); with
    ``use_nullspace=False`` the posture term is dropped (PC-S).

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task frame and axes.
        posture: q̂ and K (eq. 3).
        weights: The follower's assumption of W over the active joints (n,).
        alpha: α, the estimation rate [1/s], > 0.
        use_synergy: Update the estimate from ``ẋ`` (``False``: PC-N); ``None``: the
            class's :attr:`synergy_term`.
        use_nullspace: Add the posture term (``False``: PC-S); ``None``: the class's
            :attr:`nullspace_term`.
        damping: Damping near singular tasks.
        v_F0: Initial estimate (m,) [m/s].
        fast: Use the compiled kernel (:mod:`pinfollow.fast.kernels`): ``None`` when it
            applies and the compiled path is on (:func:`pinfollow.fast.kernels.enabled`),
            ``False`` never, ``True`` whenever numba is installed, or raise.

    Attributes:
        compiled: The compiled tick's plan, or ``None`` (the reference NumPy step,
            :meth:`step_reference`).
    """

    type_name = "intent-filter"
    condition = "PC"
    parameters = (ALPHA, INITIAL_ESTIMATE)
    #: Whether the synergy term ``J_F# v_F`` and the null-space term ``N_F q̂̇`` of eq. 6
    #: line 2 are on by default (the ablations PC-S and PC-N switch one off).
    synergy_term: bool = True
    nullspace_term: bool = True

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        weights: np.ndarray,
        alpha: float,
        *,
        use_synergy: bool | None = None,
        use_nullspace: bool | None = None,
        damping: Damping = DEFAULT_DAMPING,
        v_F0: np.ndarray | None = None,
        fast: bool | None = None,
    ):
        super().__init__(model, partition, task, posture, v_F0)
        if isinstance(alpha, bool) or not (alpha > 0 and np.isfinite(alpha)):
            raise PinfollowError(f"alpha must be a positive number; got {alpha!r}")
        self.alpha = float(alpha)
        self.use_synergy = self.synergy_term if use_synergy is None else use_synergy
        self.use_nullspace = self.nullspace_term if use_nullspace is None else use_nullspace
        self.inverse = WeightedInverse(weights, damping)
        if not self.use_synergy:
            self.v_F0 = np.zeros(task.dim)
            self.v_F = self.v_F0.copy()
        self._active = partition.active_idx
        self._follower = partition.follower_slice
        self._q_shape, self._x_shape = (model.nq,), (task.dim,)
        self._data, self._frame_id = self.kinematics.data, task.frame_id
        self.compiled = self._compiled_plan(fast)

    @classmethod
    def from_config(cls, ctx: AgentContext, params: Mapping[str, Any]) -> Self:
        """The follower with ``follower.alpha``, ``follower.initial_estimate`` and its weights."""
        v0 = params["initial_estimate"]
        if v0 is not None and len(v0) != ctx.task.dim:
            raise ctx.error(
                "initial_estimate",
                f"expected {ctx.task.dim} numbers (one per task axis), got a list of {len(v0)}",
            )
        return cls(
            ctx.model, ctx.partition, ctx.task, ctx.posture, ctx.weights, params["alpha"],
            damping=ctx.damping, v_F0=None if v0 is None else np.array(v0, dtype=float),
        )  # fmt: skip

    def _compiled_plan(self, fast: bool | None) -> kernels.TickPlan | None:
        """The compiled tick's arrays (:mod:`pinfollow.fast.kernels`), or ``None`` (reference)."""
        if fast is False:
            return None
        plan = compiled_plan(
            self.inverse, self.task.axis_index, self._active,
            np.arange(self.partition.n_leader, self.partition.n_active),
            self.posture if self.use_nullspace else None,
            alpha=self.alpha, use_synergy=self.use_synergy, require=bool(fast),
        )  # fmt: skip
        if plan is None and fast:
            raise PinfollowError(
                "the compiled path needs numba, positive finite weights and m <= 3"
            )
        return plan

    # -- declared hooks --------------------------------------------------------------------

    @property
    def weights(self) -> np.ndarray:  # noqa: D102 (see Follower)
        return self.inverse.weights

    @property
    def last_sigma(self) -> float:
        """σ of the last tick: smallest eigenvalue of ``JW⁻¹Jᵀ`` (task conditioning)."""
        plan = self.compiled
        return plan.sigma if plan is not None else self.inverse.last_sigma

    @property
    def last_damping(self) -> float:
        """λ² of the last tick: the damping added near a singular task (0 away from it)."""
        plan = self.compiled
        return plan.damping if plan is not None else self.inverse.last_damping

    def intent_plan(self) -> IntentPlan | None:
        """This follower's tick for the safety stage, when :meth:`step` is this class's.

        A subclass that overrides :meth:`step` runs its own step instead (``None``). The
        plan's :attr:`~pinfollow.followers.plan.IntentPlan.kernel` is the compiled plan
        when the posture velocity is computed in the kernel (not ``HAT_GIVEN``, a posture
        velocity from ``pin.difference``).
        """
        if type(self).step is not IntentFilterFollower.step:
            return None
        plan = self.compiled
        kernel = plan if plan is not None and plan.hat_mode != kernels.HAT_GIVEN else None
        return IntentPlan(
            alpha=self.alpha,
            synergy=self.use_synergy,
            inverse=self.inverse,
            posture=self.posture if self.use_nullspace else None,
            active=self._active,
            rows=self._follower,
            kernel=kernel,
        )

    def assumption_warnings(self, gain: float, posture_gains: np.ndarray) -> list[str]:
        """α ≤ γ or α ≤ max(K): the paper's sufficient condition for convergence fails."""
        if not self.use_synergy:  # PC-N: no estimate to converge
            return []
        out = []
        k_max = float(posture_gains.max()) if posture_gains.size else 0.0
        if self.alpha <= gain:
            out.append(
                f"follower.alpha = {self.alpha:g} <= task.gain = {gain:g}: the paper's "
                "sufficient condition for stable tracking (alpha > gamma) does not hold"
            )
        if self.alpha <= k_max:
            out.append(
                f"follower.alpha = {self.alpha:g} <= max posture gain = {k_max:g}: the "
                "paper's sufficient condition (alpha > K) does not hold"
            )
        return out

    # -- the tick --------------------------------------------------------------------------

    def update_estimate(self, xdot: np.ndarray, dt: float) -> None:
        """``v_F ← v_F − a·(v_F − ẋ)``, ``a = min(α·dt, 1)``: eq. 6 line 3."""
        if self.use_synergy:
            self.v_F = self._next_estimate(xdot, dt)

    def _next_estimate(self, xdot: np.ndarray, dt: float) -> np.ndarray:
        """``v_F − a·(v_F − ẋ)``, ``a = min(α·dt, 1)`` (eq. 6 line 3), as a new array."""
        return self.v_F - estimate_step(self.alpha, dt) * (self.v_F - xdot)

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102 (documented in Follower)
        plan = self.compiled
        if plan is None:
            return self.step_reference(q, xdot, dt)
        # the compiled tick takes float64 arrays of the right size and a float dt; anything
        # else is converted (or refused) first. Each check here is a sizeable part of a tick.
        if (
            type(dt) is not float
            or type(q) is not _ND
            or q.dtype is not _F64
            or q.shape != self._q_shape
        ):
            q, xdot, dt = self.check_measurement(q, xdot, dt)
        elif xdot is not None and (
            type(xdot) is not _ND or xdot.dtype is not _F64 or xdot.shape != self._x_shape
        ):
            q, xdot, dt = self.check_measurement(q, xdot, dt)
        J6 = _frame_jacobian(self.model, self._data, q, self._frame_id, _LWA)
        if plan.hat_mode == _HAT_GIVEN:
            plan.set_hat(self.posture.velocity(q)[self._active])
        observed = xdot is not None
        status = kernels.intent_filter_step(
            J6, q, xdot if observed else plan.zeros_m, observed, dt, self.v_F,
            plan.fbuf, plan.ibuf, plan.out,
        )  # fmt: skip
        if status == _OK:
            return plan.out.copy()
        # nothing was updated: the reference step decides (it refuses a bad measurement or
        # a command beyond the float range; solves an exactly singular, undamped task)
        qdot_F = self.step_reference(q, xdot, dt)
        if status == _SINGULAR:
            plan.fbuf[kernels.F_SIGMA] = self.inverse.last_sigma
            plan.fbuf[kernels.F_LAMBDA2] = self.inverse.last_damping
        return qdot_F

    def step_reference(self, q: Any, xdot: Any, dt: Any) -> np.ndarray:
        """:meth:`step` in NumPy: the reference the compiled kernel is tested against.

        Raises:
            MeasurementError: A measurement it cannot use, or one that makes a command
                beyond the float range (:func:`~pinfollow.followers.base.finite_command`);
                ``v_F`` is then unchanged.
        """
        q, xdot, dt = self.check_measurement(q, xdot, dt)
        v = self.v_F
        if xdot is not None and self.use_synergy:  # eq. 6 line 3, as _next_estimate
            v = v - estimate_step(self.alpha, dt) * (v - xdot)
        qdot_F = self._command(q, v)
        if not math.isfinite(sum(qdot_F.tolist())):  # a sum is finite only if every term is
            qdot_F = finite_command(qdot_F, xdot)
        self.v_F = v
        return qdot_F

    def _command(self, q: np.ndarray, v_F: np.ndarray) -> np.ndarray:
        """``q̇_F = J_F# v_F + N_F q̂̇`` at ``q`` with the estimate ``v_F`` (eq. 6 line 2)."""
        J = self.kinematics.jacobian(q)
        hat = self.posture.velocity(q)[self._active] if self.use_nullspace else None
        return self.inverse.solve(J, v_F, hat)[self._follower]

    def command_holding(self, q, J, held, held_velocity):  # noqa: D102 (see Follower)
        hat = self.posture.velocity(q)[self._active] if self.use_nullspace else None
        cols = self.partition.n_leader + np.asarray(held, dtype=np.intp)
        out = self.inverse.solve_holding(J, self.v_F, hat, cols, held_velocity)
        return out[self._follower]
