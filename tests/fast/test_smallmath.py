"""The small linear algebra on Python floats against NumPy (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pinfollow.fast import smallmath

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@st.composite
def jacobians(draw):
    m = draw(st.integers(1, 3))
    n = draw(st.integers(1, 8))
    J = np.array(draw(st.lists(finite, min_size=m * n, max_size=m * n))).reshape(m, n)
    w = np.array(draw(st.lists(st.floats(1e-3, 1e3), min_size=n, max_size=n)))
    split = draw(st.integers(0, n))
    return J, w, split


@settings(max_examples=200, deadline=None)
@given(jacobians())
def test_grams_are_j_w_jt(case):
    J, inv_w, split = case
    A_L, A = smallmath.grams(J.tolist(), inv_w.tolist(), split)
    scale = 1.0 + (J * J * inv_w).sum()
    np.testing.assert_allclose(A, (J * inv_w) @ J.T, rtol=0, atol=1e-12 * scale)
    JL = J[:, :split]
    np.testing.assert_allclose(A_L, (JL * inv_w[:split]) @ JL.T, rtol=0, atol=1e-12 * scale)
    np.testing.assert_array_equal(smallmath.gram(J.tolist(), inv_w.tolist(), split), A_L)


@settings(max_examples=200, deadline=None)
@given(jacobians())
def test_smallest_eigenvalue_and_solve(case):
    J, inv_w, _ = case
    A = (J * inv_w) @ J.T + 0.5 * np.eye(J.shape[0])  # symmetric positive definite
    sigma = smallmath.smallest_eigenvalue(A.tolist())
    assert abs(sigma - np.linalg.eigvalsh(A)[0]) <= 1e-10 * (1.0 + np.abs(A).max())
    r = np.linspace(-1.0, 2.0, A.shape[0])
    y = np.array(smallmath.solve_spd(A.tolist(), r.tolist()))
    np.testing.assert_allclose(A @ y, r, rtol=0, atol=1e-9 * (1.0 + np.abs(A).max()))


def test_repeated_eigenvalues_keep_their_digits():
    """Where the cubic's acos loses half the digits (a double root), and a multiple of I."""
    A = [[0.5, 0.0, 0.0], [0.0, 2.5, 2.0], [0.0, 2.0, 2.5]]  # eigenvalues 0.5, 0.5, 4.5
    assert abs(smallmath.smallest_eigenvalue(A) - 0.5) <= 1e-14
    assert smallmath.smallest_eigenvalue([[3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 3.0]]) == 3.0
    B = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]]  # 1, 3, 5: a simple root
    assert abs(smallmath.smallest_eigenvalue(B) - 1.0) <= 1e-14
