"""The safety stage around any follower: measurement checks, joint limits, conditioning.

:class:`Guard` is a :class:`~pinfollow.control.controller.Controller` (``reset()``,
``step(q, xdot, dt, qdot=None)``, ``v_F``, ``summary()``) that holds a follower and puts
its command through the stage; it uses only what
:class:`~pinfollow.followers.base.Follower` declares, so it guards any follower. At every
tick it

1. checks the measurements (:data:`~pinfollow.control.settings.FAULT_Q` …
   :data:`~pinfollow.control.settings.FAULT_COMMAND`) and handles a faulty tick as
   documented in ``docs/safety.md``:

   ============================  ========================  ============================
   fault                          intent estimate ``v_F``   command ``q̇_F``
   ============================  ========================  ============================
   ``q`` NaN/inf, follower joint
   out of range                   held                      zero
   ``dt`` ≤ 0, NaN, or > k·dt₀    held                      zero
   ``ẋ`` NaN/inf or implausible   held                      from the held estimate
   ``ẋ`` missing (dropped)        held                      from the held estimate
   command NaN/inf, or refused    held                      zero
   ============================  ========================  ============================

   and raises :class:`~pinfollow.errors.MeasurementError` once more than
   ``max_consecutive_faults`` ticks in a row were faulty (then again at every call
   until :meth:`Guard.reset`). Wrong sizes and values that are not real numbers
   (booleans, strings, masked arrays) are programming errors and raise at once;
2. lets the follower compute its command from the valid measurements (the intent
   filter limits its own Euler step to ``α·dt ≤ 1``, bare or guarded:
   :func:`pinfollow.followers.plan.estimate_step`); a follower that refuses the tick
   (:class:`~pinfollow.errors.MeasurementError`, e.g. a command beyond the float range)
   is a command fault;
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
   the rank matters), ``damping`` (λ² of the follower's inverse), ``fault`` (the bits),
   ``sat.<joint>`` (1 when that coordinate was held at a limit) and ``sat.deficit`` =
   ‖J_F (q̇_F − q̇_F,unlimited)‖ [m/s], the task velocity the limits took away.

**One tick path, chosen once.** The backend of the common tick (no fault, no saturation,
``q``/``ẋ`` float64 arrays of the right size, ``dt`` a float) is chosen when the guard is
built (:attr:`Guard.backend`, :mod:`pinfollow.control.backends`): ``compiled`` (numba
kernels; with the follower's plan, :meth:`~pinfollow.followers.base.Follower.intent_plan`,
the whole guarded tick in one kernel), ``floats`` (Python floats) or ``reference``
(NumPy, :meth:`Guard.step_reference`). Every tick the first two do not finish goes to the
reference, which ``tests/control/test_guard_fast.py`` holds them to.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from operator import mul
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import MeasurementError, PinfollowError
from ..fast import kernels, smallmath
from ..followers.base import Follower, real_vector
from ..law.inverse import smallest_eigenvalue
from ..law.kinematics import TaskKinematics
from ..law.limits import JointLimits, redistribute
from .backends import (
    CompiledTick,
    FusedTick,
    choose_backend,
    compiled_tick,
    floats_tick,
)
from .controller import Controller
from .settings import (
    BACKENDS,
    DEFAULT_MAX_FAULTS,
    DEFAULT_STALL_WINDOW,
    FAULT_COMMAND,
    FAULT_DROPPED,
    FAULT_DT,
    FAULT_NAMES,
    FAULT_Q,
    FAULT_XDOT,
    SATURATION_STRATEGIES,
    GuardSettings,
    conditioning_weights,
)

__all__ = [
    "BACKENDS",
    "DEFAULT_MAX_FAULTS",
    "DEFAULT_STALL_WINDOW",
    "FAULT_COMMAND",
    "FAULT_DROPPED",
    "FAULT_DT",
    "FAULT_NAMES",
    "FAULT_Q",
    "FAULT_XDOT",
    "SATURATION_STRATEGIES",
    "Guard",
    "GuardSettings",
]

_F64 = np.dtype(np.float64)
_ND = np.ndarray
# looked up once: each lookup is a sizeable part of a compiled tick
_frame_jacobian = pin.computeFrameJacobian
_LWA = pin.LOCAL_WORLD_ALIGNED
_GUARD_OK, _GUARD_SLOW, _GUARD_INNER = kernels.GUARD_OK, kernels.GUARD_SLOW, kernels.GUARD_INNER
_GUARD_STATUS = kernels.GUARD_STATUS


class Guard(Controller):
    """Any follower behind measurement checks, joint limits and conditioning records.

    The safety stage of the module docstring, applied to the command of ``follower`` (by
    composition: the guard holds the follower and calls what its contract declares).

    Args:
        follower: The follower to protect. Its plan (the one plan hook,
            :meth:`~pinfollow.followers.base.Follower.intent_plan`) is read once, here.
        settings: Fault and saturation settings.
        limits: Limits of the follower's coordinates (in the follower's order), or
            ``None`` to leave the command unlimited.
        observed: Limits of the active joints (leader then follower), for the derived
            bound on ‖ẋ‖, or ``None`` for no derived bound. (The range check of ``q``
            uses ``limits``: the follower's own joints; the leader is only observed.)
        backend: The common tick's backend, one of
            :data:`~pinfollow.control.settings.BACKENDS` (``"compiled"``, ``"floats"``,
            ``"reference"``), or ``None`` to choose
            (:func:`~pinfollow.control.backends.choose_backend`: compiled when the
            compiled path is on and m ≤ 3, else floats for m ≤ 3, else reference).

    Attributes:
        follower: The follower it guards.
        backend: The backend its common tick runs on (chosen once, here).
        kinematics: The guard's own view of the chain (task position and ``J``).
        diagnostic_names: Names of the per-tick record (:attr:`last_record`).
        counts: Ticks so far with each fault, with saturation, near-singular leader/task.
        last_fault: What the last faulty tick got wrong (``""`` before any).
        compiled: The compiled tick's arrays (``compiled`` backend), else ``None``.
    """

    def __init__(
        self,
        follower: Follower,
        settings: GuardSettings,
        limits: JointLimits | None = None,
        observed: JointLimits | None = None,
        *,
        backend: str | None = None,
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
        self._inv_w = conditioning_weights(follower.weights)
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
        self._refusal = ""
        self.backend = choose_backend(backend, self._m)
        self.compiled: CompiledTick | None = None
        plan = follower.intent_plan()
        tick: Callable[..., np.ndarray]
        if self.backend == "compiled":
            self.compiled = compiled_tick(
                settings, limits, self._inv_w, self._speeds, follower.model,
                self.kinematics.data, follower.task.frame_id, follower.task.axis_index,
                part.active_idx, self._n_l, self._n_f, self._record, plan,
            )  # fmt: skip
            tick = self._tick_fused if isinstance(self.compiled, FusedTick) else self._tick_compiled
        elif self.backend == "floats":
            self._floats = floats_tick(
                settings, limits, self._inv_w, self._speeds, self._nq, self._m, self._n_l, plan
            )
            tick = self._tick_floats
        else:
            tick = self.step_reference
        self._tick = tick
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

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102 (see Controller and the module docstring)
        return self._tick(q, xdot, dt, qdot)

    # -- the common tick, one function per backend ----------------------------------------

    def _tick_fused(self, q: Any, xdot: Any, dt: Any, qdot: np.ndarray | None = None) -> np.ndarray:
        """``compiled`` with the follower's plan: the guarded tick in one kernel."""
        t: FusedTick = self.compiled  # type: ignore[assignment]
        if (
            self._latched is None
            and type(q) is _ND
            and type(xdot) is _ND
            and isinstance(dt, float)
            and q.dtype is _F64
            and xdot.dtype is _F64
            and q.shape == t.q_shape
            and xdot.shape == t.x_shape
        ):
            J6 = _frame_jacobian(t.model, t.data, q, t.frame_id, _LWA)
            code = kernels.guarded_intent_step(
                J6, q, xdot, dt, t.gf, t.gi, t.rec, self.follower.v_F, t.fbuf, t.ibuf, t.out
            )
            if code == _GUARD_OK:
                self._ticks += 1
                self._consecutive = 0
                return t.out.copy()
            status = code & _GUARD_STATUS
            if status != _GUARD_SLOW:  # no fault: the rest of the tick
                self._good_tick(code)
                if status == _GUARD_OK:
                    return t.out.copy()
                # the follower's kernel declined (v_F unchanged): its own step redoes it
                u = (
                    self._inner_step(q, xdot, dt, qdot, t.rec)
                    if status == _GUARD_INNER
                    else t.out.copy()
                )
                return self._finish(q, None, u, dt, 0, t.rec)
        return self.step_reference(q, xdot, dt, qdot)

    def _tick_compiled(
        self, q: Any, xdot: Any, dt: Any, qdot: np.ndarray | None = None
    ) -> np.ndarray:
        """``compiled`` without a plan: the guard's kernels around the follower's own step."""
        t: CompiledTick = self.compiled  # type: ignore[assignment]
        if (
            self._latched is None
            and type(q) is _ND
            and type(xdot) is _ND
            and isinstance(dt, float)
            and q.dtype is _F64
            and xdot.dtype is _F64
            and q.shape == t.q_shape
            and xdot.shape == t.x_shape
        ):
            J6 = _frame_jacobian(t.model, t.data, q, t.frame_id, _LWA)
            rec = t.rec
            code = kernels.guard_measure(J6, q, xdot, dt, t.gf, t.gi, rec)
            if not code & _GUARD_STATUS:  # no fault
                self._good_tick(code)
                u = self._inner_step(q, xdot, dt, qdot, rec)
                if u is not None and kernels.guard_command(u, t.gf, t.gi) == _GUARD_OK:
                    return u
                return self._finish(q, None, u, dt, 0, rec)
        return self.step_reference(q, xdot, dt, qdot)

    def _tick_floats(
        self, q: Any, xdot: Any, dt: Any, qdot: np.ndarray | None = None
    ) -> np.ndarray:
        """``floats``: what :meth:`step_reference` does for a tick without a fault, on floats.

        The twin of the compiled tick (:func:`pinfollow.fast.kernels.guard_measure` and
        :func:`~pinfollow.fast.kernels.guard_command`) for tasks of m ≤ 3 rows: the same
        checks, records and bounds, with the small sums and the eigenvalues on floats
        (:mod:`pinfollow.fast.smallmath`) instead of a dozen NumPy calls of arrays of a few
        numbers. Anything off (a fault, an input of another type or size) goes, with
        nothing changed, to :meth:`step_reference`; a saturated, refused or non-finite
        command is finished by the reference's own code.
        """
        t = self._floats
        if not (
            self._latched is None
            and type(q) is _ND
            and type(xdot) is _ND
            and isinstance(dt, float)
            and q.dtype is _F64
            and xdot.dtype is _F64
            and q.shape == t.q_shape
            and xdot.shape == t.x_shape
            and 0.0 < dt <= t.limit_dt  # NaN too
        ):
            return self.step_reference(q, xdot, dt, qdot)
        qs, xs = q.tolist(), xdot.tolist()
        # a sum is finite only if every term is (a huge finite one may overflow: the
        # reference then decides)
        if not (math.isfinite(sum(qs)) and math.isfinite(sum(xs))):
            return self.step_reference(q, xdot, dt, qdot)
        bounds = t.bounds
        if bounds is not None:
            for b in bounds:
                if qs[b.index] < b.lo_tol or qs[b.index] > b.hi_tol:
                    return self.step_reference(q, xdot, dt, qdot)
        J = self.kinematics.jacobian(q)
        rows = J.tolist()
        A_L, A = smallmath.grams(rows, t.inv_w, t.n_l)
        sigma_L, sigma = smallmath.smallest_eigenvalue(A_L), smallmath.smallest_eigenvalue(A)
        if t.max_speed is not None:
            bound = t.max_speed
        elif t.speeds is None:
            bound = math.inf
        else:  # Σⱼ ‖Jⱼ‖ v̄ⱼ (columns of J), as _task_speed_bound
            reach = sum(map(mul, map(math.hypot, *rows), t.speeds))
            # a chain at rest in a singular pose can still be measured moving a little
            bound = t.factor * reach + 1e-3
        if math.hypot(*xs) > bound:
            return self.step_reference(q, xdot, dt, qdot)
        # a tick without a fault: recorded and counted as the reference does
        rec = self._record
        rec[:] = 0.0
        rec[0], rec[1] = sigma_L, sigma
        counts = self.counts
        counts["near_singular_leader"] += int(sigma_L < t.eps)
        counts["near_singular_task"] += int(sigma < t.eps)
        self._ticks += 1
        self._consecutive = 0
        # the follower's plan on the same floats, else (or where it declines) its own step
        plan = t.plan
        u = None if plan is None else plan.tick_floats(self.follower.v_F, q, xs, dt, rows, A, sigma)
        if u is None:
            u = self._inner_step(q, xdot, dt, qdot, rec)
            if u is None:
                return self._finish(q, J, u, dt, 0, rec)
        else:
            rec[2] = plan.inverse.last_damping  # type: ignore[union-attr]
        us = u.tolist()
        if not math.isfinite(sum(us)):
            return self._finish(q, J, u, dt, 0, rec)
        if bounds is not None:
            h = t.nominal_dt if t.nominal_dt > dt else dt
            for b, uk in zip(bounds, us, strict=True):
                qk = qs[b.index]
                if not (
                    min(max((b.lower_in - qk) / h, -b.velocity), 0.0)
                    <= uk
                    <= min(max((b.upper_in - qk) / h, 0.0), b.velocity)
                ):
                    return self._finish(q, J, u, dt, 0, rec)  # saturation: the reference limits it
        return u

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
        """:meth:`step` in Python and NumPy: the ``reference`` backend.

        Handles every tick: faults, saturation, inputs of any type; the ``compiled`` and
        ``floats`` backends are held to it.
        """
        if self._latched is not None:
            raise MeasurementError(self._latched)
        q = real_vector("q", q, self._nq)
        if xdot is not None:
            xdot = real_vector("xdot", xdot, self._m)
        faults, why = 0, []
        rec = self._record
        rec[:] = 0.0
        rec[0:3] = np.nan

        dt_ok = isinstance(dt, (int, float, np.floating, np.integer)) and not isinstance(dt, bool)
        dt_ok = dt_ok and math.isfinite(dt) and dt > 0
        limit_dt = self.settings.limit_dt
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
                speed = math.hypot(*xdot.tolist())  # no overflow before the square root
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

    # -- parts --------------------------------------------------------------------------

    def _inner_step(
        self,
        q: np.ndarray,
        xdot: np.ndarray | None,
        dt: float,
        qdot: np.ndarray | None,
        rec: np.ndarray,
    ) -> np.ndarray | None:
        """The follower's command (of its size, else an error); records λ².

        Returns:
            ``None`` when the follower refused the tick (a
            :class:`~pinfollow.errors.MeasurementError` of its own, e.g. a command beyond
            the float range; the reason in ``self._refusal``, λ² recorded as NaN).
        """
        try:
            if self._uses_qdot:
                u = self.follower.step(q, xdot, dt, qdot)
            else:
                u = self.follower.step(q, xdot, dt)
        except MeasurementError as exc:
            self._refusal = str(exc)
            rec[2] = math.nan
            return None
        if not (type(u) is np.ndarray and u.dtype is _F64 and u.shape == self._u_shape):
            u = self.command_of(u)
        rec[2] = float(self.follower.last_damping)
        return u

    def _finish(
        self,
        q: np.ndarray,
        J: np.ndarray | None,
        u: np.ndarray | None,
        dt: float,
        faults: int,
        rec: np.ndarray,
    ) -> np.ndarray:
        """Reject a refused or non-finite command, then limit it (``J`` evaluated if ``None``)."""
        if u is None:
            rec[3] = faults | FAULT_COMMAND
            self._fault(FAULT_COMMAND, [f"the follower refused the tick: {self._refusal}"])
            return self._zero.copy()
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
