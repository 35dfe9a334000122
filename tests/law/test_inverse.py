"""Eq. 4-5 and the paper's appendix: weighted pseudo-inverse, null space, limits, damping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import weighted_pinv
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import pinfollow as pf
from pinfollow.law.inverse import NO_DAMPING, Damping, WeightedInverse, weighted_pseudoinverse

entries = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
SETTINGS = settings(max_examples=60, deadline=None)


def well_conditioned(A: np.ndarray) -> bool:
    """Full row rank with singular values in [0.2, 10] (the properties hold exactly)."""
    if A.shape[1] < A.shape[0]:
        return False
    s = np.linalg.svd(A, compute_uv=False)
    return bool(s.min() > 0.2 and s.max() < 10.0)


@st.composite
def split_problem(draw):
    """A full-rank J = [J_L J_F] with a non-singular leader and a block-diagonal SPD W."""
    m = draw(st.integers(1, 3))
    n_L = draw(st.integers(m, m + 2))
    n_F = draw(st.integers(1, 3))
    n = n_L + n_F
    J = draw(arrays(float, (m, n), elements=entries))
    assume(well_conditioned(J[:, :n_L]))

    def spd(k):
        A = draw(arrays(float, (k, k), elements=entries))
        return A @ A.T + draw(st.floats(0.05, 2.0)) * np.eye(k)

    W = np.zeros((n, n))
    W[:n_L, :n_L] = spd(n_L)
    W[n_L:, n_L:] = spd(n_F)
    return J, W, n_L


@st.composite
def diagonal_problem(draw, allow_zero=False):
    m = draw(st.integers(1, 3))
    n = draw(st.integers(m + 1, m + 3))
    J = draw(arrays(float, (m, n), elements=entries))
    assume(well_conditioned(J))
    lo = 0.0 if allow_zero else 0.05
    w = draw(arrays(float, (n,), elements=st.floats(lo, 10.0)))
    return J, w


@SETTINGS
@given(split_problem())
def test_appendix_block_diagonal_W(problem):
    J, W, n_L = problem
    Jp, N = weighted_pinv(J, W)
    m = J.shape[0]
    H_L = J[:, :n_L] @ Jp[:n_L]
    H_F = J[:, n_L:] @ Jp[n_L:]
    np.testing.assert_allclose(H_L + H_F, np.eye(m), atol=1e-9)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-9)
    eig = np.linalg.eigvals(H_L)
    assert np.all(np.abs(eig.imag) < 1e-8)
    assert np.all(eig.real > 0.0)
    assert np.all(eig.real <= 1.0 + 1e-9)


def test_appendix_fails_for_a_full_W():
    """The appendix needs W block-diagonal: with cross terms H_L may leave (0, 1]."""
    W = np.array([[1.0, 0.9], [0.9, 1.0]])  # SPD, not block-diagonal
    J = np.array([[1.0, 3.0]])
    # W⁻¹Jᵀ ∝ [1 - 2.7, 3 - 0.9]: the leader's row of J# has the opposite sign of J_L
    Jp, _ = weighted_pinv(J, W)
    H_L = J[:, :1] @ Jp[:1]
    assert H_L[0, 0] < 0.0


@SETTINGS
@given(diagonal_problem())
def test_weighted_inverse_equals_closed_form(problem):
    J, w = problem
    Jp, N = weighted_pseudoinverse(J, w)
    Jp_ref, N_ref = weighted_pinv(J, np.diag(w))
    np.testing.assert_allclose(Jp, Jp_ref, atol=1e-9)
    np.testing.assert_allclose(N, N_ref, atol=1e-9)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-10)
    np.testing.assert_allclose(J @ Jp, np.eye(J.shape[0]), atol=1e-10)
    np.testing.assert_allclose(N @ N, N, atol=1e-9)  # a projector


@SETTINGS
@given(diagonal_problem(), st.data())
def test_solve_is_eq4_and_minimises_the_weighted_cost(problem, data):
    J, w = problem
    m, n = J.shape
    v = data.draw(arrays(float, (m,), elements=entries))
    hat = data.draw(arrays(float, (n,), elements=entries))
    inv = WeightedInverse(w, NO_DAMPING)
    qdot = inv.solve(J, v, hat)
    Jp, N = weighted_pinv(J, np.diag(w))
    np.testing.assert_allclose(qdot, Jp @ v + N @ hat, atol=1e-9)
    np.testing.assert_allclose(J @ qdot, v, atol=1e-10)
    np.testing.assert_allclose(inv.solve(J, v), Jp @ v, atol=1e-9)
    # any other feasible velocity costs more: perturb along the null space of J
    d = N @ data.draw(arrays(float, (n,), elements=entries))
    cost = 0.5 * (w * (qdot - hat) ** 2).sum()
    assert 0.5 * (w * (qdot + d - hat) ** 2).sum() >= cost - 1e-12


@SETTINGS
@given(diagonal_problem(allow_zero=True), st.data())
def test_zero_weight_equals_small_weight_limit(problem, data):
    J, w = problem
    n = J.shape[1]
    zeros = data.draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=n - 1, unique=True))
    # the small-weight solution differs from the limit by O(eps / (w s_min(J_z)^2)) and by
    # rounding of order cond(J W^-1 J^T) * 1e-16: eps = 1e-7 keeps both below 1e-5
    assume(np.linalg.svd(J[:, zeros], compute_uv=False).min() > 0.2)
    w = np.maximum(w, 0.5)
    w[zeros] = 0.0
    w_small = np.where(w == 0.0, 1e-7, w)
    Jp0, N0 = weighted_pseudoinverse(J, w)
    Jp1, N1 = weighted_pseudoinverse(J, w_small)
    np.testing.assert_allclose(Jp0, Jp1, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(N0, N1, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(J @ N0, 0.0, atol=1e-9)
    v = data.draw(arrays(float, (J.shape[0],), elements=entries))
    hat = data.draw(arrays(float, (n,), elements=entries))
    # first-order gap of the small-weight solve: eps ||J||^2 / (w_min s_min(J_z)^2) |v - J hat|
    s_min = np.linalg.svd(J[:, zeros], compute_uv=False).min()
    scale = (1.0 + np.linalg.norm(J, 2) ** 2) * (1.0 + np.linalg.norm(v - J @ hat))
    bound = 2e-7 * scale / (w[w > 0].min() * s_min**2)
    exact = WeightedInverse(w, NO_DAMPING).solve(J, v, hat)
    # plus the rounding of the small-weight solve, a backward-stable solve of a system of
    # condition cond(J W_small^-1 J^T): about 10 u cond |q̇| (found by hypothesis: a square
    # J gives the same q̇ for any W, and only rounding separates the two)
    A_small = (J / w_small) @ J.T
    bound += 1e-15 * np.linalg.cond(A_small) * (1.0 + np.abs(exact).max())
    np.testing.assert_allclose(
        exact, WeightedInverse(w_small, NO_DAMPING).solve(J, v, hat), rtol=0, atol=bound
    )


def test_zero_weight_limit_on_a_square_chain_is_rounding_only():
    # the example hypothesis found: columns 0-2 are square and invertible, so every W gives
    # the same q̇; the 1e-7 weight only adds rounding of order cond(J W^-1 J^T) u
    J = np.array([[0.5, 0, 1, 0, 0], [0, 0, -1, 0, 0], [0, 1, 0, 0, 0]], dtype=float)
    w = np.array([10.0, 10.0, 0.0, 10.0, 10.0])
    v, hat = np.ones(3), np.zeros(5)
    exact = WeightedInverse(w, NO_DAMPING).solve(J, v, hat)
    np.testing.assert_allclose(exact, [4.0, 1.0, -1.0, 0.0, 0.0], atol=1e-12)
    small = WeightedInverse(np.where(w == 0, 1e-7, w), NO_DAMPING).solve(J, v, hat)
    cond = np.linalg.cond((J / np.where(w == 0, 1e-7, w)) @ J.T)
    assert np.abs(small - exact).max() <= 1e-15 * cond * (1.0 + np.abs(exact).max())


def test_all_zero_weights_are_the_minimum_norm_solution():
    J = np.array([[1.0, 2.0, 0.5], [0.0, 1.0, -1.0]])
    Jp, N = weighted_pseudoinverse(J, np.zeros(3))
    np.testing.assert_allclose(Jp, np.linalg.pinv(J), atol=1e-12)


@SETTINGS
@given(diagonal_problem(), st.data())
def test_infinite_weight_joint_does_not_move(problem, data):
    J, w = problem
    m, n = J.shape
    i = data.draw(st.integers(0, n - 1))
    assume(well_conditioned(np.delete(J, i, axis=1)))
    w_inf = w.copy()
    w_inf[i] = math.inf
    Jp, N = weighted_pseudoinverse(J, w_inf)
    np.testing.assert_array_equal(Jp[i], 0.0)
    np.testing.assert_array_equal(N[i], 0.0)
    # the other joints solve the problem without joint i
    Jr = np.delete(J, i, axis=1)
    Jp_r, N_r = weighted_pinv(Jr, np.diag(np.delete(w, i)))
    np.testing.assert_allclose(np.delete(Jp, i, axis=0), Jp_r, atol=1e-9)
    np.testing.assert_allclose(np.delete(np.delete(N, i, 0), i, 1), N_r, atol=1e-9)
    hat = data.draw(arrays(float, (n,), elements=entries))
    v = data.draw(arrays(float, (m,), elements=entries))
    assert WeightedInverse(w_inf, NO_DAMPING).solve(J, v, hat)[i] == 0.0


def test_infinite_and_zero_weights_together():
    J = np.array([[1.0, 1.0, 1.0]])
    Jp, N = weighted_pseudoinverse(J, np.array([1.0, 0.0, math.inf]))
    np.testing.assert_allclose(Jp[:, 0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-12)


def test_damping_factor_shape():
    d = Damping(threshold=1e-2, max_damping=1e-3)
    assert d.factor(1e-2) == 0.0
    assert d.factor(1.0) == 0.0
    assert d.factor(0.0) == pytest.approx(1e-3)
    assert d.factor(-1.0) == pytest.approx(1e-3)
    vals = [d.factor(s) for s in np.linspace(0, 1e-2, 11)]
    assert all(a >= b for a, b in zip(vals, vals[1:], strict=False))
    assert Damping(threshold=0.0, max_damping=1.0).factor(0.0) == 0.0


def test_no_damping_above_threshold_null_space_exact():
    J = np.array([[1.0, 0.5, 0.2], [0.3, 1.0, 0.4]])
    w = np.array([1.0, 0.1, 0.5])
    inv = WeightedInverse(w, Damping(threshold=1e-3, max_damping=1e-2))
    Jp, N = inv.matrices(J)
    assert inv.last_damping == 0.0
    assert inv.last_sigma > 1e-3
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-14)
    Jp_ref, _ = weighted_pinv(J, np.diag(w))
    np.testing.assert_allclose(Jp, Jp_ref, atol=1e-13)


@pytest.mark.parametrize("weights", [[1.0, 0.1, 0.5], [1.0, 0.0, 0.5]])
def test_damping_active_below_threshold(weights):
    eps = 1e-6
    J = np.array([[1.0, 0.5, 0.2], [1.0 + eps, 0.5, 0.2]])  # nearly parallel rows
    inv = WeightedInverse(np.array(weights), Damping(threshold=1e-2, max_damping=1e-2))
    v = np.array([1.0, -1.0])  # a velocity along the singular direction
    qdot = inv.solve(J, v)
    assert inv.last_sigma < 1e-2
    assert inv.last_damping > 0.0
    assert np.linalg.norm(qdot) < 1e3  # bounded, where the undamped solution is ~1/eps
    undamped = WeightedInverse(np.array(weights), NO_DAMPING).solve(J, v)
    assert np.linalg.norm(undamped) > 1e5
    _, N = inv.matrices(J)
    assert np.abs(J @ N).max() > 1e-8  # damping gives up exactness near the singularity


def test_weighted_inverse_rejects_bad_weights():
    with pytest.raises(pf.PinfollowError, match="weights"):
        WeightedInverse(np.array([1.0, -0.1]))
    with pytest.raises(pf.PinfollowError, match="weights"):
        WeightedInverse(np.array([1.0, math.nan]))
    with pytest.raises(pf.PinfollowError):
        WeightedInverse(np.array([]))
    with pytest.raises(pf.PinfollowError):
        Damping(threshold=-1.0)


@pytest.mark.parametrize(
    "J",
    [
        [[1.0, 0.5, 1.0, 1.0], [0.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0]],
        [[0.0, 1.0, 1.0, 1.0], [1.0, 1.0, 0.0, 1.0], [1.0, 1.0, 1.0, 1.0]],
    ],
)
def test_three_dim_task_with_badly_scaled_weights(J):
    """A 3-D task with weights 1e9 apart: J# is still the right one (the limit w -> 0)."""
    J = np.array(J)
    w = np.array([0.5, 1e-9, 0.5, 0.5])
    Jp, N = weighted_pseudoinverse(J, w)
    Jp0, _ = weighted_pseudoinverse(J, np.array([0.5, 0.0, 0.5, 0.5]))
    np.testing.assert_allclose(Jp, Jp0, atol=1e-6)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-6)


def test_three_dim_task_weight_ratio_1e4_keeps_null_space():
    rng = np.random.default_rng(7)
    for _ in range(50):
        J = rng.standard_normal((3, 5))
        w = np.exp(rng.uniform(0.0, np.log(1e4), 5))
        w[rng.integers(5)] = 1e-4 * w.min()
        _, N = weighted_pseudoinverse(J, w)
        np.testing.assert_allclose(J @ N, 0.0, atol=1e-7)
