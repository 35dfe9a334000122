"""The bare follower (``scenario.follower.step``, the README's API) at the edges of its input.

Array-likes are measurements too; a ``dt`` that is not a positive real number of seconds
is refused with MeasurementError (state kept); and the command stays bounded for any
``dt``: the Euler step of eq. 6 line 3 is capped at α·dt = 1 (one rule, bare and guarded:
``pinfollow.followers.intent_filter.estimate_step``).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from conftest import CONFIGS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinfollow as pf
from pinfollow.fast import kernels
from pinfollow.followers.intent_filter import estimate_step

PAPER = CONFIGS / "paper_3link.yaml"
Q = np.array([0.0, -2.5, 0.6])
XDOT = np.array([0.05, -0.02])
FOLLOWERS = ["intent-filter", "synergy-only", "nullspace-only", "centralized", "fixed",
             "linear-synergy"]  # fmt: skip
EXTRA = {"linear-synergy": {"follower.synergy": {"elbow": {"shoulder": 1.0}}}}


def bare(ftype: str = "intent-filter", fast: bool = True, **over) -> pf.Follower:
    s = pf.load_config(PAPER, {"follower.type": ftype, **EXTRA.get(ftype, {}), **over})
    f = s.follower
    if not fast and isinstance(f, pf.IntentFilterFollower):
        f.compiled = None
    f.reset()
    return f


@pytest.mark.parametrize("ftype", FOLLOWERS)
@pytest.mark.parametrize("kind", [list, tuple])
def test_lists_and_tuples_are_measurements_like_arrays(ftype, kind):
    a, b = bare(ftype), bare(ftype)
    for f in (a, b):
        f.set_target(np.array([0.5, 0.5]))
    for k in range(5):
        q = Q + 0.01 * k
        xdot = None if k == 0 else XDOT * k
        u = a.step(q, xdot, 0.01)
        w = b.step(kind(q.tolist()), None if xdot is None else kind(xdot.tolist()), 0.01)
        assert type(w) is np.ndarray and w.shape == (1,)
        np.testing.assert_array_equal(w, u)
        np.testing.assert_array_equal(b.v_F, a.v_F)


def test_mixed_number_types_and_numpy_scalars_are_accepted():
    a, b = bare(), bare()
    u = a.step(Q, XDOT, 0.01)
    w = b.step([np.float32(0.0), -2.5, 0.6], (np.float64(0.05), -0.02), np.float64(0.01))
    np.testing.assert_array_equal(w, u)
    np.testing.assert_array_equal(b.v_F, a.v_F)
    a.reset()
    b.reset()
    np.testing.assert_array_equal(
        b.step([0, -1, 1], [0, 0], 1), a.step(np.array([0.0, -1, 1]), np.zeros(2), 1.0)
    )


BAD_DT = [True, False, "0.01", None, 1j, math.nan, math.inf, -math.inf, 0.0, 0, -1, -0.01,
          np.array(0.01)]  # fmt: skip


@pytest.mark.parametrize("ftype", FOLLOWERS)
@pytest.mark.parametrize("dt", BAD_DT, ids=[repr(d) for d in BAD_DT])
@pytest.mark.parametrize("xdot", [XDOT, None], ids=["observed", "first tick"])
def test_dt_that_is_not_a_positive_real_number_is_refused(ftype, dt, xdot):
    f = bare(ftype)
    f.set_target(np.array([0.5, 0.5]))
    f.step(Q, XDOT, 0.01)
    before = f.v_F.copy()
    with pytest.raises(pf.MeasurementError, match="dt must be a positive number of seconds"):
        f.step(Q, xdot, dt)
    np.testing.assert_array_equal(f.v_F, before)


@pytest.mark.parametrize("dt", [0.01, 1, Fraction(1, 100), np.float32(0.01), np.int64(1)])
def test_real_numbers_of_any_type_are_a_dt(dt):
    a, b = bare(), bare()
    np.testing.assert_array_equal(a.step(Q, XDOT, float(dt)), b.step(Q, XDOT, dt))


BAD_VECTORS = [
    ("q as a string", ("0 0 0", None), "q must be 3 finite numbers"),
    ("q of booleans", ([True, False, True], None), "q must be 3 finite numbers"),
    ("q complex", ([0j, 1j, 0j], None), "q must be 3 finite numbers"),
    ("q nested", ([[0.0, 0.0, 0.0]], None), "q must be 3 finite numbers; got shape (1, 3)"),
    ("q None", (None, None), "q must be 3 finite numbers"),
    ("q NaN in a list", ([0.0, math.nan, 0.0], None), "q must be 3 finite numbers"),
    ("xdot of strings", (Q, ["a", "b"]), "xdot must be 2 finite numbers"),
    ("xdot too short", (Q, [0.1]), "xdot must be 2 finite numbers; got shape (1,)"),
    ("xdot inf in a tuple", (Q, (math.inf, 0.0)), "xdot must be 2 finite numbers"),
]  # fmt: skip


@pytest.mark.parametrize("ftype", ["intent-filter", "centralized"])
@pytest.mark.parametrize(("q", "xdot", "text"), [c[1] + (c[2],) for c in BAD_VECTORS],
                         ids=[c[0] for c in BAD_VECTORS])  # fmt: skip
def test_measurements_that_are_not_finite_real_vectors_are_refused(ftype, q, xdot, text):
    f = bare(ftype)
    f.set_target(np.array([0.5, 0.5]))
    f.step(Q, XDOT, 0.01)
    before = f.v_F.copy()
    with pytest.raises(pf.MeasurementError) as info:
        f.step(q, xdot, 0.01)
    assert text in str(info.value)
    np.testing.assert_array_equal(f.v_F, before)


@pytest.mark.parametrize("fast", [True, False], ids=["compiled", "reference"])
def test_fifty_ticks_of_one_second_stay_bounded(fast):
    """The issue's example: α = 10, dt = 1 s; explicit Euler alone grows by |1 − α·dt| = 9 a tick."""
    f = bare(fast=fast)
    assert f.alpha * 1.0 == 10.0
    u = f.step(Q, None, 1.0)
    for k in range(50):
        xdot = XDOT * (1 if k % 2 else -1)
        u = f.step(Q, xdot, 1.0)
        np.testing.assert_allclose(f.v_F, xdot, rtol=0, atol=1e-15)  # a = 1: v_F = ẋ
        assert np.all(np.isfinite(u)) and np.abs(u).max() < 1.0
    reference = bare(fast=fast)
    reference.v_F = XDOT * (1 if 49 % 2 else -1)
    np.testing.assert_allclose(u, reference.step(Q, None, 0.01), rtol=0, atol=1e-15)


