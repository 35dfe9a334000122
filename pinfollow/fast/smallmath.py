"""The linear algebra of a control tick on plain Python floats, for tasks of m ≤ 3 rows.

A task Jacobian has m ≤ 3 rows and a handful of columns. On arrays that small NumPy's cost
is its per-call overhead (about half a microsecond a call, a tick makes dozens), while an
operation on Python floats costs tens of nanoseconds; so the ``floats`` backend (no numba: a single
``pinfollow run``, or an install without the ``fast`` extra) does its small sums, its
eigenvalue and its SPD solve here, on lists (``J.tolist()``):

* :func:`gram`, :func:`grams` — ``J W⁻¹ Jᵀ`` over the first columns (eq. 5's ``JW⁻¹Jᵀ``,
  the leader's ``J_L W_L⁻¹ J_Lᵀ``);
* :func:`smallest_eigenvalue` — of a symmetric m × m matrix (closed forms);
* :func:`solve_spd` — ``A y = r`` for an SPD m × m matrix (closed form for m ≤ 2, an
  LDLᵀ factorisation for m = 3).

They compute what :mod:`pinfollow.law.inverse` computes with NumPy for larger tasks and what
the compiled kernels (:mod:`pinfollow.fast.kernels`) compute with numba; the tests hold the
three to 1e-12 (``tests/fast/test_smallmath.py``, ``tests/control/test_guard_fast.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import mul

import numpy as np

Matrix = list[list[float]]


def gram(rows: Sequence[Sequence[float]], inv_w: Sequence[float], stop: int) -> Matrix:
    """``Σ_{j < stop} J_ij w_j J_kj``: ``J W⁻¹ Jᵀ`` over the first ``stop`` columns (m × m).

    Args:
        rows: The m rows of ``J``.
        inv_w: ``W⁻¹`` per column.
        stop: How many columns (from the first) count.
    """
    scaled = [list(map(mul, row[:stop], inv_w[:stop])) for row in rows]  # J W⁻¹
    m = len(rows)
    A = [[0.0] * m for _ in range(m)]
    for i in range(m):
        for k in range(i, m):
            A[i][k] = A[k][i] = _dot(scaled[i], rows[k])
    return A


def grams(
    rows: Sequence[Sequence[float]], inv_w: Sequence[float], split: int
) -> tuple[Matrix, Matrix]:
    """:func:`gram` over the first ``split`` columns and over all of them.

    The safety stage's ``J_L W_L⁻¹ J_Lᵀ`` (the leader's columns come first) and ``J W⁻¹ Jᵀ``.
    """
    scaled = [list(map(mul, row, inv_w)) for row in rows]  # J W⁻¹
    m = len(rows)
    A_L = [[0.0] * m for _ in range(m)]
    A = [[0.0] * m for _ in range(m)]
    for i in range(m):
        si = scaled[i]
        for k in range(i, m):
            rk = rows[k]
            head = _dot(si[:split], rk)
            A_L[i][k] = A_L[k][i] = head
            A[i][k] = A[k][i] = _dot(si[split:], rk[split:], head)
    return A_L, A


def _dot(a: Sequence[float], b: Sequence[float], start: float = 0.0) -> float:
    """``start + Σ a_j b_j``, summed from the first term (as a loop would)."""
    return sum(map(mul, a, b), start)


def smallest_eigenvalue(A: Matrix) -> float:
    """Smallest eigenvalue of a symmetric m × m matrix, m ≤ 3, in closed form.

    m = 3 by the trigonometric solution of the characteristic cubic (the compiled
    kernels' formula, :func:`pinfollow.fast.kernels.smallest_eigenvalue_sym`), at a tenth of
    the cost of one ``np.linalg.eigvalsh`` call; near a repeated eigenvalue, where the
    formula's ``acos`` loses half the digits, by ``np.linalg.eigvalsh``.
    """
    m = len(A)
    if m == 1:
        return A[0][0]
    if m == 2:
        a, b, c = A[0][0], A[0][1], A[1][1]
        half_tr = 0.5 * (a + c)
        return half_tr - math.sqrt(max(0.25 * (a - c) ** 2 + b * b, 0.0))
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = A
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    qm = (a00 + a11 + a22) / 3.0
    if p1 == 0.0:
        return min(a00, a11, a22)
    p2 = (a00 - qm) ** 2 + (a11 - qm) ** 2 + (a22 - qm) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b00, b11, b22 = (a00 - qm) / p, (a11 - qm) / p, (a22 - qm) / p
    b01, b02, b12 = a01 / p, a02 / p, a12 / p
    det_b = (
        b00 * (b11 * b22 - b12 * b12)
        - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02)
    )
    r = 0.5 * det_b
    if abs(r) > 1.0 - 1e-6:  # near a repeated eigenvalue acos loses half the digits
        return float(np.linalg.eigvalsh(np.array(A))[0])
    phi = math.acos(r) / 3.0
    return qm + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


def solve_spd(A: Matrix, r: Sequence[float]) -> list[float]:
    """Solve ``A y = r`` for a small symmetric positive definite ``A`` (m ≤ 3).

    m ≤ 2 in closed form (Cramer's rule), m = 3 by an unrolled LDLᵀ factorisation
    (Cramer's rule loses about cond(A)² in accuracy at m = 3, which ruins ``J N = 0`` for
    weight ratios of 1e4).
    """
    m = len(A)
    if m == 1:
        return [r[0] / A[0][0]]
    if m == 2:
        a, b, c = A[0][0], A[0][1], A[1][1]
        r0, r1 = r[0], r[1]
        det = a * c - b * b
        return [(c * r0 - b * r1) / det, (a * r1 - b * r0) / det]
    (a, b, c), (_, d, e), (_, _, f) = A
    r0, r1, r2 = r[0], r[1], r[2]
    # A = L D Lᵀ with L unit lower triangular (backward stable for SPD A)
    l10, l20 = b / a, c / a
    d1 = d - l10 * b
    l21 = (e - l20 * b) / d1
    d2 = f - l20 * c - l21 * l21 * d1
    y1 = r1 - l10 * r0
    y2 = r2 - l20 * r0 - l21 * y1
    x2 = y2 / d2
    x1 = y1 / d1 - l21 * x2
    x0 = r0 / a - l10 * x1 - l20 * x2
    return [x0, x1, x2]
