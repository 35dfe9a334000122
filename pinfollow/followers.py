"""Follower agents: the intent filter of eq. 6 and the paper's comparison conditions.

Every follower has the same real-time interface, used alike by a hardware loop and by
:func:`pinfollow.simulate`::

    follower.reset()
    qdot_F = follower.step(q, xdot, dt)      # at every tick

``q`` is the measured configuration, ``xdot`` the task velocity observed over the last
tick (``None`` at the first tick, when nothing was observed yet) and ``dt`` the length
of that tick [s]. The result is the follower's tangent velocity (n − l,).

The paper's conditions (section V): PC = :class:`IntentFilterFollower` (eq. 6),
PC-S = the same without its null-space term, PC-N = the same with ``v_F = 0``,
FE = :class:`FixedFollower`, SS = :class:`LinearSynergyFollower`,
HC = :class:`CentralizedFollower` (knows ``v_L``, eq. 4).
"""

from __future__ import annotations

import abc

import numpy as np
import pinocchio as pin

from . import kernels
from .errors import MeasurementError, PinfollowError
from .inverse import DEFAULT_DAMPING, Damping, WeightedInverse
from .kinematics import TaskKinematics
from .partition import JointPartition
from .posture import Posture
from .task import FrameTask


class Follower(abc.ABC):
    """Base of the followers: holds the kinematics, the posture and the intent estimate.

    Attributes:
        v_F: The follower's current estimate of the leader's intended task velocity (m,).
        knows_target: ``True`` for a follower that is told the target (centralized).
    """

    knows_target = False

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        v_F0: np.ndarray | None = None,
    ):
        self.model = model
        self.partition = partition
        self.task = task
        self.posture = posture
        self.kinematics = TaskKinematics(model, partition, task)
        m = task.dim
        self.v_F0 = np.zeros(m) if v_F0 is None else np.array(v_F0, dtype=float).reshape(m)
        self.v_F = self.v_F0.copy()
        self._nq, self._nv = model.nq, model.nv
        self._q_shape = (model.nq,)
        # inverses with some follower columns frozen, by frozen set (see command_holding)
        self._held_cache: dict[tuple[int, ...], WeightedInverse] = {}

    def reset(self) -> None:
        """Forget what was observed: ``v_F`` back to its initial value."""
        self.v_F = self.v_F0.copy()

    def check_measurement(self, q: np.ndarray, xdot: np.ndarray | None, dt: float) -> None:
        """Reject measurements that cannot be used (wrong size, NaN/inf, ``dt ≤ 0``)."""
        if q.shape != (self._nq,) or not np.all(np.isfinite(q)):
            raise MeasurementError(f"q must be {self._nq} finite numbers; got {q!r}")
        if xdot is not None and (xdot.shape != self.v_F.shape or not np.all(np.isfinite(xdot))):
            raise MeasurementError(f"xdot must be {self.v_F.size} finite numbers; got {xdot!r}")
        if xdot is not None and not (dt > 0 and np.isfinite(dt)):
            raise MeasurementError(f"dt must be a positive number of seconds; got {dt!r}")

    @abc.abstractmethod
    def step(
        self,
        q: np.ndarray,
        xdot: np.ndarray | None,
        dt: float,
        qdot: np.ndarray | None = None,
    ) -> np.ndarray:
        """One real-time tick: measurements in, follower tangent velocity out.

        Args:
            q: Measured configuration (nq,).
            xdot: Task velocity observed over the last tick (m,) [m/s], ``None`` at the
                first tick.
            dt: Duration of the last tick [s].
            qdot: Measured joint velocity (nv,), used only by followers that need the
                leader's joint velocity (linear synergy).

        Returns:
            The follower's tangent velocity (n − l,).
        """

    def command_holding(
        self, q: np.ndarray, J: np.ndarray, held: np.ndarray, held_velocity: np.ndarray
    ) -> np.ndarray | None:
        """Hook for joint limits: this tick's command with some follower coordinates held.

        Called after :meth:`step` at the same ``q``. Followers that solve eq. 4 re-solve
        it with the held coordinates frozen (infinite weight) at ``held_velocity``, so the
        other coordinates take over what they can; the others return ``None`` (they cannot
        redistribute, and the caller clamps or scales instead).

        Args:
            q: The configuration of the last :meth:`step` (nq,).
            J: Task Jacobian over the active joints at ``q`` (m × n).
            held: Indices among the follower's coordinates (0 … n − l − 1) to hold.
            held_velocity: The velocities they are held at (len(held),).

        Returns:
            The follower's tangent velocity (n − l,), or ``None``.
        """
        return None