def test_the_step_is_the_euler_step_below_the_cap_and_one_above():
    assert estimate_step(10.0, 0.01) == 10.0 * 0.01
    assert estimate_step(10.0, 0.1) == 10.0 * 0.1
    assert estimate_step(10.0, 0.1000001) == 1.0
    assert estimate_step(40.0, 1e300) == 1.0


PAIR = (bare(fast=True), bare(fast=False))


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(
            st.floats(1e-300, 1e300, allow_nan=False, allow_infinity=False),
            st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
        ),
        min_size=1,
        max_size=30,
    )
)
def test_any_positive_dt_keeps_the_estimate_within_what_was_observed(ticks):
    """v_F is a convex average of v_F0 and the ẋ seen: min/max over them bound it, per axis.

    The compiled and the plain tick agree on every tick (to 1e-12).
    """
    fast, plain = PAIR
    fast.reset()
    plain.reset()
    seen = [fast.v_F.copy()]
    fast.step(Q, None, 0.01)
    plain.step(Q, None, 0.01)
    for dt, xdot in ticks:
        xdot = np.array(xdot)
        seen.append(xdot)
        u = fast.step(Q, xdot, dt)
        w = plain.step(Q, xdot, dt)
        lo, hi = np.min(seen, axis=0), np.max(seen, axis=0)
        assert np.all(fast.v_F >= lo - 1e-12) and np.all(fast.v_F <= hi + 1e-12)
        assert np.all(np.isfinite(u)) and np.abs(u).max() < 100.0
        np.testing.assert_allclose(u, w, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(fast.v_F, plain.v_F, rtol=1e-12, atol=1e-12)


def test_bare_and_guarded_cap_a_late_tick_the_same_way():
    """One rule: a late tick that the guard lets through updates v_F as the bare follower does."""
    over = {"guard.max_dt_factor": 100.0}
    s = pf.load_config(PAPER, over)
    guarded, alone = s.controller, bare(**over)
    guarded.reset()
    for g in (guarded, alone):
        g.step(Q, None, 0.01)
        g.step(Q, XDOT, 0.01)
    u = guarded.step(Q, 2 * XDOT, 0.5)  # α·dt = 5: capped
    w = alone.step(Q, 2 * XDOT, 0.5)
    np.testing.assert_array_equal(guarded.v_F, alone.v_F)
    np.testing.assert_allclose(guarded.v_F, 2 * XDOT, rtol=0, atol=1e-15)
    np.testing.assert_allclose(u, w, rtol=1e-12, atol=1e-15)  # floats or NumPy: to rounding


MASKED = [
    ("q masked", (np.ma.array(Q, mask=[False, True, False]), XDOT), "q must be 3 finite numbers"),
    ("q masked, nothing masked", (np.ma.array(Q), XDOT), "q must be 3 finite numbers"),
    ("xdot masked", (Q, np.ma.array(XDOT, mask=[True, False])), "xdot must be 2 finite numbers"),
    ("q with a boolean", ([True, -2.5, 0.6], XDOT), "q must be 3 finite numbers"),
    ("xdot with a numpy boolean", (Q, (np.bool_(True), 0.0)), "xdot must be 2 finite numbers"),
]  # fmt: skip


@pytest.mark.parametrize("ftype", FOLLOWERS)
@pytest.mark.parametrize(("q", "xdot", "text"), [c[1] + (c[2],) for c in MASKED],
                         ids=[c[0] for c in MASKED])  # fmt: skip
def test_masked_arrays_and_booleans_among_numbers_are_refused(ftype, q, xdot, text):
    """Issue 19.15: ``np.asarray`` drops a mask and reads True as 1.0; neither is a reading."""
    f = bare(ftype)
    f.set_target(np.array([0.5, 0.5]))
    f.step(Q, XDOT, 0.01)
    before = f.v_F.copy()
    with pytest.raises(pf.MeasurementError, match=text):
        f.step(q, xdot, 0.01)
    np.testing.assert_array_equal(f.v_F, before)


HUGE = 1.7e308
FINITE = st.floats(allow_nan=False, allow_infinity=False)


@pytest.mark.parametrize("fast", [True, False], ids=["compiled", "reference"])
@pytest.mark.parametrize("ftype", ["intent-filter", "synergy-only"])
def test_the_issue_s_huge_xdot_gives_a_finite_command_or_a_refused_tick(ftype, fast):
    """ẋ = [1.7e308, 1.7e308] (and with signs mixed): before, NaN then −inf."""
    for signs in ((1, 1), (1, -1), (-1, -1)):
        f = bare(ftype, fast=fast)
        f.step(Q, None, 0.01)
        refused = 0
        for _ in range(80):
            before = f.v_F.copy()
            try:
                u = f.step(Q, np.array(signs) * HUGE, 0.01)
            except pf.MeasurementError as exc:
                assert "beyond the float range" in str(exc)
                np.testing.assert_array_equal(f.v_F, before)
                refused += 1
                continue
            assert np.all(np.isfinite(u))
            assert np.all(np.isfinite(f.v_F))
        assert refused > 0  # the estimate grows to ẋ; its command leaves the float range
        assert np.all(np.isfinite(f.step(Q, XDOT, 0.01)))  # and the follower goes on


@pytest.mark.parametrize("fast", [True, False], ids=["compiled", "reference"])
@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(FINITE, FINITE, st.floats(1e-300, 1e300)), min_size=1, max_size=20))
def test_any_finite_input_gives_a_finite_command_or_a_refused_tick(fast, ticks):
    """The bounded command holds for every finite input, bare (no guard to bound ‖ẋ‖)."""
    f = PAIR[0] if fast else PAIR[1]
    f.reset()
    f.step(Q, None, 0.01)
    for x0, x1, dt in ticks:
        before = f.v_F.copy()
        try:
            u = f.step(Q, np.array([x0, x1]), dt)
        except pf.MeasurementError as exc:
            assert "beyond the float range" in str(exc)
            np.testing.assert_array_equal(f.v_F, before)
            continue
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(f.v_F))


def test_a_linear_synergy_at_a_tick_of_1e_320_s_refuses_instead_of_inf():
    f = bare("linear-synergy")
    f.step(Q, None, 0.01)
    with pytest.raises(pf.MeasurementError, match="beyond the float range"):
        f.step(Q + np.array([0.0, 0.1, 0.0]), XDOT, 1e-320)  # 0.1 rad / 1e-320 s: inf
    u = f.step(Q + np.array([0.0, 0.1, 0.0]), XDOT, 0.01)  # the refused tick left no trace
    np.testing.assert_allclose(u, [0.1 / 0.01], rtol=1e-12)
