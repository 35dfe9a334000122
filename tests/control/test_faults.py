"""Measurement faults in the real-time API, sensor models, and nothing lost when a run fails."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import pinfollow as pf
from pinfollow import cli
from pinfollow.control.guard import (
    FAULT_COMMAND,
    FAULT_DROPPED,
    FAULT_DT,
    FAULT_Q,
    FAULT_XDOT,
    Guard,
)
from pinfollow.fast import kernels
from pinfollow.sim.noise import MeasurementModel, estimate_noise_gain

ROOT = Path(__file__).resolve().parents[2]
PAPER_3LINK = ROOT / "configs" / "paper_3link.yaml"
DEFAULT = ROOT / "configs" / "sagittal_reach.yaml"
Q0 = np.array([0.0, -2.7, 0.5235987755982988])


HARDWARE = {"guard.max_consecutive_faults": 5, "guard.range_tolerance": 0.1}


def guard(**over):
    """A guarded follower set up as on hardware: rides out 5 faults, checks the range of q."""
    return pf.load_config(DEFAULT, {**HARDWARE, **over}).controller


def warmed(**over):
    """A guarded default follower that has seen a few good ticks (a non-zero estimate)."""
    g = guard(**over)
    g.reset()
    g.step(Q0, None, 0.02)
    for _ in range(5):
        g.step(Q0, np.array([0.1, 0.05]), 0.02)
    return g


def fault_bits(g):
    return int(g.last_record[g.diagnostic_names.index("fault")])


@pytest.mark.parametrize(
    "q, bit",
    [
        (np.array([np.nan, -2.7, 0.5]), FAULT_Q),
        (np.array([0.0, np.inf, 0.5]), FAULT_Q),
        (np.array([0.0, -2.7, 2.9]), FAULT_Q),  # elbow 0.3 rad past its 2.6 limit
    ],
)
def test_bad_q_holds_the_estimate_and_commands_zero(q, bit):
    g = warmed()
    v = g.v_F.copy()
    u = g.step(q, np.array([0.3, 0.3]), 0.02)
    np.testing.assert_array_equal(u, [0.0])
    np.testing.assert_array_equal(g.v_F, v)
    assert fault_bits(g) & bit


@pytest.mark.parametrize("dt", [0.0, -0.02, math.nan, math.inf, 0.2])
def test_bad_dt_holds_the_estimate_and_commands_zero(dt):
    g = warmed()
    v = g.v_F.copy()
    u = g.step(Q0, np.array([0.3, 0.3]), dt)
    np.testing.assert_array_equal(u, [0.0])
    np.testing.assert_array_equal(g.v_F, v)
    assert fault_bits(g) & FAULT_DT


@pytest.mark.parametrize(
    "xdot, bit",
    [
        (None, FAULT_DROPPED),
        (np.array([np.nan, 0.0]), FAULT_XDOT),
        (np.array([0.0, -np.inf]), FAULT_XDOT),
        (np.array([50.0, 0.0]), FAULT_XDOT),  # faster than the chain can move
    ],
)
def test_bad_xdot_holds_the_estimate_and_commands_from_it(xdot, bit):
    g = warmed()
    v = g.v_F.copy()
    u = g.step(Q0, xdot, 0.02)
    np.testing.assert_array_equal(g.v_F, v)
    expected = g.follower.step(Q0, None, 0.02)  # the command of the held estimate
    np.testing.assert_allclose(u, expected, atol=1e-15)
    assert np.all(np.isfinite(u)) and fault_bits(g) & bit


def test_first_tick_without_xdot_is_not_a_fault():
    g = guard()
    g.reset()
    g.step(Q0, None, 0.02)
    assert fault_bits(g) == 0


def test_consecutive_faults_raise_then_latch_until_reset():
    g = warmed(**{"guard.max_consecutive_faults": 3})
    for _ in range(3):
        g.step(Q0, None, 0.02)
    with pytest.raises(pf.MeasurementError, match=r"dropped sample.*4 faulty tick"):
        g.step(Q0, None, 0.02)
    with pytest.raises(pf.MeasurementError):  # latched: good data does not restart it
        g.step(Q0, np.zeros(2), 0.02)
    g.reset()
    g.step(Q0, None, 0.02)
    assert fault_bits(g) == 0


def test_a_good_tick_resets_the_fault_count():
    g = warmed(**{"guard.max_consecutive_faults": 1})
    for _ in range(20):
        g.step(Q0, None, 0.02)  # one fault …
        g.step(Q0, np.zeros(2), 0.02)  # … then a good tick
    assert g.summary()["dropped xdot"] == 20


def test_wrong_sizes_raise_at_once():
    g = guard()
    with pytest.raises(pf.MeasurementError, match="q must be 3 numbers"):
        g.step(np.zeros(2), None, 0.02)
    with pytest.raises(pf.MeasurementError, match="xdot must be 2 numbers"):
        g.step(Q0, np.zeros(3), 0.02)
    with pytest.raises(pf.MeasurementError, match="q must be 3 numbers"):
        g.step("not a configuration", None, 0.02)


NOT_REAL = [
    ("q of booleans", [True, False, True], None),
    ("q a boolean array", np.array([True, False, True]), None),
    ("q with a boolean among numbers", [True, -2.7, 0.5], None),
    ("q a masked array", np.ma.array(Q0, mask=[False, True, False]), None),
    ("q a masked array, nothing masked", np.ma.array(Q0), None),
    ("xdot of booleans", Q0, [True, False]),
    ("xdot a masked array", Q0, np.ma.array([0.1, 0.05], mask=[True, False])),
]


@pytest.mark.parametrize(("q", "xdot"), [c[1:] for c in NOT_REAL], ids=[c[0] for c in NOT_REAL])
@pytest.mark.parametrize("backend", ["compiled", "floats", "reference"])
def test_booleans_and_masked_arrays_are_refused_at_once_as_the_bare_follower_does(q, xdot, backend):
    """Issue 19.15: NumPy reads booleans as 0/1 and drops a mask; neither is a measurement."""
    if backend == "compiled" and not kernels.AVAILABLE:
        pytest.skip("numba is not installed")
    g0 = warmed()
    g = Guard(g0.follower, g0.settings, g0.limits, g0.observed, backend=backend)
    g.step(Q0, None, 0.02)
    g.step(Q0, np.array([0.1, 0.05]), 0.02)
    v, counts = g.v_F.copy(), g.summary()
    name = "q" if xdot is None else "xdot"
    with pytest.raises(pf.MeasurementError, match=f"{name} must be . numbers"):
        g.step(q, np.array([0.1, 0.05]) if xdot is None else xdot, 0.02)
    np.testing.assert_array_equal(g.v_F, v)
    assert g.summary() == counts  # not a fault: refused at once
    with pytest.raises(pf.MeasurementError, match=f"{name} must be . finite numbers"):
        g.follower.step(q, np.array([0.1, 0.05]) if xdot is None else xdot, 0.02)


@pytest.mark.parametrize("backend", ["compiled", "floats", "reference"])
def test_a_command_the_follower_refuses_is_a_command_fault_with_the_estimate_held(backend):
    """ẋ = [1.7e308, 1.7e308] with no bound on ‖ẋ‖: never NaN or inf, zero and held."""
    if backend == "compiled" and not kernels.AVAILABLE:
        pytest.skip("numba is not installed")
    g0 = warmed()
    g = Guard(g0.follower, g0.settings, g0.limits, None, backend=backend)  # no ẋ bound
    g.step(Q0, None, 0.02)
    g.step(Q0, np.array([0.1, 0.05]), 0.02)
    refused = 0
    for k in range(60):
        xdot = np.array([1.7e308, 1.7e308 * (-1) ** (k // 20)])
        v = g.v_F.copy()
        u = g.step(Q0, xdot, 0.02)
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(g.v_F))
        if fault_bits(g) & FAULT_COMMAND:
            refused += 1
            np.testing.assert_array_equal(u, [0.0])
            np.testing.assert_array_equal(g.v_F, v)
            assert "the follower refused the tick" in g.last_fault
            assert "beyond the float range" in g.last_fault
        if refused >= 4:
            break
        g.step(Q0, np.array([0.1, 0.05]), 0.02)  # a good tick between: the count restarts
    assert refused >= 4 and g.summary()["command"] == refused


def test_a_late_tick_cannot_make_the_estimate_overshoot():
    """α·dt is capped at 1: v_F moves at most to ẋ (eq. 6 line 3 stays a convex average)."""
    g = guard(**{"guard.max_dt_factor": 10.0})  # alpha 40, dt 0.1 -> alpha dt = 4
    g.reset()
    g.step(Q0, None, 0.02)
    g.step(Q0, np.array([0.2, -0.1]), 0.1)
    np.testing.assert_allclose(g.v_F, [0.2, -0.1])


def test_simulation_with_a_dropping_sensor_survives_isolated_drops():
    over = {**HARDWARE, "simulation.measurement": {"dropout": 0.2, "seed": 3}}
    s = pf.load_config(DEFAULT, over)
    traj = pf.simulate(s)
    assert traj.info["guard"]["dropped xdot"] > 100
    assert np.all(np.isfinite(traj.qdot))
    assert traj.metrics()["final_error"] < 0.01


def test_measurement_model_delay_bias_and_noise():
    m = MeasurementModel(2, 0.01, bias=[0.1, 0.0], delay=0.03)
    assert m.delay_steps == 3
    outs = [m.observe(np.array([k, 0.0], dtype=float)) for k in range(6)]
    np.testing.assert_allclose([o[0] for o in outs], [0.1, 0.1, 0.1, 0.1, 1.1, 2.1])
    noisy = MeasurementModel(1, 0.01, noise=0.5, seed=7)
    xs = np.array([noisy.observe(np.zeros(1))[0] for _ in range(20000)])
    assert xs.std() == pytest.approx(0.5, rel=0.03)
    noisy.reset()
    assert noisy.observe(np.zeros(1))[0] == xs[0]  # reproducible


def test_estimate_noise_matches_the_filter_formula():
    """std(v_F) = σ sqrt(αdt/(2 − αdt)) for white noise on ẋ, the follower at rest."""
    g = guard()
    g.reset()
    rng = np.random.default_rng(0)
    g.step(Q0, None, 0.02)
    vs = []
    for _ in range(20000):
        g.step(Q0, 0.01 * rng.standard_normal(2), 0.02)
        vs.append(g.v_F.copy())
    measured = np.std(np.array(vs)[1000:], axis=0)
    np.testing.assert_allclose(measured, 0.01 * estimate_noise_gain(40.0, 0.02), rtol=0.05)


# -- nothing lost -------------------------------------------------------------------------


def test_a_failing_run_carries_its_partial_trajectory():
    s = pf.load_config(
        DEFAULT,
        {"simulation.measurement": {"dropout": 0.6, "seed": 1}, "guard.max_consecutive_faults": 2},
    )
    with pytest.raises(pf.MeasurementError) as info:
        pf.simulate(s)
    partial = info.value.partial_trajectory
    k = info.value.stopped_at_step
    assert len(partial) == k > 0
    assert partial.info["status"] == "failed" and partial.info["stopped_at_step"] == k
    tolerant = {"simulation.measurement": {"dropout": 0.6, "seed": 1}}
    tolerant["guard.max_consecutive_faults"] = 1000
    full = pf.simulate(pf.load_config(DEFAULT, tolerant))
    np.testing.assert_array_equal(partial.q, full.q[:k])  # the steps done, unchanged
    np.testing.assert_array_equal(partial.extra["fault"], full.extra["fault"][:k])


def test_keyboard_interrupt_keeps_the_steps_done():
    s = pf.load_config(DEFAULT)

    def stop(k, t, q):
        if k == 50:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as info:
        pf.simulate(s, on_step=stop)
    assert len(info.value.partial_trajectory) == 50


def test_cli_writes_the_partial_run_and_where_it_stopped(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli.main(
        [
            "run",
            str(DEFAULT),
            "--out",
            str(out),
            "--no-plot",
            "--set",
            "simulation.measurement.dropout=0.6",
            "--set",
            "guard.max_consecutive_faults=2",
        ]
    )
    assert code == 2
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "failed"
    k = metrics["stopped_at_step"]
    rows = (out / "trajectory.csv").read_text().strip().splitlines()
    assert len(rows) == k + 1  # header + the k steps done
    err = capsys.readouterr().err
    assert f"run stopped at step {k}" in err and "MeasurementError" in err
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temp files left


def test_outputs_are_replaced_atomically(tmp_path, monkeypatch):
    """A write that fails halfway leaves the previous file intact and no temp file."""
    traj = pf.simulate(pf.load_config(DEFAULT, {"simulation.duration": 0.1}))
    path = tmp_path / "trajectory.csv"
    traj.write_csv(path)
    before = path.read_text()

    def broken(self):
        raise OSError("disk full")

    monkeypatch.setattr(type(traj), "table", broken)
    with pytest.raises(OSError):
        traj.write_csv(path)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.csv"]
