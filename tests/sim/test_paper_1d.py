"""Section III of the paper: the 1-D example, eq. 8 and eq. 9, through the whole loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import PAPER_1D, read_config, set_key

import pinfollow as pf

GAMMA, K, X_D = 1.2, 1.0, 1.0


def eq8_euler(w_leader: float, w_follower: float, alpha: float, dt: float, n: int):
    """Eq. 8 stepped with docs/method.md's explicit Euler: rows q_L, q_F, qdot_L, qdot_F, v_F.

    Each agent uses lambda = 1/(1 + w_F) from its own assumption of w_F. The follower
    commands with v_F,k, built from the velocity observed over step k-1.
    """
    lam_L = 0.0 if math.isinf(w_leader) else 1.0 / (1.0 + w_leader)
    lam_F = 0.0 if math.isinf(w_follower) else 1.0 / (1.0 + w_follower)
    qL, qF, vF = 0.5, 0.1, 0.0
    rows = []
    for _ in range(n + 1):
        vL = -GAMMA * (qL + qF - X_D)
        dqL = (1 - lam_L) * vL - lam_L * K * qL
        dqF = lam_F * vF + lam_F * K * qL
        rows.append((qL, qF, dqL, dqF, vF))
        xdot = dqL + dqF
        qL, qF = qL + dt * dqL, qF + dt * dqF
        vF = vF - dt * alpha * (vF - xdot)
    return np.array(rows)


def run_1d(w_leader, w_follower, alpha, duration=3.0, ftype="intent-filter"):
    cfg = read_config(PAPER_1D)
    cfg = set_key(cfg, "leader.weights", {"q_F": w_leader})
    cfg = set_key(cfg, "follower.weights", {"q_F": w_follower})
    cfg = set_key(cfg, "follower.alpha", alpha)
    cfg = set_key(cfg, "follower.type", ftype)
    cfg = set_key(cfg, "simulation.duration", duration)
    return pf.simulate(pf.build_scenario(cfg))


@pytest.mark.parametrize(
    ("w_leader", "w_follower", "alpha"),
    [
        (0.5, 0.5, 10.0),
        (1.0, 1.0, 2.0),
        (0.1, 0.1, 40.0),
        (2.0, 2.0, 80.0),
        (0.1, 1.0, 10.0),  # the leader and the follower disagree on w_F (fig. 2, last plot)
        (1.0, 0.1, 10.0),
        (5.0, 0.4, 25.0),
    ],
)
def test_loop_equals_eq8_euler(w_leader, w_follower, alpha):
    traj = run_1d(w_leader, w_follower, alpha)
    ref = eq8_euler(w_leader, w_follower, alpha, dt=0.01, n=300)
    assert len(traj) == 301
    np.testing.assert_allclose(traj.t, np.arange(301) * 0.01, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.q, ref[:, 0:2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.qdot, ref[:, 2:4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.v_F[:, 0], ref[:, 4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.x[:, 0], ref[:, 0] + ref[:, 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.xdot[:, 0], ref[:, 2] + ref[:, 3], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(traj.x_d[:, 0], X_D)


def test_disagreeing_weights_change_the_run():
    """Leader's and follower's own w_F are both used: swapping them changes the motion."""
    a = run_1d(0.1, 1.0, 10.0)
    b = run_1d(1.0, 0.1, 10.0)
    assert np.abs(a.q - b.q).max() > 1e-2


def test_eq9_infinite_follower_weight_follower_never_moves():
    traj = run_1d(math.inf, math.inf, 10.0)
    assert np.all(traj.qdot[:, 1] == 0.0)
    np.testing.assert_array_equal(traj.q[:, 1], 0.1)
    # the leader then does the whole task: qdot_L = v_L
    v_L = -GAMMA * (traj.x[:, 0] - X_D)
    np.testing.assert_allclose(traj.qdot[:, 0], v_L, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        traj.q, eq8_euler(math.inf, math.inf, 10.0, 0.01, 300)[:, :2], atol=1e-12
    )


def test_eq9_zero_follower_weight_follower_cancels_the_leader():
    traj = run_1d(0.0, 0.0, 10.0)
    # lambda = 1: the leader only returns to q_L = 0 and the follower cancels it on x
    np.testing.assert_allclose(traj.qdot[:, 1], -traj.qdot[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.qdot[:, 0], -K * traj.q[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.x[:, 0], 0.6, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.v_F[:, 0], 0.0, atol=1e-12)
    assert abs(traj.q[-1, 0]) < 0.5 * math.exp(-2.0)  # the leader did move


def test_zero_weight_loop_equals_eq8_euler():
    traj = run_1d(0.0, 0.3, 10.0)
    ref = eq8_euler(0.0, 0.3, 10.0, dt=0.01, n=300)
    np.testing.assert_allclose(traj.q, ref[:, 0:2], rtol=0, atol=1e-12)


def test_real_time_follower_reproduces_the_loop():
    """A hand-written hardware-style loop calling follower.step gives the loop's commands."""
    scenario = pf.load_config(PAPER_1D, {"simulation.duration": 1.0})
    traj = pf.simulate(scenario)
    f = scenario.follower
    f.reset()
    xdot = None
    for k in range(len(traj)):
        qdot_F = f.step(traj.q[k], xdot, scenario.dt)
        assert qdot_F.shape == (1,)
        assert qdot_F[0] == pytest.approx(traj.qdot[k, 1], abs=1e-14)
        assert f.v_F[0] == pytest.approx(traj.v_F[k, 0], abs=1e-14)
        xdot = traj.xdot[k]
    f.reset()
    np.testing.assert_array_equal(f.v_F, [0.0])


def test_initial_estimate_is_used():
    cfg = set_key(read_config(PAPER_1D), "follower.initial_estimate", [0.3])
    cfg = set_key(cfg, "simulation.duration", 0.02)
    traj = pf.simulate(pf.build_scenario(cfg))
    assert traj.v_F[0, 0] == pytest.approx(0.3)
    lam = 1.0 / 1.5
    assert traj.qdot[0, 1] == pytest.approx(lam * 0.3 + lam * K * 0.5, abs=1e-14)


def test_paper_1d_reaches_target():
    traj = pf.simulate(pf.load_config(PAPER_1D))
    assert traj.metrics()["final_error"] < 1e-4
