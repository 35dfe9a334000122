"""Compiled kernels of the hot path (optional: used when numba is installed).

The follower's tick is a handful of operations on arrays of at most 3 × n entries, where
NumPy's per-call overhead dominates. These kernels do the same arithmetic as the plain
code of :mod:`pinfollow.inverse` and :mod:`pinfollow.followers` in one compiled call:

* :func:`solve_task` — eq. 4 with diagonal positive weights, ``q̇ = q̂̇ + W⁻¹Jᵀ y``,
  ``(JW⁻¹Jᵀ + λ²I) y = v − J q̂̇`` (λ² from :class:`~pinfollow.inverse.Damping`);
* :func:`intent_filter_step` — eq. 6 lines 2–3 of one tick: the estimate update, the
  posture velocity and :func:`solve_task`, keeping the follower's rows;
* :func:`guard_measure`, :func:`guard_command` and :func:`guarded_intent_step` — the
  common tick of :class:`~pinfollow.guard.GuardedFollower` (measurement checks,
  conditioning, ẋ speed bound, limit bounds), alone or around the intent filter's tick.

The plain code is the reference; ``tests/test_kernels.py`` (``tests/test_guard_fast.py``
for the guard) checks that both give the same numbers to 1e-12.
Set ``PINFOLLOW_NO_JIT=1`` to switch the kernels off.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from .inverse import WeightedInverse
from .posture import Posture

try:  # without numba (or with PINFOLLOW_NO_JIT=1) the plain NumPy path runs
    if os.environ.get("PINFOLLOW_NO_JIT"):
        raise ImportError("disabled by PINFOLLOW_NO_JIT")
    from numba import njit

    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised when numba is absent
    AVAILABLE = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        """Stand-in decorator: the functions stay plain Python."""

        def wrap(fn):
            return fn

        return wrap(args[0]) if args and callable(args[0]) else wrap


#: Status codes of the kernels.
OK = 0
SINGULAR = 1  # exactly singular and undamped: the caller falls back to the plain path
BAD_MEASUREMENT = 2


@njit(cache=True)
def smallest_eigenvalue_sym(A: np.ndarray, m: int) -> float:
    """Smallest eigenvalue of a symmetric m × m matrix, m ≤ 3 (closed forms)."""
    if m == 1:
        return A[0, 0]
    if m == 2:
        a, b, c = A[0, 0], A[0, 1], A[1, 1]
        return 0.5 * (a + c) - math.sqrt(max(0.25 * (a - c) ** 2 + b * b, 0.0))
    # m == 3: trigonometric solution of the characteristic cubic
    p1 = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
    tr = A[0, 0] + A[1, 1] + A[2, 2]
    qm = tr / 3.0
    if p1 == 0.0:
        return min(A[0, 0], min(A[1, 1], A[2, 2]))
    p2 = (A[0, 0] - qm) ** 2 + (A[1, 1] - qm) ** 2 + (A[2, 2] - qm) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b00, b11, b22 = (A[0, 0] - qm) / p, (A[1, 1] - qm) / p, (A[2, 2] - qm) / p
    b01, b02, b12 = A[0, 1] / p, A[0, 2] / p, A[1, 2] / p
    det_b = (
        b00 * (b11 * b22 - b12 * b12)
        - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02)
    )
    r = min(max(0.5 * det_b, -1.0), 1.0)
    phi = math.acos(r) / 3.0
    return qm + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


@njit(cache=True)
def solve_task(
    J6: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    inv_w: np.ndarray,
    v: np.ndarray,
    hat: np.ndarray,
    threshold: float,
    max_damping: float,
    sel: np.ndarray,
    out: np.ndarray,
    diag: np.ndarray,
) -> int:
    """Eq. 4 for positive diagonal weights; writes ``q̇[sel]`` into ``out``.

    ``J = J6[rows][:, cols]`` (m ≤ 3), ``q̇ = q̂̇ + W⁻¹Jᵀ (JW⁻¹Jᵀ + λ²I)⁻¹ (v − J q̂̇)``.
    ``diag`` receives σ (smallest eigenvalue of JW⁻¹Jᵀ) and λ².

    Returns:
        ``OK``, or ``SINGULAR`` when the matrix is singular and damping is off.
    """
    m = rows.size
    n = cols.size
    J = np.empty((m, n))
    r = np.empty(m)
    for i in range(m):
        acc = v[i]
        for j in range(n):
            val = J6[rows[i], cols[j]]
            J[i, j] = val
            acc -= val * hat[j]
        r[i] = acc
    A = np.zeros((m, m))
    for i in range(m):
        for k in range(i, m):
            acc = 0.0
            for j in range(n):
                acc += J[i, j] * inv_w[j] * J[k, j]
            A[i, k] = acc
            A[k, i] = acc
    sigma = smallest_eigenvalue_sym(A, m)
    lam2 = 0.0
    if sigma < threshold and threshold > 0.0:
        ratio = max(sigma, 0.0) / threshold
        lam2 = max_damping * (1.0 - ratio * ratio)
    diag[0] = sigma
    diag[1] = lam2
    for i in range(m):
        A[i, i] += lam2
    # Cholesky A = L Lᵀ, then y = A⁻¹ r
    L = np.zeros((m, m))
    for i in range(m):
        for k in range(i + 1):
            acc = A[i, k]
            for j in range(k):
                acc -= L[i, j] * L[k, j]
            if i == k:
                if acc <= 0.0:
                    return SINGULAR
                L[i, i] = math.sqrt(acc)
            else:
                L[i, k] = acc / L[k, k]
    y = np.empty(m)
    for i in range(m):
        acc = r[i]
        for j in range(i):
            acc -= L[i, j] * y[j]
        y[i] = acc / L[i, i]
    for i in range(m - 1, -1, -1):
        acc = y[i]
        for j in range(i + 1, m):
            acc -= L[j, i] * y[j]
        y[i] = acc / L[i, i]
    for s in range(sel.size):
        j = sel[s]
        acc = 0.0
        for i in range(m):
            acc += J[i, j] * y[i]
        out[s] = hat[j] + inv_w[j] * acc
    return OK


# Layout of the packed arguments of the tick kernels (one float and one int array, so that
# a call passes few arguments: numba's dispatch cost grows with their number).
F_ALPHA, F_SYNERGY, F_THRESHOLD, F_MAX_DAMPING, F_SIGMA, F_LAMBDA2 = range(6)
F_HEADER = 6  # then q_ref (n), gains (n), inv_w (n), hat (n)
I_M, I_N, I_HAT_MODE, I_NSEL = range(4)
I_HEADER = 4  # then rows (m), cols (n), sel (nsel)

#: hat_mode values: no posture term; q̂̇ = −K (q − q̂) computed in the kernel (revolute and
#: prismatic joints only, whose configuration and tangent indices agree); q̂̇ given.
HAT_NONE, HAT_EUCLIDEAN, HAT_GIVEN = 0, 1, 2


@dataclass
class TickPlan:
    """Packed arrays of one agent's compiled tick.

    Attributes:
        fbuf: Floats: header (α, synergy flag, ε, λ²_max, σ, λ²), q̂, K, W⁻¹, q̂̇ scratch.
        ibuf: Ints: header (m, n, hat_mode, nsel), rows, cols, sel.
        hat_mode: How q̂̇ is obtained (HAT_NONE, HAT_EUCLIDEAN, HAT_GIVEN).
        out: Output buffer (nsel,).
        zeros_m: A zero task vector (m,).
    """

    fbuf: np.ndarray
    ibuf: np.ndarray
    hat_mode: int
    out: np.ndarray
    zeros_m: np.ndarray

    @property
    def sigma(self) -> float:
        """σ of the last call (smallest eigenvalue of JW⁻¹Jᵀ)."""
        return float(self.fbuf[F_SIGMA])

    @property
    def damping(self) -> float:
        """λ² of the last call."""
        return float(self.fbuf[F_LAMBDA2])

    def set_hat(self, hat: np.ndarray) -> None:
        """Give q̂̇ (HAT_GIVEN mode), over the active columns."""
        n = int(self.ibuf[I_N])
        h0 = F_HEADER + 3 * n
        self.fbuf[h0 : h0 + n] = hat


def make_plan(
    inverse: WeightedInverse,
    rows: np.ndarray,
    cols: np.ndarray,
    sel: np.ndarray,
    posture: Posture | None,
    *,
    alpha: float = 0.0,
    use_synergy: bool = False,
) -> TickPlan | None:
    """The compiled tick's plan for an agent, or ``None`` where the kernels do not apply.

    They apply when numba is installed, the weights are positive and finite (zero and
    infinite weights take the KKT path of :class:`~pinfollow.inverse.WeightedInverse`)
    and m ≤ 3.

    Args:
        inverse: The agent's weighted inverse (weights over ``cols``, damping).
        rows: Task rows of the 6 × nv frame Jacobian (m,).
        cols: Tangent indices of the active joints (n,).
        sel: Positions in ``0..n-1`` of the velocities the agent outputs.
        posture: The posture term, or ``None`` for none.
        alpha: α of the intent filter (followers).
        use_synergy: Whether the estimate is updated (followers).
    """
    if not AVAILABLE or inverse.zero or not inverse.all_moving or rows.size > 3:
        return None
    if posture is None:
        hat_mode = HAT_NONE
    elif posture._vector_space:
        hat_mode = HAT_EUCLIDEAN
    else:
        hat_mode = HAT_GIVEN
    n = cols.size
    q_ref = (
        posture.reference[cols]
        if posture is not None and hat_mode == HAT_EUCLIDEAN
        else np.zeros(n)
    )
    gains = posture.gains[cols] if posture is not None else np.zeros(n)
    d = inverse.damping
    header = [alpha, float(use_synergy), d.threshold, d.max_damping, 0.0, 0.0]
    fbuf = np.concatenate([header, q_ref, gains, 1.0 / inverse.weights, np.zeros(n)])
    ibuf = np.concatenate([[rows.size, n, hat_mode, sel.size], rows, cols, sel]).astype(np.int64)
    return TickPlan(fbuf, ibuf, hat_mode, np.zeros(sel.size), np.zeros(rows.size))


@njit(cache=True)
def task_step(J6: np.ndarray, q: np.ndarray, v: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray,
              out: np.ndarray) -> int:  # fmt: skip
    """Eq. 4 for one agent: ``out = [J# v + N q̂̇]_sel`` at ``q`` (packed arguments)."""
    m, n, hat_mode, nsel = ibuf[I_M], ibuf[I_N], ibuf[I_HAT_MODE], ibuf[I_NSEL]
    rows = ibuf[I_HEADER : I_HEADER + m]
    cols = ibuf[I_HEADER + m : I_HEADER + m + n]
    sel = ibuf[I_HEADER + m + n : I_HEADER + m + n + nsel]
    q_ref = fbuf[F_HEADER : F_HEADER + n]
    gains = fbuf[F_HEADER + n : F_HEADER + 2 * n]
    inv_w = fbuf[F_HEADER + 2 * n : F_HEADER + 3 * n]
    hat = fbuf[F_HEADER + 3 * n : F_HEADER + 4 * n]
    if hat_mode == HAT_NONE:
        for j in range(n):
            hat[j] = 0.0
    elif hat_mode == HAT_EUCLIDEAN:
        for j in range(n):
            hat[j] = -gains[j] * (q[cols[j]] - q_ref[j])
    diag = fbuf[F_SIGMA : F_LAMBDA2 + 1]
    return solve_task(
        J6, rows, cols, inv_w, v, hat, fbuf[F_THRESHOLD], fbuf[F_MAX_DAMPING], sel, out, diag
    )


@njit(cache=True)
def intent_filter_step(J6: np.ndarray, q: np.ndarray, xdot: np.ndarray, observed: bool,
                       dt: float, v_F: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray,
                       out: np.ndarray) -> int:  # fmt: skip
    """One tick of the intent-filter follower (eq. 6 lines 2–3), in place.

    Checks the measurements, updates ``v_F ← v_F − dt·α·(v_F − ẋ)`` when ``observed``,
    then :func:`task_step` with ``v = v_F``.

    Returns:
        ``OK``, ``SINGULAR`` (caller falls back) or ``BAD_MEASUREMENT`` (non-finite input,
        nothing updated).
    """
    for i in range(q.size):
        if not math.isfinite(q[i]):
            return BAD_MEASUREMENT
    if observed:
        if not (dt > 0.0 and math.isfinite(dt)):
            return BAD_MEASUREMENT
        for i in range(xdot.size):
            if not math.isfinite(xdot[i]):
                return BAD_MEASUREMENT
        if fbuf[F_SYNERGY] != 0.0:
            gain = dt * fbuf[F_ALPHA]
            for i in range(v_F.size):
                v_F[i] = v_F[i] - gain * (v_F[i] - xdot[i])
    return task_step(J6, q, v_F, fbuf, ibuf, out)


@njit(cache=True)
def reach_step(J6: np.ndarray, position: np.ndarray, q: np.ndarray, x_d: np.ndarray, gain: float,
               v: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray, out: np.ndarray) -> int:  # fmt: skip
    """An agent that knows the task: ``v = −γ (x − x_d)`` (eq. 2), then :func:`task_step`.

    ``position`` is the frame's world position (3,); ``v`` receives ``v_L`` (m,).
    """
    m = ibuf[I_M]
    for i in range(m):
        v[i] = -gain * (position[ibuf[I_HEADER + i]] - x_d[i])
    return task_step(J6, q, v, fbuf, ibuf, out)


# -- the guard's tick (pinfollow.guard) -----------------------------------------------------

# Layout of the guard's packed arguments. Floats: header, then W⁻¹ (n), v̄ of the active
# joints (n), the range-check bounds q_min − tol and q_max + tol (n_f each), the limits
# moved in by the margin (n_f each), v̄ of the follower (n_f), the bounds lo and hi written
# per tick (n_f each), a copy of v_F (m) to undo a tick the caller redoes, and room for
# J_L W_L⁻¹ J_Lᵀ and J W⁻¹ Jᵀ (m² each; no allocation per tick).
G_LIMIT_DT, G_NOMINAL_DT, G_ALPHA, G_SPEED, G_FACTOR, G_SINGULAR = range(6)
G_HEADER = 6
GI_M, GI_N, GI_NL, GI_NF, GI_SPEED_MODE, GI_LIMITED = range(6)
GI_HEADER = 6  # then rows (m), cols (n), q index of each follower coordinate (n_f)

#: How the guard bounds ‖ẋ‖: a given speed, no bound, or factor · Σᵢ ‖Jᵢ‖ v̄ᵢ + 1e-3.
SPEED_GIVEN, SPEED_NONE, SPEED_DERIVED = 0, 1, 2

#: Results of the guard kernels (low 3 bits) and flags (near-singular leader, task).
GUARD_OK = 0
GUARD_SLOW = 1  # a fault or an unusual input: nothing was changed, the plain path decides
GUARD_INNER = 2  # the compiled follower tick declined: the follower's own step redoes it
GUARD_BAD_COMMAND = 3  # the command is not finite
GUARD_OVER = 4  # the command leaves [lo, hi]: saturation
GUARD_STATUS = 7
GUARD_NEAR_LEADER = 8
GUARD_NEAR_TASK = 16


@njit(cache=True)
def guard_measure(J6: np.ndarray, q: np.ndarray, xdot: np.ndarray, dt: float, gf: np.ndarray,
                  gi: np.ndarray, rec: np.ndarray) -> int:  # fmt: skip
    """The guard's checks and records of one tick with an observed ``ẋ`` (packed arguments).

    Checks that ``q``, ``ẋ`` and ``dt`` are finite, ``0 < dt ≤ k·dt₀``, the follower's
    joints are within range and ‖ẋ‖ is below its bound; writes ``rec`` (σ_L, σ, NaN,
    then zeros) and the velocity bounds ``lo``, ``hi`` over ``h = max(dt₀, dt)`` into
    ``gf``. Reads nothing else and changes nothing else.

    Returns:
        ``GUARD_OK`` (with the near-singular flags), or ``GUARD_SLOW`` when anything is off.
    """
    m, n, n_l, n_f = gi[GI_M], gi[GI_N], gi[GI_NL], gi[GI_NF]
    rows = gi[GI_HEADER : GI_HEADER + m]
    cols = gi[GI_HEADER + m : GI_HEADER + m + n]
    take = gi[GI_HEADER + m + n : GI_HEADER + m + n + n_f]
    inv_w = gf[G_HEADER : G_HEADER + n]
    speeds = gf[G_HEADER + n : G_HEADER + 2 * n]
    f0 = G_HEADER + 2 * n
    lo_tol, hi_tol = gf[f0 : f0 + n_f], gf[f0 + n_f : f0 + 2 * n_f]
    lower_in, upper_in = gf[f0 + 2 * n_f : f0 + 3 * n_f], gf[f0 + 3 * n_f : f0 + 4 * n_f]
    vel = gf[f0 + 4 * n_f : f0 + 5 * n_f]
    lo, hi = gf[f0 + 5 * n_f : f0 + 6 * n_f], gf[f0 + 6 * n_f : f0 + 7 * n_f]
    if not (dt > 0.0 and math.isfinite(dt)) or dt > gf[G_LIMIT_DT]:
        return GUARD_SLOW
    for i in range(q.size):
        if not math.isfinite(q[i]):
            return GUARD_SLOW
    for i in range(xdot.size):
        if not math.isfinite(xdot[i]):
            return GUARD_SLOW
    limited = gi[GI_LIMITED] != 0
    if limited:
        for k in range(n_f):
            qk = q[take[k]]
            if qk < lo_tol[k] or qk > hi_tol[k]:
                return GUARD_SLOW
    a0 = f0 + 7 * n_f + m
    A_L = gf[a0 : a0 + m * m].reshape((m, m))
    A = gf[a0 + m * m : a0 + 2 * m * m].reshape((m, m))
    # J_L W_L⁻¹ J_Lᵀ and J W⁻¹ Jᵀ (J = J6[rows][:, cols]), accumulated as (J_ij w_j) J_kj
    # like the plain code
    for i in range(m):
        for k in range(i, m):
            acc = 0.0
            for j in range(n_l):
                acc += J6[rows[i], cols[j]] * inv_w[j] * J6[rows[k], cols[j]]
            A_L[i, k] = acc
            A_L[k, i] = acc
            for j in range(n_l, n):
                acc += J6[rows[i], cols[j]] * inv_w[j] * J6[rows[k], cols[j]]
            A[i, k] = acc
            A[k, i] = acc
    sigma_L = smallest_eigenvalue_sym(A_L, m)
    sigma = smallest_eigenvalue_sym(A, m)
    mode = gi[GI_SPEED_MODE]
    if mode != SPEED_NONE:
        bound = gf[G_SPEED]
        if mode == SPEED_DERIVED:
            reach = 0.0
            for j in range(n):
                col = 0.0
                for i in range(m):
                    col += J6[rows[i], cols[j]] * J6[rows[i], cols[j]]
                reach += math.sqrt(col) * speeds[j]
            bound = gf[G_FACTOR] * reach + 1e-3
        s2 = 0.0
        for i in range(xdot.size):
            s2 += xdot[i] * xdot[i]
        if math.sqrt(s2) > bound:
            return GUARD_SLOW
    rec[0] = sigma_L
    rec[1] = sigma
    rec[2] = np.nan
    for i in range(3, rec.size):
        rec[i] = 0.0
    if limited:
        h = max(gf[G_NOMINAL_DT], dt)
        for k in range(n_f):
            qk = q[take[k]]
            lo[k] = min(max((lower_in[k] - qk) / h, -vel[k]), 0.0)
            hi[k] = min(max((upper_in[k] - qk) / h, 0.0), vel[k])
    eps = gf[G_SINGULAR]
    flags = GUARD_OK
    if sigma_L < eps:
        flags |= GUARD_NEAR_LEADER
    if sigma < eps:
        flags |= GUARD_NEAR_TASK
    return flags


@njit(cache=True)
def guard_command(u: np.ndarray, gf: np.ndarray, gi: np.ndarray) -> int:
    """``GUARD_OK`` when the command ``u`` (n_f,) is finite and within ``[lo, hi]``.

    Returns:
        ``GUARD_OK``, ``GUARD_BAD_COMMAND`` (not finite) or ``GUARD_OVER`` (outside the
        bounds :func:`guard_measure` wrote).
    """
    n, n_f = gi[GI_N], gi[GI_NF]
    for k in range(u.size):
        if not math.isfinite(u[k]):
            return GUARD_BAD_COMMAND
    if gi[GI_LIMITED] != 0:
        f0 = G_HEADER + 2 * n + 5 * n_f
        for k in range(n_f):
            if u[k] < gf[f0 + k] or u[k] > gf[f0 + n_f + k]:
                return GUARD_OVER
    return GUARD_OK


@njit(cache=True)
def guarded_intent_step(J6: np.ndarray, q: np.ndarray, xdot: np.ndarray, dt: float,
                        gf: np.ndarray, gi: np.ndarray, rec: np.ndarray, v_F: np.ndarray,
                        fbuf: np.ndarray, ibuf: np.ndarray, out: np.ndarray) -> int:  # fmt: skip
    """The guarded intent-filter tick in one compiled call.

    :func:`guard_measure`, then :func:`intent_filter_step` with ``α·dt`` capped at 1, then
    :func:`guard_command`. ``J6`` serves both (the same model and ``q`` give the follower the same Jacobian).

    Returns:
        ``GUARD_SLOW`` (nothing changed), ``GUARD_INNER`` (the follower's kernel declined;
        ``v_F`` is restored), else :func:`guard_command`'s result, with the flags of
        :func:`guard_measure`; ``rec[2]`` then holds λ².
    """
    flags = guard_measure(J6, q, xdot, dt, gf, gi, rec)
    if flags & GUARD_STATUS:
        return flags
    dt_in = dt
    alpha = gf[G_ALPHA]
    if alpha > 0.0 and dt_in * alpha > 1.0:
        dt_in = 1.0 / alpha
    m, n, n_f = gi[GI_M], gi[GI_N], gi[GI_NF]
    saved = gf[G_HEADER + 2 * n + 7 * n_f : G_HEADER + 2 * n + 7 * n_f + m]
    for i in range(m):
        saved[i] = v_F[i]
    if intent_filter_step(J6, q, xdot, True, dt_in, v_F, fbuf, ibuf, out) != OK:
        for i in range(m):
            v_F[i] = saved[i]
        return flags | GUARD_INNER
    rec[2] = fbuf[F_LAMBDA2]
    return flags | guard_command(out, gf, gi)
