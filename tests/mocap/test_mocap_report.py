"""What ``pinfollow ik`` writes besides the angles: the thinned residual plot, refused C3D."""

from __future__ import annotations

import numpy as np
import pytest

from pinfollow.errors import PinfollowError
from pinfollow.mocap import MarkerTrial
from pinfollow.mocap.report import binned_max
from pinfollow.mocap.writers import C3D_MAX_FRAMES, write_c3d


def test_the_thinned_plot_keeps_every_peak():
    rng = np.random.default_rng(3)
    t = np.arange(10_001) / 200.0
    values = rng.random((t.size, 3))
    values[1234, 0] = 7.0  # a spike
    values[5000:5100, 1] = np.nan  # a gap longer than a bin
    tb, vb = binned_max(t, values, bins=100)
    assert tb.shape == (100,) and vb.shape == (100, 3)
    edges = np.linspace(0, t.size, 101).astype(int)
    np.testing.assert_array_equal(tb, t[edges[:-1]])
    for k in range(100):  # each bin's largest finite value, recomputed bin by bin
        chunk = values[edges[k] : edges[k + 1]]
        for c in range(3):
            finite = chunk[:, c][~np.isnan(chunk[:, c])]
            assert (vb[k, c] == finite.max()) if finite.size else np.isnan(vb[k, c])
    assert vb[:, 0].max() == 7.0 and np.isnan(vb[:, 1]).any()
    same_t, same = binned_max(t[:50], values[:50], bins=100)  # short: unchanged
    np.testing.assert_array_equal(same_t, t[:50])
    np.testing.assert_array_equal(same, values[:50])


def test_a_trial_too_long_for_a_c3d_file_is_refused_not_cut(tmp_path):
    pytest.importorskip("ezc3d")
    n = C3D_MAX_FRAMES + 1
    trial = MarkerTrial(np.arange(n) / 200.0, ("A",), np.ones((n, 1, 3)))
    with pytest.raises(PinfollowError, match=r"long\.c3d: 65536 frames do not fit a C3D file"):
        write_c3d(tmp_path / "long.c3d", trial)
    assert not (tmp_path / "long.c3d").exists()
