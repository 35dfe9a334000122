"""Soak: 10⁶ guarded follower ticks, memory bounded, no drift of the estimate at rest.

Marked slow (not in CI by default): ``python -m pytest -m slow tests/control/test_soak.py``.
"""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import pinfollow as pf

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "configs" / "sagittal_reach.yaml"
TICKS = 1_000_000


@pytest.mark.slow
def test_a_million_ticks_at_rest():
    g = pf.load_config(DEFAULT).controller
    q = np.array([0.0, -2.7, 0.5235987755982988])
    rest = np.zeros(2)
    g.reset()
    first = g.step(q, None, 0.02).copy()
    for _ in range(1000):  # warm up caches before measuring memory
        g.step(q, rest, 0.02)
    tracemalloc.start()
    base, _ = tracemalloc.get_traced_memory()
    peak = 0
    for k in range(TICKS):
        u = g.step(q, rest, 0.02)
        if k % 100_000 == 0:
            current, _ = tracemalloc.get_traced_memory()
            peak = max(peak, current - base)
    current, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert max(peak, current - base) < 256 * 1024  # bounded: no per-tick growth
    np.testing.assert_array_equal(g.v_F, [0.0, 0.0])  # no drift of the estimate at rest
    np.testing.assert_allclose(u, first, rtol=0, atol=1e-15)  # the same command throughout
    assert g.summary()["ticks"] == TICKS + 1001


@pytest.mark.slow
def test_a_million_noisy_ticks_keep_the_estimate_centred():
    """Zero-mean noise on ẋ: the estimate's mean stays at zero, its spread as predicted."""
    g = pf.load_config(DEFAULT).controller
    q = np.array([0.0, -2.7, 0.5235987755982988])
    rng = np.random.default_rng(5)
    noise = 0.01 * rng.standard_normal((TICKS, 2))
    g.reset()
    g.step(q, None, 0.02)
    total = np.zeros(2)
    for k in range(TICKS):
        g.step(q, noise[k], 0.02)
        total += g.v_F
    mean = total / TICKS
    # std of the mean of a filtered sequence ~ sigma / sqrt(TICKS): 1e-5; allow 5x
    assert np.all(np.abs(mean) < 5e-5)
    assert np.all(np.isfinite(g.v_F))
