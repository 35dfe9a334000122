"""Weighted inverse kinematics: pseudo-inverse, null space and the centralized solution.

Eq. 4–5 of the paper: ``J# = W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹``, ``N = I − J#J`` and
``q̇* = J# v + N q̂̇``, the minimiser of ``½(q̇ − q̂̇)ᵀW(q̇ − q̂̇)`` subject to ``J q̇ = v``.

``W`` is diagonal, given as a weight vector ``w ≥ 0`` (``inf`` allowed):

* all weights positive and finite: the closed form above, with the small SPD solve
  ``(JW⁻¹Jᵀ) y = r`` done in closed form for m ≤ 3;
* zero weights: the limit ``w → 0``. The KKT system of the constrained least squares,
  ``[[W, Jᵀ], [J, 0]] [Δ; μ] = [0; r]``, is solved with its pseudo-inverse, which is
  exact when the system is regular and, when several zero-weight joints leave the
  solution undetermined, picks the minimum-norm motion of those joints — the limit of
  equal small weights on them;
* infinite weights: the joint does not move (its rows of ``J#`` and ``N`` are zero).

Damping (damped least squares) acts only where the solved matrix is near-singular: with
``σ`` the smallest eigenvalue of ``JW⁻¹Jᵀ`` (of ``JJᵀ`` on the KKT path) and ``ε`` the
threshold, ``λ² = λ²_max (1 − (σ/ε)²)`` is added for ``σ < ε`` and nothing otherwise, so
away from singularities the null space is exact (``J N = 0``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from operator import mul

import numpy as np

from ..errors import PinfollowError
from ..fast import smallmath

#: Default threshold ε on the smallest eigenvalue below which damping starts.
DEFAULT_SINGULAR_THRESHOLD = 1e-4
#: Default largest damping λ²_max (reached at an exact singularity).
DEFAULT_MAX_DAMPING = 1e-4


@dataclass(frozen=True)
class Damping:
    """Smooth damping near singularities.

    Attributes:
        threshold: ε: no damping while the smallest eigenvalue σ ≥ ε.
        max_damping: λ²_max: the damping added at σ = 0.
    """

    threshold: float = DEFAULT_SINGULAR_THRESHOLD
    max_damping: float = DEFAULT_MAX_DAMPING

    def __post_init__(self) -> None:
        if not (self.threshold >= 0 and self.max_damping >= 0):
            raise PinfollowError("damping threshold and max_damping must be >= 0")

    def factor(self, sigma: float) -> float:
        """λ² for a smallest eigenvalue ``sigma``."""
        if sigma >= self.threshold or self.threshold == 0:
            return 0.0
        ratio = max(sigma, 0.0) / self.threshold
        return self.max_damping * (1.0 - ratio * ratio)


NO_DAMPING = Damping(threshold=0.0, max_damping=0.0)
DEFAULT_DAMPING = Damping()


def smallest_eigenvalue(A: np.ndarray) -> float:
    """Smallest eigenvalue of a small symmetric matrix (closed forms for m ≤ 3)."""
    if A.shape[0] <= 3:
        return smallmath.smallest_eigenvalue(A.tolist())
    return float(np.linalg.eigvalsh(A)[0])


def solve_spd(A: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve ``A y = r`` for a small symmetric positive definite ``A``.

    m ≤ 3 on Python floats (:func:`pinfollow.fast.smallmath.solve_spd`: closed form for m ≤ 2,
    an unrolled LDLᵀ factorisation for m = 3), larger with ``np.linalg.solve``.
    """
    if A.shape[0] <= 3:
        return np.array(smallmath.solve_spd(A.tolist(), np.asarray(r, dtype=float).tolist()))
    return np.linalg.solve(A, r)


