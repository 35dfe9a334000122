"""The kernels' packed buffers: one named layout per plan, and the kernels read it.

numba does not bounds-check, so a wrong offset would read the neighbouring field
silently; here every field is found where the layout says, and the buffers' headers hold
the starts the kernels read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pinfollow as pf
from pinfollow.fast import kernels

ROOT = Path(__file__).resolve().parents[2]


def covers(layout: kernels.Layout) -> bool:
    """The fields lie one after the other, without gap or overlap, over the whole buffer."""
    at = 0
    for name in layout.names:
        sl = layout.slice(name)
        if sl.start != at or sl.stop - sl.start != layout.size(name):
            return False
        at = sl.stop
    return at == layout.total


@pytest.mark.parametrize(("m", "n", "k"), [(1, 2, 1), (2, 3, 1), (3, 9, 4), (3, 1, 0)])
def test_the_layouts_cover_their_buffers_and_put_the_header_first(m, n, k):
    for floats, ints, fhead, ihead in (
        (*kernels.tick_layout(m, n, k), kernels.TICK_FLOAT_HEADER, kernels.TICK_INT_HEADER),
        (*kernels.guard_layout(m, n, k), kernels.GUARD_FLOAT_HEADER, kernels.GUARD_INT_HEADER),
    ):
        assert covers(floats) and covers(ints)
        for layout, head in ((floats, fhead), (ints, ihead)):
            assert [layout.start(h) for h in head] == list(range(len(head)))
            assert all(layout.size(h) == 1 for h in head)
        # every array field has its start in the int header, under "@name"
        arrays = [f for f in floats.names if f not in fhead] + [
            f for f in ints.names if f not in ihead
        ]
        assert sorted(f"@{a}" for a in arrays) == sorted(h for h in ihead if h.startswith("@"))


def test_the_kernels_constants_name_the_header_positions():
    f, i = kernels.tick_layout(2, 3, 1)
    assert (kernels.F_ALPHA, kernels.F_SIGMA, kernels.F_LAMBDA2) == (
        f.start("alpha"), f.start("sigma"), f.start("lambda2"))  # fmt: skip
    assert (kernels.I_M, kernels.I_N, kernels.I_ROWS, kernels.I_INV_W, kernels.I_HAT) == (
        i.start("m"), i.start("n"), i.start("@rows"), i.start("@inv_w"), i.start("@hat"))  # fmt: skip
    gf, gi = kernels.guard_layout(2, 3, 1)
    assert (kernels.G_LIMIT_DT, kernels.G_SINGULAR) == (gf.start("limit_dt"), gf.start("singular"))
    assert (kernels.GI_NF, kernels.GI_LO, kernels.GI_A, kernels.GI_TAKE) == (
        gi.start("nf"), gi.start("@lo"), gi.start("@A"), gi.start("@take"))  # fmt: skip


def test_packing_refuses_unknown_fields_and_wrong_sizes():
    layout = kernels.Layout([("a", 1), ("b", 3)])
    np.testing.assert_array_equal(layout.pack({"b": [1, 2, 3]}, float), [0, 1, 2, 3])
    with pytest.raises(ValueError, match="no field 'c'"):
        layout.pack({"c": 1}, float)
    with pytest.raises(ValueError, match="'b' has 3 entries, got 2"):
        layout.pack({"b": [1, 2]}, float)
    with pytest.raises(ValueError, match="repeated"):
        kernels.Layout([("a", 1), ("a", 2)])


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
def test_a_follower_plan_holds_its_arrays_where_the_kernel_reads_them():
    s = pf.load_config(ROOT / "configs" / "sagittal_reach.yaml")
    plan = s.follower.compiled
    f, i = plan.floats, plan.ints
    fb, ib = plan.fbuf, plan.ibuf
    inverse = s.follower.inverse
    part = s.partition
    # read as the kernels read: the start from the int header, the size from the sizes
    n, m = int(ib[kernels.I_N]), int(ib[kernels.I_M])
    assert (m, n) == (s.task.dim, part.n_active)
    np.testing.assert_array_equal(
        fb[ib[kernels.I_INV_W] : ib[kernels.I_INV_W] + n], 1 / inverse.weights
    )
    np.testing.assert_array_equal(
        fb[ib[kernels.I_GAINS] : ib[kernels.I_GAINS] + n], s.posture.gains[part.active_idx]
    )
    np.testing.assert_array_equal(
        ib[ib[kernels.I_ROWS] : ib[kernels.I_ROWS] + m], s.task.axis_index
    )
    np.testing.assert_array_equal(ib[ib[kernels.I_COLS] : ib[kernels.I_COLS] + n], part.active_idx)
    assert fb[kernels.F_ALPHA] == s.follower.alpha
    assert fb[f.slice("inv_w")].tolist() == (1 / inverse.weights).tolist()
    assert ib.size == i.total and fb.size == f.total


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
def test_the_guard_plan_holds_its_arrays_where_the_kernels_read_them():
    s = pf.load_config(ROOT / "configs" / "sagittal_reach.yaml", {"limits.velocity.elbow": 0.7})
    g = s.controller
    plan = g.compiled
    gf, gi = plan.gf, plan.gi
    nf = int(gi[kernels.GI_NF])
    vel = gf[gi[kernels.GI_VEL] : gi[kernels.GI_VEL] + nf]
    np.testing.assert_array_equal(vel, g.limits.velocity)
    np.testing.assert_array_equal(gf[plan.floats.slice("vel")], [0.7])
    take = gi[gi[kernels.GI_TAKE] : gi[kernels.GI_TAKE] + nf]
    np.testing.assert_array_equal(take, g.limits.q_index)
    assert gf[kernels.G_LIMIT_DT] == g.settings.max_dt_factor * g.settings.nominal_dt
    # the per-tick bounds the kernel writes are the plain ones
    q = s.q0.copy()
    data = s.robot.model.createData()
    J6 = pin.computeFrameJacobian(s.robot.model, data, q, s.task.frame_id, pin.LOCAL_WORLD_ALIGNED)
    rec = np.zeros(len(g.diagnostic_names))
    assert kernels.guard_measure(J6, q, np.zeros(2), 0.02, gf, gi, rec) & kernels.GUARD_STATUS == 0
    lo, hi = g.limits.velocity_bounds(q, max(g.settings.nominal_dt, 0.02))
    np.testing.assert_array_equal(gf[plan.floats.slice("lo")], lo)
    np.testing.assert_array_equal(gf[plan.floats.slice("hi")], hi)
