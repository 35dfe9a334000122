"""The safety stage around any follower: measurement checks, joint limits, conditioning.

:class:`Guard` is a :class:`~pinfollow.control.controller.Controller` (``reset()``,
``step(q, xdot, dt, qdot=None)``, ``v_F``, ``summary()``) that holds a follower and puts
its command through the stage; it uses only what
:class:`~pinfollow.followers.base.Follower` declares, so it guards any follower. At every
tick it

1. checks the measurements (:data:`FAULT_Q` … :data:`FAULT_COMMAND` below) and handles a
   faulty tick as documented in ``docs/safety.md``:

   ============================  ========================  ============================
   fault                          intent estimate ``v_F``   command ``q̇_F``
   ============================  ========================  ============================
   ``q`` NaN/inf, follower joint
   out of range                   held                      zero
   ``dt`` ≤ 0, NaN, or > k·dt₀    held                      zero
   ``ẋ`` NaN/inf or implausible   held                      from the held estimate
   ``ẋ`` missing (dropped)        held                      from the held estimate
   command NaN/inf                —                         zero
   ============================  ========================  ============================

   and raises :class:`~pinfollow.errors.MeasurementError` once more than
   ``max_consecutive_faults`` ticks in a row were faulty (then again at every call
   until :meth:`reset`). Wrong sizes are programming errors and raise at once;
2. lets the follower compute its command from the valid measurements (the intent
   filter limits its own Euler step to ``α·dt ≤ 1``, bare or guarded:
   :func:`pinfollow.followers.intent_filter.estimate_step`);
3. limits the command (:class:`~pinfollow.law.limits.JointLimits`): no follower coordinate
   exceeds its velocity limit, and none passes a position limit over the next tick of
   length ``h = max(dt₀, dt)``. With ``saturation="redistribute"`` (the default) the
   coordinates that would exceed are held at their bound and eq. 4 is solved again for
   the others (the held ones get an infinite weight and their fixed motion moves to the
   right-hand side), repeated until none exceeds; what remains is clipped.
   ``"scale"`` shrinks the whole follower command by one factor (keeps its direction),
   ``"clamp"`` clips each coordinate;
4. records per tick: ``sigma_leader`` = σ_min(J_L W_L⁻¹ J_Lᵀ), ``sigma_task`` =
   σ_min(J W⁻¹ Jᵀ) (W: the follower's weights; a zero weight counts as 1 here, only
   the rank matters), ``damping`` (λ² of the follower's inverse), ``fault`` (the bits
   below), ``sat.<joint>`` (1 when that coordinate was held at a limit) and
   ``sat.deficit`` = ‖J_F (q̇_F − q̇_F,unlimited)‖ [m/s], the task velocity the limits
   took away.

The common tick (no fault, no saturation, ``q``/``ẋ`` float64 arrays of the right size,
``dt`` a float) runs in compiled kernels (:func:`pinfollow.fast.kernels.guard_measure`, and
for a follower that offers its compiled tick through the declared hook
:meth:`~pinfollow.followers.base.Follower.fused_tick` the whole guarded tick in
:func:`pinfollow.fast.kernels.guarded_intent_step`); anything else, and every tick without
numba, takes the plain code, :meth:`Guard.step_reference`, which is the reference
``tests/control/test_guard_fast.py`` checks the compiled path against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import mul
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import MeasurementError, PinfollowError
from ..fast import kernels, smallmath
from ..followers.base import Follower
from ..law.inverse import smallest_eigenvalue
from ..law.kinematics import TaskKinematics
from ..law.limits import JointLimits, redistribute
from .controller import Controller

#: Default length of the end of each target's hold judged by the stall detection [s]
#: (:func:`pinfollow.sim.conditioning.conditioning_metrics`).
DEFAULT_STALL_WINDOW = 2.0

#: Fault bits of the ``fault`` column.
FAULT_Q = 1  #: ``q`` not finite, or a follower joint outside its limits by more than the tolerance.
FAULT_XDOT = 2  #: ``ẋ`` not finite or faster than the chain can move.
FAULT_DT = 4  #: ``dt`` not a positive finite number, or much longer than nominal.
FAULT_DROPPED = 8  #: ``ẋ`` missing after the first tick.
FAULT_COMMAND = 16  #: The wrapped follower returned a non-finite command.

FAULT_NAMES = {
    FAULT_Q: "q",
    FAULT_XDOT: "xdot",
    FAULT_DT: "dt",
    FAULT_DROPPED: "dropped xdot",
    FAULT_COMMAND: "command",
}
SATURATION_STRATEGIES = ("redistribute", "scale", "clamp")
#: Default of ``max_consecutive_faults``: the first faulty measurement raises, as a bare
#: follower's own check does; hardware loops that should ride out a dropped sample set it
#: to a few ticks.
DEFAULT_MAX_FAULTS = 0

_F64 = np.dtype(np.float64)


@dataclass(frozen=True)
class GuardSettings:
    """How the guard judges measurements and handles saturation.

    Attributes:
        nominal_dt: dt₀, the loop's nominal tick [s], > 0.
        max_dt_factor: A ``dt`` above ``max_dt_factor · dt₀`` is a fault (a stalled loop).
        max_consecutive_faults: Faulty ticks in a row that are handled; one more raises
            :class:`MeasurementError` (0, the default: the first fault raises, as the
            bare followers' own check does).
        range_tolerance: How far a follower joint's ``q`` may lie outside its position
            limits before it is a fault [rad or m]; ``inf`` (the default): never, the
            limits then only keep the command from pushing further out. 0.1 rad suits
            an encoder on a prosthetic joint.
        max_task_speed: ‖ẋ‖ above this is a fault [m/s]; ``None``: ``task_speed_factor ·
            Σᵢ ‖Jᵢ(q)‖ v̄ᵢ`` over the active joints (what the chain can produce at its
            velocity limits), no check when a limit is infinite.
        task_speed_factor: Slack on the derived bound (noise, leaders faster than the
            model's limits).
        singular_threshold: σ below which the leader or the task counts as near-singular
            (reported, and used by the stall detection of :mod:`pinfollow.sim.conditioning`).
        saturation: ``"redistribute"``, ``"scale"`` or ``"clamp"`` (module docstring).
        stall_window: Length of the end of each target's hold judged by the stall
            detection [s] (:func:`pinfollow.sim.conditioning.conditioning_metrics`).
    """

    nominal_dt: float
    max_dt_factor: float = 5.0
    max_consecutive_faults: int = DEFAULT_MAX_FAULTS
    range_tolerance: float = math.inf
    max_task_speed: float | None = None
    task_speed_factor: float = 2.0
    singular_threshold: float = 1e-3
    saturation: str = "redistribute"
    stall_window: float = DEFAULT_STALL_WINDOW

    def __post_init__(self) -> None:
        if not (self.nominal_dt > 0 and math.isfinite(self.nominal_dt)):
            raise PinfollowError(f"guard: nominal_dt must be > 0 s, got {self.nominal_dt!r}")
        if not self.max_dt_factor >= 1:
            raise PinfollowError(f"guard: max_dt_factor must be >= 1, got {self.max_dt_factor!r}")
        if isinstance(self.max_consecutive_faults, bool) or not (
            isinstance(self.max_consecutive_faults, int) and self.max_consecutive_faults >= 0
        ):
            raise PinfollowError(
                "guard: max_consecutive_faults must be an integer >= 0, "
                f"got {self.max_consecutive_faults!r}"
            )
        if not self.range_tolerance >= 0:
            raise PinfollowError(
                f"guard: range_tolerance must be >= 0, got {self.range_tolerance!r}"
            )
        if self.max_task_speed is not None and not self.max_task_speed > 0:
            raise PinfollowError(
                f"guard: max_task_speed must be > 0 m/s, got {self.max_task_speed!r}"
            )
        if not self.task_speed_factor >= 1:
            raise PinfollowError(
                f"guard: task_speed_factor must be >= 1, got {self.task_speed_factor!r}"
            )
        if not (self.singular_threshold >= 0 and math.isfinite(self.singular_threshold)):
            raise PinfollowError(
                f"guard: singular_threshold must be >= 0, got {self.singular_threshold!r}"
            )
        if not self.stall_window > 0:
            raise PinfollowError(f"guard: stall_window must be > 0 s, got {self.stall_window!r}")
        if self.saturation not in SATURATION_STRATEGIES:
            raise PinfollowError(
                f"guard: saturation must be one of {', '.join(SATURATION_STRATEGIES)}, "
                f"got {self.saturation!r}"
            )


@dataclass(frozen=True)
class GuardPlan:
    """Packed arrays of the guard's compiled tick (:func:`pinfollow.fast.kernels.guard_layout`).

    Attributes:
        gf: Floats: header (k·dt₀, dt₀, speed bound, speed factor, ε), W⁻¹, v̄ of the
            active joints, range and position bounds, v̄ of the follower, scratch.
        gi: Ints: header (m, n, l, n − l, speed mode, limited, field starts), rows, cols,
            q indices.
        floats: Layout of ``gf``.
        ints: Layout of ``gi``.
    """

    gf: np.ndarray
    gi: np.ndarray
    floats: kernels.Layout
    ints: kernels.Layout


def _inverse_weights(weights: np.ndarray) -> np.ndarray:
    """W⁻¹ for the conditioning figures: 1/w, 0 for w = inf, and 1 for w = 0 (rank only)."""
    w = np.asarray(weights, dtype=float)
    out = np.ones_like(w)
    finite_pos = np.isfinite(w) & (w > 0)
    out[finite_pos] = 1.0 / w[finite_pos]
    out[np.isinf(w)] = 0.0
    return out


class Guard(Controller):
    """Any follower behind measurement checks, joint limits and conditioning records.

    The safety stage of the module docstring, applied to the command of ``follower`` (by
    composition: the guard holds the follower and calls what its contract declares).

    Args:
        follower: The follower to protect. Its compiled fused tick (the declared hook
            ``fused_tick``) is read once, here.
        settings: Fault and saturation settings.
        limits: Limits of the follower's coordinates (in the follower's order), or
            ``None`` to leave the command unlimited.
        observed: Limits of the active joints (leader then follower), for the derived
            bound on ‖ẋ‖, or ``None`` for no derived bound. (The range check of ``q``
            uses ``limits``: the follower's own joints; the leader is only observed.)
        fast: Use the compiled tick (:mod:`pinfollow.fast.kernels`): ``None`` when the
            compiled path is on (:func:`pinfollow.fast.kernels.enabled`) and the task has at
            most 3 dimensions, ``False`` never (every tick takes :meth:`step_reference`),
            ``True`` whenever numba is installed, or raise.

    Attributes:
        follower: The follower it guards.
        kinematics: The guard's own view of the chain (task position and ``J``).
        diagnostic_names: Names of the per-tick record (:attr:`last_record`).
        counts: Ticks so far with each fault, with saturation, near-singular leader/task.
        last_fault: What the last faulty tick got wrong (``""`` before any).
        compiled: The compiled tick's arrays, or ``None`` (the plain path only).
    """

    def __init__(
        self,
        follower: Follower,
        settings: GuardSettings,
        limits: JointLimits | None = None,
        observed: JointLimits | None = None,
        *,
        fast: bool | None = None,
    ):
        if isinstance(follower, Controller):
            raise PinfollowError("this follower is already guarded (it is a controller)")
        super().__init__(follower)
        part = follower.partition
        if limits is not None and limits.size != part.n_follower:
            raise PinfollowError(
                f"guard: limits for {limits.size} coordinates, the follower has {part.n_follower}"
            )
        if observed is not None and observed.size != part.n_active:
            raise PinfollowError(
                f"guard: observed limits for {observed.size} coordinates, "
                f"{part.n_active} joints are active"
            )
        self._settings = settings
        self._limits = limits
        self._observed = observed
        self.kinematics = TaskKinematics(follower.model, part, follower.task)
        self._nq, self._m = follower.model.nq, follower.task.dim
        self._n_l, self._n_f = part.n_leader, part.n_follower
        self._inv_w = _inverse_weights(follower.weights)
        self._inv_w_L = self._inv_w[: self._n_l]
        self._speeds = None
        if observed is not None and np.isfinite(observed.velocity).all():
            self._speeds = observed.velocity
        names = list(limits.names) if limits is not None else self._follower_names()
        self.sat_names = [f"sat.{n}" for n in names]
        self.diagnostic_names = (
            "sigma_leader",
            "sigma_task",
            "damping",
            "fault",
            *self.sat_names,
            "sat.deficit",
        )
        self._record = np.full(len(self.diagnostic_names), np.nan)
        self._zero = np.zeros(self._n_f)
        self.compiled = self._compiled_plan(fast)
        # without the compiled tick, the common tick on Python floats (tasks of m <= 3)
        self._plain_args = (
            self._plain_tick_args() if self.compiled is None and fast is None else None
        )
        # what the compiled tick reads, in one tuple: each Python call and attribute lookup
        # is a sizeable part of a tick here. The last entry: the follower's own compiled
        # tick (its declared hook), run inside the guard's kernel.
        self._tick_args = None
        if self.compiled is not None:
            self._tick_args = (
                self.compiled, follower.model, self.kinematics.data, follower.task.frame_id,
                (self._nq,), (self._m,), self._record, follower.fused_tick(),
            )  # fmt: skip
        self.reset()

    @property
    def settings(self) -> GuardSettings:
        """Fault and saturation settings."""
        return self._settings

    @property
    def limits(self) -> JointLimits | None:
        """Limits of the follower's coordinates, or ``None``."""
        return self._limits

    @property
    def observed(self) -> JointLimits | None:
        """Limits of the active joints (the bound on ‖ẋ‖), or ``None``."""
        return self._observed

    @property
    def last_record(self) -> np.ndarray:
        """The record of the last tick, in :attr:`diagnostic_names` order."""
        return self._record

    def _compiled_plan(self, fast: bool | None) -> GuardPlan | None:
        """The compiled tick's arrays, or ``None`` (every tick takes the plain path)."""
        if fast is False:
            return None
        if self._m > 3 or not (kernels.load() if fast else kernels.enabled()):
            if fast:
                raise PinfollowError("the guard's compiled path needs numba and m <= 3")
            return None
        s, lim, n_f = self.settings, self.limits, self._n_f
        if lim is not None:
            take, lower_in, upper_in = lim.bound_arrays()
            # the same expressions as JointLimits.violations, so that the checks agree
            lo_tol, hi_tol = lim.lower - s.range_tolerance, lim.upper + s.range_tolerance
            vel = lim.velocity
        else:
            take = np.zeros(n_f, dtype=np.intp)
            lower_in = lo_tol = np.full(n_f, -np.inf)
            upper_in = hi_tol = vel = np.full(n_f, np.inf)
        n = self._inv_w.size
        speeds = np.zeros(n)
        if s.max_task_speed is not None:
            mode, speed = kernels.SPEED_GIVEN, s.max_task_speed
        elif self._speeds is None:
            mode, speed = kernels.SPEED_NONE, math.inf
        else:
            mode, speed, speeds = kernels.SPEED_DERIVED, math.inf, self._speeds
        floats, ints = kernels.guard_layout(self._m, n, n_f)
        part = self.follower.partition
        gf, gi = kernels.pack_guard(
            floats,
            ints,
            {
                "limit_dt": s.max_dt_factor * s.nominal_dt,
                "nominal_dt": s.nominal_dt,
                "speed": speed,
                "factor": s.task_speed_factor,
                "singular": s.singular_threshold,
                "inv_w": self._inv_w,
                "speeds": speeds,
                "lo_tol": lo_tol,
                "hi_tol": hi_tol,
                "lower_in": lower_in,
                "upper_in": upper_in,
                "vel": vel,
            },
            {
                "m": self._m,
                "n": n,
                "nl": self._n_l,
                "nf": n_f,
                "speed_mode": mode,
                "limited": int(lim is not None),
                "rows": self.follower.task.axis_index,
                "cols": part.active_idx,
                "take": take,
            },
        )
        return GuardPlan(gf, gi, floats, ints)

    def _follower_names(self) -> list[str]:
        model, out = self.follower.model, []
        for name in self.follower.partition.follower_names:
            nv = model.joints[model.getJointId(name)].nv
            out += [name] if nv == 1 else [f"{name}.{i}" for i in range(nv)]
        return out

    # -- real-time interface ------------------------------------------------------------

    def reset(self) -> None:
        """Reset the follower, the fault counter and the latch."""
        self.follower.reset()
        self._ticks = 0
        self._consecutive = 0
        self._latched: str | None = None
        self.last_fault = ""
        self.counts = {name: 0 for name in (*FAULT_NAMES.values(), "saturated")}
        self.counts.update(near_singular_leader=0, near_singular_task=0)

    def _vector(self, value: Any, name: str, size: int) -> np.ndarray:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise MeasurementError(
                f"{name} must be {size} numbers; got {type(value).__name__} {value!r}"
            ) from None
        if arr.shape != (size,):
            raise MeasurementError(f"{name} must be {size} numbers; got shape {arr.shape}")
        return arr

    def _plain_tick_args(self) -> tuple | None:
        """What :meth:`_tick_plain` reads, as Python floats, or ``None`` for m > 3."""
        if self._m > 3:
            return None
        s, lim = self.settings, self.limits
        bounds = None
        if lim is not None:
            take, lower_in, upper_in = lim.bound_arrays()
            # the same expressions as JointLimits.violations and velocity_bounds
            lo_tol, hi_tol = lim.lower - s.range_tolerance, lim.upper + s.range_tolerance
            bounds = tuple(
                zip(
                    take.tolist(), lo_tol.tolist(), hi_tol.tolist(), lower_in.tolist(),
                    upper_in.tolist(), lim.velocity.tolist(), strict=True,
                )
            )  # fmt: skip
        return (
            (self._nq,), (self._m,), s.max_dt_factor * s.nominal_dt, s.nominal_dt, bounds,
            self._inv_w.tolist(), self._n_l,
            None if self._speeds is None else self._speeds.tolist(),
            s.max_task_speed, s.task_speed_factor, s.singular_threshold,
            self.follower.float_tick(),
        )  # fmt: skip

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102 (see Controller and the module docstring)
        args = self._tick_args
        if (
            args is not None
            and self._latched is None
            and type(q) is np.ndarray
            and type(xdot) is np.ndarray
            and isinstance(dt, float)
        ):
            # the common tick, kept in this one function and reading one tuple
            plan, model, data, frame_id, q_shape, x_shape, rec, fused = args
            if not (
                q.dtype is _F64
                and xdot.dtype is _F64
                and q.shape == q_shape
                and xdot.shape == x_shape
            ):
                return self.step_reference(q, xdot, dt, qdot)
            J6 = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
            if fused is not None:
                code = kernels.guarded_intent_step(
                    J6, q, xdot, dt, plan.gf, plan.gi, rec, self.follower.v_F,
                    fused.fbuf, fused.ibuf, fused.out,
                )  # fmt: skip
                if code == kernels.GUARD_OK:
                    self._ticks += 1
                    self._consecutive = 0
                    return fused.out.copy()
                u = self._after_fused(fused, code, q, xdot, dt, qdot)
            else:
                u = self._step_separate(plan, J6, q, xdot, dt, qdot)
            if u is not None:
                return u
            return self.step_reference(q, xdot, dt, qdot)
        plain = self._plain_args  # no compiled tick: the common tick on floats
        if (
            plain is not None
            and self._latched is None
            and type(q) is np.ndarray
            and type(xdot) is np.ndarray
            and isinstance(dt, float)
        ):
            u = self._tick_plain(plain, q, xdot, float(dt), qdot)
            if u is not None:
                return u
        return self.step_reference(q, xdot, dt, qdot)

    def _tick_plain(
        self,
        plain: tuple,
        q: np.ndarray,
        xdot: np.ndarray,
        dt: float,
        qdot: np.ndarray | None,
    ) -> np.ndarray | None:
        """The common tick on Python floats: what :meth:`step_reference` does for a tick without a fault.

        The plain twin of the compiled tick (:func:`pinfollow.fast.kernels.guard_measure` and
        :func:`~pinfollow.fast.kernels.guard_command`), for tasks of m ≤ 3 rows: the same
        checks, records and bounds, with the small sums and the eigenvalues on floats
        (:mod:`pinfollow.fast.smallmath`) instead of a dozen NumPy calls of arrays of a few
        numbers. A saturated or non-finite command is finished by the reference's own code.

        Returns:
            The command, or ``None`` when anything is off (a fault, an input of another
            type or size): nothing was changed, and :meth:`step_reference` handles the tick.
        """
        (
            q_shape,
            x_shape,
            limit_dt,
            nominal_dt,
            bounds,
            inv_w,
            n_l,
            speeds,
            max_speed,
            factor,
            eps,
            float_tick,
        ) = plain
        if (
            q.dtype is not _F64
            or xdot.dtype is not _F64
            or q.shape != q_shape
            or xdot.shape != x_shape
        ):
            return None
        if not 0.0 < dt <= limit_dt:  # NaN too
            return None
        qs, xs = q.tolist(), xdot.tolist()
        # a sum is finite only if every term is (a huge finite one may overflow: the
        # reference then decides)
        if not (math.isfinite(sum(qs)) and math.isfinite(sum(xs))):
            return None
        if bounds is not None:
            for i, lo_tol, hi_tol, _, _, _ in bounds:
                if qs[i] < lo_tol or qs[i] > hi_tol:
                    return None
        J = self.kinematics.jacobian(q)
        rows = J.tolist()
        A_L, A = smallmath.grams(rows, inv_w, n_l)
        sigma_L, sigma = smallmath.smallest_eigenvalue(A_L), smallmath.smallest_eigenvalue(A)
        if max_speed is not None:
            bound = max_speed
        elif speeds is None:
            bound = math.inf
        else:  # Σⱼ ‖Jⱼ‖ v̄ⱼ (columns of J), as _task_speed_bound
            reach = sum(map(mul, map(math.hypot, *rows), speeds))
            # a chain at rest in a singular pose can still be measured moving a little
            bound = factor * reach + 1e-3
        if math.hypot(*xs) > bound:
            return None
        # a tick without a fault: recorded and counted as the reference does
        rec = self._record
        rec[:] = 0.0
        rec[0], rec[1] = sigma_L, sigma
        counts = self.counts
        counts["near_singular_leader"] += int(sigma_L < eps)
        counts["near_singular_task"] += int(sigma < eps)
        self._ticks += 1
        self._consecutive = 0
        # the follower's own tick on the same floats (its declared hook), else its step
        u = None if float_tick is None else float_tick(q, xs, dt, rows, A, sigma)
        if u is None:
            u = self._inner_step(q, xdot, dt, qdot, rec)
        else:
            rec[2] = self.follower.last_damping
        us = u.tolist()
        if not math.isfinite(sum(us)):
            return self._finish(q, J, u, dt, 0, rec)
        if bounds is not None:
            h = nominal_dt if nominal_dt > dt else dt
            for (i, _, _, lower_in, upper_in, vel), uk in zip(bounds, us, strict=True):
                qk = qs[i]
                if not (
                    min(max((lower_in - qk) / h, -vel), 0.0)
                    <= uk
                    <= min(max((upper_in - qk) / h, 0.0), vel)
                ):
                    return self._finish(q, J, u, dt, 0, rec)  # saturation: the reference limits it
        return u

    def _after_fused(
        self,
        fused: kernels.TickPlan,
        code: int,
        q: np.ndarray,
        xdot: np.ndarray,
        dt: float,
        qdot: np.ndarray | None,
    ) -> np.ndarray | None:
        """The rest of a tick :func:`~pinfollow.fast.kernels.guarded_intent_step` did not finish.

        Returns:
            ``None`` for a faulty tick (nothing changed: :meth:`step_reference` handles
            it), else the command, with a saturated or non-finite one handled by
            :meth:`_finish` as in :meth:`step_reference`.
        """
        rec = self._record
        status = code & kernels.GUARD_STATUS
        if status == kernels.GUARD_SLOW:
            return None
        self._good_tick(code)
        if status == kernels.GUARD_OK:
            return fused.out.copy()
        if status == kernels.GUARD_INNER:  # v_F restored: the follower's own step redoes it
            u = self._inner_step(q, xdot, dt, qdot, rec)
        else:
            u = fused.out.copy()
        return self._finish(q, None, u, dt, 0, rec)

    def _step_separate(
        self,
        plan: GuardPlan,
        J6: np.ndarray,
        q: np.ndarray,
        xdot: np.ndarray,
        dt: float,
        qdot: np.ndarray | None,
    ) -> np.ndarray | None:
        """The guard's kernel around the follower's own step (no fused tick).

        Returns:
            ``None`` for a faulty tick (nothing changed), else the command.
        """
        rec = self._record
        code = kernels.guard_measure(J6, q, xdot, dt, plan.gf, plan.gi, rec)
        if code & kernels.GUARD_STATUS:
            return None
        self._good_tick(code)
        u = self._inner_step(q, xdot, dt, qdot, rec)
        if kernels.guard_command(u, plan.gf, plan.gi) == kernels.GUARD_OK:
            return u
        return self._finish(q, None, u, dt, 0, rec)

    def _good_tick(self, code: int) -> None:
        """Count a tick without a fault and its near-singular flags (``code``'s bits)."""
        if code & kernels.GUARD_NEAR_LEADER:
            self.counts["near_singular_leader"] += 1
        if code & kernels.GUARD_NEAR_TASK:
            self.counts["near_singular_task"] += 1
        self._ticks += 1
        self._consecutive = 0

    def step_reference(
        self, q: Any, xdot: Any, dt: Any, qdot: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`step` in plain Python and NumPy: the reference of the compiled path.

        Handles every tick: faults, saturation, inputs of any type.
        """
        if self._latched is not None:
            raise MeasurementError(self._latched)
        q = self._vector(q, "q", self._nq)
        if xdot is not None:
            xdot = self._vector(xdot, "xdot", self._m)
        faults, why = 0, []
        rec = self._record
        rec[:] = 0.0
        rec[0:3] = np.nan

        dt_ok = isinstance(dt, (int, float, np.floating, np.integer)) and not isinstance(dt, bool)
        dt_ok = dt_ok and math.isfinite(dt) and dt > 0
        limit_dt = self.settings.max_dt_factor * self.settings.nominal_dt
        if not dt_ok or dt > limit_dt:
            faults |= FAULT_DT
            why.append(
                f"dt = {dt!r} s (expected 0 < dt <= {limit_dt:g} s, "
                f"{self.settings.max_dt_factor:g} x the nominal {self.settings.nominal_dt:g} s)"
            )
            dt_ok = False

        q_ok = bool(np.isfinite(q).all())
        if not q_ok:
            faults |= FAULT_Q
            why.append(f"q is not finite: {q.tolist()}")
        elif self.limits is not None:
            out = self.limits.violations(q, self.settings.range_tolerance)
            if out:
                q_ok = False
                faults |= FAULT_Q
                why.append(
                    f"q out of range for {', '.join(out)} (position limits "
                    f"+- {self.settings.range_tolerance:g})"
                )

        xdot_ok = xdot is not None
        if xdot is None and self._ticks > 0:
            faults |= FAULT_DROPPED
            why.append("xdot missing (dropped sample)")
        elif xdot is not None and not np.isfinite(xdot).all():
            faults |= FAULT_XDOT
            xdot_ok = False
            why.append(f"xdot is not finite: {xdot.tolist()}")

        J = None
        if q_ok:
            J = self.kinematics.jacobian(q)
            self._conditioning(J, rec)
            if xdot_ok and xdot is not None:
                bound = self._task_speed_bound(J)
                speed = math.sqrt(float(xdot.dot(xdot)))
                if speed > bound:
                    faults |= FAULT_XDOT
                    xdot_ok = False
                    why.append(f"xdot too fast: |xdot| = {speed:.4g} m/s > {bound:.4g} m/s")

        self._ticks += 1
        if faults:
            self._fault(faults, why)
        else:
            self._consecutive = 0
        rec[3] = faults

        if not (q_ok and dt_ok) or J is None:
            return self._zero.copy()
        u = self._inner_step(q, xdot if xdot_ok else None, float(dt), qdot, rec)
        return self._finish(q, J, u, dt, faults, rec)

    # -- parts --------------------------------------------------------------------------

    def _inner_step(
        self,
        q: np.ndarray,
        xdot: np.ndarray | None,
        dt: float,
        qdot: np.ndarray | None,
        rec: np.ndarray,
    ) -> np.ndarray:
        """The follower's command (of its size, else an error); records λ²."""
        if self._uses_qdot:
            u = self.follower.step(q, xdot, dt, qdot)
        else:
            u = self.follower.step(q, xdot, dt)
        if not (type(u) is np.ndarray and u.dtype is _F64 and u.shape == self._u_shape):
            u = self.command_of(u)
        rec[2] = float(self.follower.last_damping)
        return u

    def _finish(
        self,
        q: np.ndarray,
        J: np.ndarray | None,
        u: np.ndarray,
        dt: float,
        faults: int,
        rec: np.ndarray,
    ) -> np.ndarray:
        """Reject a non-finite command, then limit it (``J`` evaluated here if ``None``)."""
        if not np.isfinite(u).all():
            rec[3] = faults | FAULT_COMMAND
            self._fault(FAULT_COMMAND, [f"the follower's command is not finite: {u.tolist()}"])
            return self._zero.copy()
        limits = self.limits
        if limits is None:
            return u
        if J is None:
            J = self.kinematics.jacobian(q)
        return self._limit(limits, q, J, u, max(self.settings.nominal_dt, float(dt)), rec)

    def _fault(self, faults: int, why: list[str]) -> None:
        self._consecutive += 1
        for bit, name in FAULT_NAMES.items():
            if faults & bit:
                self.counts[name] += 1
        self.last_fault = "; ".join(why)
        limit = self.settings.max_consecutive_faults
        if self._consecutive > limit:
            self._latched = (
                f"measurement fault at tick {self._ticks - 1}: {self.last_fault} "
                f"({self._consecutive} faulty tick(s) in a row, at most {limit} tolerated); "
                "the follower stopped; reset() to start again"
            )
            raise MeasurementError(self._latched)

    def _conditioning(self, J: np.ndarray, rec: np.ndarray) -> None:
        JL = J[:, : self._n_l]
        sigma_L = smallest_eigenvalue((JL * self._inv_w_L).dot(JL.T))
        sigma = smallest_eigenvalue((J * self._inv_w).dot(J.T))
        rec[0], rec[1] = sigma_L, sigma
        eps = self.settings.singular_threshold
        self.counts["near_singular_leader"] += int(sigma_L < eps)
        self.counts["near_singular_task"] += int(sigma < eps)

    def _task_speed_bound(self, J: np.ndarray) -> float:
        if self.settings.max_task_speed is not None:
            return self.settings.max_task_speed
        if self._speeds is None:
            return math.inf
        reach = float(np.sqrt((J * J).sum(axis=0)).dot(self._speeds))
        # a chain at rest in a singular pose can still be measured moving a little
        return self.settings.task_speed_factor * reach + 1e-3

    def _limit(
        self,
        limits: JointLimits,
        q: np.ndarray,
        J: np.ndarray,
        u: np.ndarray,
        horizon: float,
        rec: np.ndarray,
    ) -> np.ndarray:
        lo, hi = limits.velocity_bounds(q, horizon)
        over = (u < lo) | (u > hi)
        if not over.any():
            return u
        desired = u
        strategy = self.settings.saturation
        if strategy == "scale":
            ratio = np.ones_like(u)
            np.divide(hi, u, out=ratio, where=u > hi)
            np.divide(lo, u, out=ratio, where=u < lo)
            s = float(np.clip(ratio.min(), 0.0, 1.0))
            out = np.clip(s * u, lo, hi)
            held = over
        elif strategy == "clamp":
            out = np.clip(u, lo, hi)
            held = over
        else:  # redistribute: eq. 4 again with the coordinates at a bound held there
            cur, held = redistribute(
                u, lo, hi, lambda idx, values: self.follower.command_holding(q, J, idx, values)
            )
            out = np.clip(cur, lo, hi)
            held = held | (out != cur)
        self.counts["saturated"] += 1
        n0 = 4
        rec[n0 : n0 + self._n_f] = held
        JF = J[:, self._n_l :]
        rec[n0 + self._n_f] = float(np.linalg.norm(JF @ (out - desired)))
        return out

    def summary(self) -> dict[str, int]:
        """Ticks with each fault, with saturation, and near-singular leader or task so far."""
        return {"ticks": self._ticks, **self.counts}

    def run_info(self) -> dict[str, object]:
        """The singular threshold and stall window of the run's metrics, and :meth:`summary`."""
        return {
            "singular_threshold": self.settings.singular_threshold,
            "stall_window": self.settings.stall_window,
            "guard": self.summary(),
        }