class WeightedInverse:
    """Weighted inverse kinematics with fixed diagonal weights (eq. 4–5).

    Build it once per agent (the weights are classified once), then call
    :meth:`solve` at every step, or :meth:`matrices` for ``J#`` and ``N`` themselves.

    Args:
        weights: Diagonal of ``W`` over the columns of ``J`` (n,), each ≥ 0 or ``inf``.
        damping: Damping near singularities (:class:`Damping`).
    """

    def __init__(self, weights: np.ndarray, damping: Damping = DEFAULT_DAMPING):
        w = np.array(weights, dtype=float).reshape(-1)
        if w.size == 0:
            raise PinfollowError("weights must not be empty")
        if np.any(np.isnan(w)) or np.any(w < 0):
            raise PinfollowError(f"weights must be >= 0 (inf allowed); got {w.tolist()}")
        self.weights = w
        self.damping = damping
        self.n = int(w.size)
        self.moving = np.flatnonzero(np.isfinite(w))
        self.zero = bool(np.any(w[self.moving] == 0))
        self.all_moving = self.moving.size == self.n
        wm = w[self.moving]
        self._inv_w = np.where(wm > 0, 1.0 / np.where(wm > 0, wm, 1.0), 0.0)
        self._w_moving = wm
        #: λ² used in the last call (0 when undamped) and σ of the last call.
        self.last_damping = 0.0
        self.last_sigma = math.inf
        # this inverse with some columns held (infinite weight), by held columns
        self._holding: dict[tuple[int, ...], WeightedInverse] = {}
        #: :meth:`solve_floats` applies: every weight positive and finite.
        self.floats_apply = self.all_moving and not self.zero
        self._inv_w_list = self._inv_w.tolist()

    def _reduced(self, J: np.ndarray) -> np.ndarray:
        return J if self.all_moving else J[:, self.moving]

    def solve(self, J: np.ndarray, v: np.ndarray, qdot_hat: np.ndarray | None = None) -> np.ndarray:
        """Joint velocity ``J# v + N q̂̇`` (eq. 4), shape (n,).

        Args:
            J: Task Jacobian over the weighted columns (m × n).
            v: Desired task velocity (m,).
            qdot_hat: Preferred joint velocity (n,), or ``None`` for zero.
        """
        Jm = self._reduced(J)
        if qdot_hat is None:
            hat_m = None
            r = v
        else:
            hat_m = qdot_hat if self.all_moving else qdot_hat[self.moving]
            r = v - Jm.dot(hat_m)  # .dot: half the cost of @ on arrays this small
        delta = self._delta(Jm, r)
        out_m = delta if hat_m is None else hat_m + delta
        if self.all_moving:
            return out_m
        out = np.zeros(self.n)
        out[self.moving] = out_m
        return out

    def solve_holding(
        self,
        J: np.ndarray,
        v: np.ndarray,
        qdot_hat: np.ndarray | None,
        held: np.ndarray | Sequence[int],
        held_velocity: np.ndarray,
    ) -> np.ndarray:
        """Eq. 4 with some columns held at given velocities, shape (n,).

        The held columns get an infinite weight and their fixed motion moves to the
        right-hand side, ``J_free q̇_free = v − J_held q̇_held``, so the free columns take
        over what they can; the held entries of the result are ``held_velocity``. The
        inverse of each set of held columns is built once.

        Args:
            J: Task Jacobian over the weighted columns (m × n).
            v: Desired task velocity (m,).
            qdot_hat: Preferred joint velocity (n,), or ``None`` for zero.
            held: Indices of the held columns (0 … n − 1).
            held_velocity: Their velocities (len(held),).
        """
        cols = np.asarray(held, dtype=np.intp)
        key = tuple(int(c) for c in cols)
        frozen = self._holding.get(key)
        if frozen is None:
            w = self.weights.copy()
            w[cols] = np.inf
            frozen = self._holding[key] = WeightedInverse(w, self.damping)
        out = frozen.solve(J, v - J[:, cols] @ held_velocity, qdot_hat)
        out[cols] = held_velocity
        return out

    def solve_floats(
        self,
        rows: list[list[float]],
        v: list[float],
        qdot_hat: list[float] | None,
        A: list[list[float]],
        sigma: float,
        cols: slice,
    ) -> list[float] | None:
        """:meth:`solve` on Python floats, given ``A = J W⁻¹ Jᵀ`` and its smallest eigenvalue.

        For a task of m ≤ 3 rows when :attr:`floats_apply` (every weight positive and
        finite): ``r = v − J q̂̇``, ``(A + λ²I) y = r``, ``q̇ = q̂̇ + W⁻¹ Jᵀ y``, the arithmetic
        of :meth:`solve` (equal to it to rounding, ``tests/control/test_guard_fast.py``), for a
        caller that has ``J``, ``A`` and σ on floats already (the safety stage's ``floats``
        backend, :meth:`pinfollow.followers.plan.IntentPlan.tick_floats`).

        Args:
            rows: The m rows of ``J`` (m × n).
            v: Desired task velocity (m,).
            qdot_hat: Preferred joint velocity (n,), or ``None`` for zero.
            A: ``J W⁻¹ Jᵀ`` with this W (m × m).
            sigma: Its smallest eigenvalue.
            cols: Which entries of the result to return.

        Returns:
            Those entries, or ``None`` (nothing recorded) at an exactly singular task
            without damping, which needs :meth:`solve`'s pseudo-inverse.
        """
        lam2 = self.damping.factor(sigma)
        if lam2 <= 0.0 and sigma <= 0.0:
            return None
        self.last_sigma, self.last_damping = sigma, lam2
        r = v
        if qdot_hat is not None:
            r = [vi - sum(map(mul, row, qdot_hat)) for vi, row in zip(v, rows, strict=True)]
        if lam2 > 0.0:
            A = [[a + lam2 if i == k else a for k, a in enumerate(row)] for i, row in enumerate(A)]
        y = smallmath.solve_spd(A, r)
        inv_w = self._inv_w_list
        # Δ_j = Σ_i (J_ij w_j⁻¹) y_i, as (J W⁻¹)ᵀ y
        out = [
            sum(row[j] * inv_w[j] * yi for row, yi in zip(rows, y, strict=True))
            for j in range(*cols.indices(self.n))
        ]
        if qdot_hat is None:
            return out
        return [h + d for h, d in zip(qdot_hat[cols], out, strict=True)]

    def _delta(self, Jm: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Δ minimising ½ΔᵀWΔ subject to JΔ = r (damped near singularities)."""
        if Jm.shape[1] == 0:
            self.last_sigma, self.last_damping = 0.0, self.damping.max_damping
            return np.zeros(0)
        if not self.zero:
            JWinv = Jm * self._inv_w
            A = JWinv.dot(Jm.T)
            sigma = smallest_eigenvalue(A)
            lam2 = self.damping.factor(sigma)
            self.last_sigma, self.last_damping = sigma, lam2
            if lam2 > 0.0:
                A = A + lam2 * np.eye(A.shape[0])
            elif sigma <= 0.0:
                return JWinv.T @ (np.linalg.pinv(A) @ r)
            return solve_spd(A, r).dot(JWinv)  # (J W⁻¹)ᵀ y
        return self._kkt_operator(Jm) @ r

    def _kkt_operator(self, Jm: np.ndarray) -> np.ndarray:
        """The block ``B`` of the KKT pseudo-inverse with ``Δ = B r`` (n_moving × m)."""
        m, n = Jm.shape
        sigma = smallest_eigenvalue(Jm @ Jm.T)
        lam2 = self.damping.factor(sigma)
        self.last_sigma, self.last_damping = sigma, lam2
        M = np.zeros((n + m, n + m))
        M[:n, :n] = np.diag(self._w_moving)
        M[:n, n:] = Jm.T
        M[n:, :n] = Jm
        M[n:, n:] = -lam2 * np.eye(m)
        return np.linalg.pinv(M)[:n, n:]

    def matrices(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``J#`` (n × m) and ``N = I − J#J`` (n × n), eq. 5, with this W.

        Rows of joints with infinite weight are zero in both (they do not move).
        """
        Jm = self._reduced(J)
        m = J.shape[0]
        if self.zero:
            Bm = self._kkt_operator(Jm)
        else:
            Bm = (
                np.column_stack([self._delta(Jm, e) for e in np.eye(m)])
                if m
                else np.zeros((Jm.shape[1], 0))
            )
        B = np.zeros((self.n, m))
        B[self.moving] = Bm
        J_moving = np.zeros_like(J, dtype=float)
        J_moving[:, self.moving] = Jm
        N = -B @ J_moving
        N[self.moving, self.moving] += 1.0
        return B, N


def weighted_pseudoinverse(
    J: np.ndarray, weights: np.ndarray, damping: Damping = NO_DAMPING
) -> tuple[np.ndarray, np.ndarray]:
    """``J#`` and ``N`` of eq. 5 for diagonal weights (see :class:`WeightedInverse`)."""
    return WeightedInverse(weights, damping).matrices(np.asarray(J, dtype=float))
