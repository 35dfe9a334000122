"""The safety stage's common tick on each backend: what the tick reads, built once.

The common tick (no fault, no saturation, ``q``/``ẋ`` float64 arrays of the right size,
``dt`` a float) of :class:`~pinfollow.control.guard.Guard` runs on one of the backends of
:data:`~pinfollow.control.settings.BACKENDS`, chosen when the guard is built
(:func:`choose_backend`):

* ``compiled``: the numba kernels :func:`pinfollow.fast.kernels.guard_measure` and
  :func:`~pinfollow.fast.kernels.guard_command` around the follower's step
  (:class:`CompiledTick`), or the whole guarded tick in
  :func:`~pinfollow.fast.kernels.guarded_intent_step` when the follower's plan carries its
  compiled tick (:class:`FusedTick`);
* ``floats``: the same checks, records and bounds on Python floats
  (:mod:`pinfollow.fast.smallmath`, :class:`FloatsTick`), with the follower's plan run on
  the same floats (:meth:`pinfollow.followers.plan.IntentPlan.tick_floats`);
* ``reference``: NumPy, every tick (:meth:`pinfollow.control.guard.Guard.step_reference`),
  which also finishes every tick the other two hand it (a fault, a saturated or refused
  command, an input of another type).

Each is a frozen dataclass of what its tick reads, in place of positional tuples: one
attribute per field, named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError
from ..fast import kernels
from ..followers.plan import IntentPlan
from ..law.limits import JointLimits
from .settings import BACKENDS, GuardSettings


def choose_backend(requested: str | None, m: int) -> str:
    """The backend of a guard of an m-dimensional task.

    Args:
        requested: One of :data:`~pinfollow.control.settings.BACKENDS`, or ``None``:
            ``compiled`` when the compiled path is on (:func:`pinfollow.fast.kernels.enabled`)
            and m ≤ 3, else ``floats`` for m ≤ 3, else ``reference``.
        m: The task's dimension.

    Raises:
        PinfollowError: An unknown name; ``compiled`` without numba (or with
            ``PINFOLLOW_NO_JIT``) or for m > 3; ``floats`` for m > 3.
    """
    if requested is None:
        if m > 3:
            return "reference"
        return "compiled" if kernels.enabled() else "floats"
    if requested not in BACKENDS:
        raise PinfollowError(
            f"guard: backend must be one of {', '.join(BACKENDS)}, got {requested!r}"
        )
    if requested == "compiled" and not (m <= 3 and kernels.load()):
        raise PinfollowError(
            f"the guard's compiled backend needs numba and a task of m <= 3 rows (m = {m}; "
            f"kernels: {kernels.status()})"
        )
    if requested == "floats" and m > 3:
        raise PinfollowError(f"the guard's floats backend needs a task of m <= 3 rows (m = {m})")
    return requested


@dataclass(frozen=True, slots=True)
class CompiledTick:
    """What the compiled tick reads (``compiled`` backend, around the follower's step).

    Attributes:
        gf: Floats of :func:`pinfollow.fast.kernels.guard_layout`: header (k·dt₀, dt₀,
            speed bound, speed factor, ε), W⁻¹, v̄ of the active joints, range and
            position bounds, v̄ of the follower, scratch.
        gi: Ints: header (m, n, l, n − l, speed mode, limited, field starts), rows, cols,
            q indices.
        floats: Layout of ``gf``.
        ints: Layout of ``gi``.
        model: The Pinocchio model.
        data: The guard's own Pinocchio data.
        frame_id: The task frame.
        q_shape: ``(nq,)``.
        x_shape: ``(m,)``.
        rec: The guard's per-tick record, written in place.
    """

    gf: np.ndarray
    gi: np.ndarray
    floats: kernels.Layout
    ints: kernels.Layout
    model: pin.Model
    data: pin.Data
    frame_id: int
    q_shape: tuple[int]
    x_shape: tuple[int]
    rec: np.ndarray


@dataclass(frozen=True, slots=True)
class FusedTick(CompiledTick):
    """:class:`CompiledTick` with the follower's compiled tick, run in the same kernel.

    Attributes:
        fbuf: The follower's float buffer (:class:`pinfollow.fast.kernels.TickPlan`).
        ibuf: Its int buffer.
        out: Its command buffer (n − l,).
    """

    fbuf: np.ndarray
    ibuf: np.ndarray
    out: np.ndarray


def compiled_tick(
    settings: GuardSettings,
    limits: JointLimits | None,
    inv_w: np.ndarray,
    speeds: np.ndarray | None,
    model: pin.Model,
    data: pin.Data,
    frame_id: int,
    rows: np.ndarray,
    cols: np.ndarray,
    n_l: int,
    n_f: int,
    rec: np.ndarray,
    plan: IntentPlan | None,
) -> CompiledTick:
    """The ``compiled`` backend's tick: a :class:`FusedTick` when ``plan`` has a kernel.

    Args:
        settings: The guard's settings.
        limits: Limits of the follower's coordinates, or ``None``.
        inv_w: W⁻¹ of the conditioning figures over the active joints (n,).
        speeds: v̄ of the active joints for the derived bound on ‖ẋ‖, or ``None``.
        model: The Pinocchio model.
        data: The guard's Pinocchio data.
        frame_id: The task frame.
        rows: Task rows of the 6 × nv frame Jacobian (m,).
        cols: Tangent indices of the active joints (n,).
        n_l: Leader coordinates (the first ``n_l`` of ``cols``).
        n_f: Follower coordinates.
        rec: The guard's record.
        plan: The follower's plan, or ``None``.
    """
    s, m, n = settings, rows.size, cols.size
    if limits is not None:
        take, lower_in, upper_in = limits.bound_arrays()
        # the same expressions as JointLimits.violations, so that the checks agree
        lo_tol, hi_tol = limits.lower - s.range_tolerance, limits.upper + s.range_tolerance
        vel = limits.velocity
    else:
        take = np.zeros(n_f, dtype=np.intp)
        lower_in = lo_tol = np.full(n_f, -np.inf)
        upper_in = hi_tol = vel = np.full(n_f, np.inf)
    speed_of_joints = np.zeros(n)
    if s.max_task_speed is not None:
        mode, speed = kernels.SPEED_GIVEN, s.max_task_speed
    elif speeds is None:
        mode, speed = kernels.SPEED_NONE, math.inf
    else:
        mode, speed, speed_of_joints = kernels.SPEED_DERIVED, math.inf, speeds
    floats, ints = kernels.guard_layout(m, n, n_f)
    gf, gi = kernels.pack_guard(
        floats,
        ints,
        {
            "limit_dt": s.limit_dt,
            "nominal_dt": s.nominal_dt,
            "speed": speed,
            "factor": s.task_speed_factor,
            "singular": s.singular_threshold,
            "inv_w": inv_w,
            "speeds": speed_of_joints,
            "lo_tol": lo_tol,
            "hi_tol": hi_tol,
            "lower_in": lower_in,
            "upper_in": upper_in,
            "vel": vel,
        },
        {
            "m": m,
            "n": n,
            "nl": n_l,
            "nf": n_f,
            "speed_mode": mode,
            "limited": int(limits is not None),
            "rows": rows,
            "cols": cols,
            "take": take,
        },
    )
    common = (gf, gi, floats, ints, model, data, frame_id, (model.nq,), (m,), rec)
    kernel = None if plan is None else plan.kernel
    if kernel is None:
        return CompiledTick(*common)
    return FusedTick(*common, kernel.fbuf, kernel.ibuf, kernel.out)


@dataclass(frozen=True, slots=True)
class JointBound:
    """One follower coordinate's bounds, as Python floats (``floats`` backend).

    Attributes:
        index: Its index in ``q``.
        lo_tol: ``q_min − tol``: below it ``q`` is out of range (a fault) [rad or m].
        hi_tol: ``q_max + tol`` [rad or m].
        lower_in: ``q_min + μ``, the lower limit moved in by the margin [rad or m].
        upper_in: ``q_max − μ`` [rad or m].
        velocity: v̄ [rad/s or m/s].
    """

    index: int
    lo_tol: float
    hi_tol: float
    lower_in: float
    upper_in: float
    velocity: float


@dataclass(frozen=True, slots=True)
class FloatsTick:
    """What the tick on Python floats reads (``floats`` backend).

    Attributes:
        q_shape: ``(nq,)``.
        x_shape: ``(m,)``.
        limit_dt: k·dt₀, the longest ``dt`` that is not a fault [s].
        nominal_dt: dt₀ [s].
        bounds: Each follower coordinate's bounds, ``None`` without limits.
        inv_w: W⁻¹ of the conditioning figures over the active joints (n,).
        n_l: Leader coordinates (the first ``n_l`` columns of ``J``).
        speeds: v̄ of the active joints for the derived bound on ‖ẋ‖, or ``None``.
        max_speed: The given bound on ‖ẋ‖ [m/s], or ``None`` (derived, or none).
        factor: The slack on the derived bound.
        eps: The singular threshold of the counts.
        plan: The follower's plan when its tick runs on these floats, else ``None``
            (the follower's own step is called).
    """

    q_shape: tuple[int]
    x_shape: tuple[int]
    limit_dt: float
    nominal_dt: float
    bounds: tuple[JointBound, ...] | None
    inv_w: list[float]
    n_l: int
    speeds: list[float] | None
    max_speed: float | None
    factor: float
    eps: float
    plan: IntentPlan | None


def floats_tick(
    settings: GuardSettings,
    limits: JointLimits | None,
    inv_w: np.ndarray,
    speeds: np.ndarray | None,
    nq: int,
    m: int,
    n_l: int,
    plan: IntentPlan | None,
) -> FloatsTick:
    """The ``floats`` backend's tick (arguments as :func:`compiled_tick`'s).

    The plan is kept when its tick applies on floats (every weight positive and finite).
    """
    s = settings
    bounds = None
    if limits is not None:
        take, lower_in, upper_in = limits.bound_arrays()
        # the same expressions as JointLimits.violations and velocity_bounds
        lo_tol, hi_tol = limits.lower - s.range_tolerance, limits.upper + s.range_tolerance
        bounds = tuple(
            JointBound(*b)
            for b in zip(
                take.tolist(), lo_tol.tolist(), hi_tol.tolist(), lower_in.tolist(),
                upper_in.tolist(), limits.velocity.tolist(), strict=True,
            )
        )  # fmt: skip
    return FloatsTick(
        q_shape=(nq,),
        x_shape=(m,),
        limit_dt=s.limit_dt,
        nominal_dt=s.nominal_dt,
        bounds=bounds,
        inv_w=inv_w.tolist(),
        n_l=n_l,
        speeds=None if speeds is None else speeds.tolist(),
        max_speed=s.max_task_speed,
        factor=s.task_speed_factor,
        eps=s.singular_threshold,
        plan=plan if plan is not None and plan.floats_apply else None,
    )