def _solve_holding(
    follower: Follower,
    inverse: WeightedInverse,
    cache: dict[tuple[int, ...], WeightedInverse],
    v: np.ndarray,
    hat: np.ndarray | None,
    J: np.ndarray,
    held: np.ndarray,
    held_velocity: np.ndarray,
) -> np.ndarray:
    """Eq. 4 with W's held follower columns set to ``inf``: ``J_free q̇_free = v − J_held q̇_held``."""
    n_l = follower.partition.n_leader
    cols = n_l + np.asarray(held, dtype=np.intp)
    key = tuple(int(c) for c in cols)
    frozen = cache.get(key)
    if frozen is None:
        w = inverse.weights.copy()
        w[cols] = np.inf
        frozen = cache[key] = WeightedInverse(w, inverse.damping)
    out = frozen.solve(J, v - J[:, cols] @ held_velocity, hat)
    out[cols] = held_velocity
    return out[follower.partition.follower_slice]


class IntentFilterFollower(Follower):
    """The proposed follower, eq. 6 lines 2–3.

    ``v̇_F = −α (v_F − ẋ)`` (explicit Euler over the last tick), then
    ``q̇_F = J_F# v_F + N_F q̂̇`` with the follower's own W. With ``use_synergy=False``
    the estimate is held at zero (PC-N); with ``use_nullspace=False`` the posture term is
    dropped (PC-S).

    Args:
        weights: The follower's assumption of W over the active joints (n,).
        alpha: α, the estimation rate [1/s], > 0.
        damping: Damping near singular tasks.
        fast: Use the compiled kernel (:mod:`pinfollow.kernels`): ``None`` when it
            applies and numba is installed, ``False`` never, ``True`` or raise.
    """

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        weights: np.ndarray,
        alpha: float,
        *,
        use_synergy: bool = True,
        use_nullspace: bool = True,
        damping: Damping = DEFAULT_DAMPING,
        v_F0: np.ndarray | None = None,
        fast: bool | None = None,
    ):
        super().__init__(model, partition, task, posture, v_F0)
        if not (alpha > 0 and np.isfinite(alpha)):
            raise PinfollowError(f"alpha must be a positive number; got {alpha!r}")
        self.alpha = float(alpha)
        self.use_synergy = use_synergy
        self.use_nullspace = use_nullspace
        self.inverse = WeightedInverse(weights, damping)
        if not use_synergy:
            self.v_F0 = np.zeros(task.dim)
            self.v_F = self.v_F0.copy()
        self._active = partition.active_idx
        self._follower = partition.follower_slice
        self._fast = self._fast_plan(fast)

    def _fast_plan(self, fast: bool | None) -> kernels.TickPlan | None:
        """The compiled tick's arrays (:mod:`pinfollow.kernels`), or ``None`` (plain path)."""
        if fast is False:
            return None
        plan = kernels.make_plan(
            self.inverse, self.task.axis_index, self._active,
            np.arange(self.partition.n_leader, self.partition.n_active),
            self.posture if self.use_nullspace else None,
            alpha=self.alpha, use_synergy=self.use_synergy,
        )  # fmt: skip
        if plan is None and fast:
            raise PinfollowError(
                "the compiled path needs numba, positive finite weights and m <= 3"
            )
        return plan

    def update_estimate(self, xdot: np.ndarray, dt: float) -> None:
        """``v_F ← v_F − dt·α·(v_F − ẋ)``: explicit Euler of eq. 6 line 3 (in place)."""
        if self.use_synergy:
            self.v_F -= (dt * self.alpha) * (self.v_F - xdot)

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102 (documented in Follower)
        plan = self._fast
        if plan is None:
            return self.step_plain(q, xdot, dt)
        if q.shape != self._q_shape or (xdot is not None and xdot.shape != self.v_F.shape):
            self.check_measurement(np.asarray(q), None if xdot is None else np.asarray(xdot), dt)
        J6 = pin.computeFrameJacobian(
            self.model, self.kinematics.data, q, self.task.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        if plan.hat_mode == kernels.HAT_GIVEN:
            plan.set_hat(self.posture.velocity(q)[self._active])
        observed = xdot is not None
        status = kernels.intent_filter_step(
            J6, q, xdot if observed else plan.zeros_m, observed, float(dt), self.v_F,
            plan.fbuf, plan.ibuf, plan.out,
        )  # fmt: skip
        if status == kernels.OK:
            return plan.out.copy()
        if status == kernels.BAD_MEASUREMENT:
            self.check_measurement(q, xdot, dt)
        # exactly singular and undamped: the plain solve (pseudo-inverse); v_F is updated
        qdot_F = self._command(q)
        plan.fbuf[kernels.F_SIGMA] = self.inverse.last_sigma
        plan.fbuf[kernels.F_LAMBDA2] = self.inverse.last_damping
        return qdot_F

    @property
    def last_sigma(self) -> float:
        """σ of the last tick: smallest eigenvalue of ``JW⁻¹Jᵀ`` (task conditioning)."""
        return self._fast.sigma if self._fast is not None else self.inverse.last_sigma

    @property
    def last_damping(self) -> float:
        """λ² of the last tick: the damping added near a singular task (0 away from it)."""
        return self._fast.damping if self._fast is not None else self.inverse.last_damping

    def step_plain(self, q: np.ndarray, xdot: np.ndarray | None, dt: float) -> np.ndarray:
        """:meth:`step` in plain NumPy: the reference the compiled kernel is tested against."""
        self.check_measurement(q, xdot, dt)
        if xdot is not None:
            self.update_estimate(xdot, dt)
        return self._command(q)

    def _command(self, q: np.ndarray) -> np.ndarray:
        """``q̇_F = J_F# v_F + N_F q̂̇`` at ``q`` with the current estimate (eq. 6 line 2)."""
        _, J = self.kinematics.evaluate(q)
        hat = self.posture.velocity(q)[self._active] if self.use_nullspace else None
        return self.inverse.solve(J, self.v_F, hat)[self._follower]

    def command_holding(self, q, J, held, held_velocity):  # noqa: D102 (see Follower)
        hat = self.posture.velocity(q)[self._active] if self.use_nullspace else None
        return _solve_holding(
            self, self.inverse, self._held_cache, self.v_F, hat, J, held, held_velocity
        )


class CentralizedFollower(Follower):
    """The follower of the centralized solution (HC): it knows ``v_L`` (eq. 4).

    ``q̇_F = [J# v_L + N q̂̇]_F`` with ``v_L = −γ (x − x_d)``; :meth:`set_target` tells it
    the target. ``v_F`` reports the ``v_L`` it used.
    """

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
        self._fast = kernels.make_plan(
            self.inverse, task.axis_index, self._active,
            np.arange(partition.n_leader, partition.n_active), posture,
        )  # fmt: skip

    @property
    def last_damping(self) -> float:
        """λ² of the last tick: the damping added near a singular task (0 away from it)."""
        return self._fast.damping if self._fast is not None else self.inverse.last_damping

    def set_target(self, x_d: np.ndarray) -> None:
        """The target the leader is reaching for (m,) [m]."""
        self.target = np.asarray(x_d, dtype=float)

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102
        self.check_measurement(q, xdot, dt)
        if self._fast is not None:
            out = self.kinematics.reach_tick(
                self._fast, self.posture, q, self.target, self.gain, self.v_F
            )
            if out is not None:
                return out
        x, J = self.kinematics.evaluate(q)
        self.v_F = -self.gain * (x - self.target)
        hat = self.posture.velocity(q)[self._active]
        return self.inverse.solve(J, self.v_F, hat)[self._follower]

    def command_holding(self, q, J, held, held_velocity):  # noqa: D102 (see Follower)
        hat = self.posture.velocity(q)[self._active]
        return _solve_holding(
            self, self.inverse, self._held_cache, self.v_F, hat, J, held, held_velocity
        )


class FixedFollower(Follower):
    """FE: the follower joints do not move."""

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102
        self.check_measurement(q, xdot, dt)
        return np.zeros(self.partition.n_follower)

    def linear_map(self) -> np.ndarray:
        """``S`` with ``q̇_F = S q̇_L``: zero (what an aware leader plans with)."""
        return np.zeros((self.partition.n_follower, self.partition.n_leader))


class LinearSynergyFollower(Follower):
    """SS: a linear joint synergy ``q̇_F = S q̇_L`` (the paper: ``q̇_3 = q̇_2``).

    ``q̇_L`` is the measured leader joint velocity (``qdot`` of :meth:`step`); without a
    measurement it is the finite difference of the last two configurations.

    Args:
        synergy: ``S``, shape (n − l) × l.
    """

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

    def reset(self) -> None:  # noqa: D102
        super().reset()
        self._q_prev = None

    def linear_map(self) -> np.ndarray:
        """``S`` with ``q̇_F = S q̇_L`` (what an aware leader plans with)."""
        return self.synergy

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102
        self.check_measurement(q, xdot, dt)
        if qdot is not None:
            qdot_L = np.asarray(qdot, dtype=float)[self.partition.leader_idx]
        elif self._q_prev is not None and dt > 0:
            qdot_L = pin.difference(self.model, self._q_prev, q)[self.partition.leader_idx] / dt
        else:
            qdot_L = np.zeros(self.partition.n_leader)
        self._q_prev = np.array(q, dtype=float)
        return self.synergy @ qdot_L


#: Follower types of the config (``follower.type``) and the paper's condition names.
FOLLOWER_TYPES = {
    "intent-filter": "PC",
    "synergy-only": "PC-S",
    "nullspace-only": "PC-N",
    "fixed": "FE",
    "linear-synergy": "SS",
    "centralized": "HC",
}
