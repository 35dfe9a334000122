"""The compiled kernels give the same numbers as the plain NumPy code (to 1e-12)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pinfollow as pf
from pinfollow.control.guard import Guard
from pinfollow.fast import kernels

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")

CONFIGS = [
    "paper_1d.yaml",
    "paper_3link.yaml",
    "ur5_base_leader.yaml",
    "human_prosthetic_elbow.yaml",
]
FOLLOWERS = ["intent-filter", "synergy-only", "nullspace-only", "centralized"]


def close(a: np.ndarray, b: np.ndarray, tol: float = 1e-12) -> bool:
    return bool(np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b))))


def measurement_stream(scenario: pf.Scenario, n: int, seed: int = 0):
    """Configurations around the start and task velocities of a few cm/s."""
    rng = np.random.default_rng(seed)
    model = scenario.robot.model
    for _ in range(n):
        v = rng.normal(scale=0.3, size=model.nv)
        q = pin.integrate(model, scenario.q0, v)
        yield q, rng.normal(scale=0.05, size=scenario.task.dim)


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("ftype", FOLLOWERS)
def test_follower_fast_equals_plain(config: str, ftype: str) -> None:
    fast = pf.load_config(ROOT / "configs" / config, {"follower.type": ftype})
    plain = pf.load_config(ROOT / "configs" / config, {"follower.type": ftype})
    assert fast.follower.compiled is not None
    plain.follower.compiled = None  # the plain NumPy path
    target = fast.targets[0]
    if ftype == "centralized":
        fast.follower.set_target(target)
        plain.follower.set_target(target)
    xdot = None
    for q, next_xdot in measurement_stream(fast, 300):
        a = fast.follower.step(q, xdot, fast.dt)
        b = plain.follower.step(q, xdot, fast.dt)
        assert close(a, b), (a, b)
        assert close(fast.follower.v_F, plain.follower.v_F)
        xdot = next_xdot


@pytest.mark.parametrize("config", CONFIGS)
def test_leader_fast_equals_plain(config: str) -> None:
    fast = pf.load_config(ROOT / "configs" / config)
    plain = pf.load_config(ROOT / "configs" / config)
    plain.leader.compiled = None
    for q, _ in measurement_stream(fast, 200, seed=1):
        assert close(
            fast.leader.command(q, fast.targets[0], 0.0),
            plain.leader.command(q, fast.targets[0], 0.0),
        )


def test_simulation_fast_equals_plain() -> None:
    """A whole run: every recorded array agrees."""
    cfg = ROOT / "configs" / "sagittal_reach.yaml"
    fast, plain = pf.load_config(cfg), pf.load_config(cfg)
    plain.leader.compiled = None
    plain.follower.compiled = None
    g = plain.controller  # rebuilt: the guard reads the follower's plan when built
    plain.controller = Guard(plain.follower, g.settings, g.limits, g.observed)
    a, b = pf.simulate(fast), pf.simulate(plain)
    for name in ("q", "qdot", "x", "xdot", "v_F"):
        assert close(getattr(a, name), getattr(b, name), 1e-10), name


def test_lie_group_posture_is_given_to_the_kernel(tmp_path: Path) -> None:
    """A model whose posture needs pin.difference (free-flyer root): q̂̇ comes from Python."""
    cfg = {
        "model": {"urdf": str(ROOT / "urdf" / "sagittal_arm.urdf"), "free_flyer": True},
        "partition": {"leader": ["root_joint", "hip", "shoulder"], "follower": ["elbow"]},
        "task": {"frame": "hand", "axes": ["x", "y", "z"], "gain": 1.0, "targets": [[0.4, 0.0, 0.5]],
                 "target_duration": 1.0},
        "posture": {"gains": {"root_joint": 1.0, "hip": 2.0}},
        "follower": {"type": "intent-filter", "alpha": 20.0},
        "simulation": {"dt": 0.01, "initial": {"shoulder": -2.0, "elbow": 0.5}},
    }  # fmt: skip
    fast = pf.build_scenario(cfg, base_dir=tmp_path)
    plain = pf.build_scenario(cfg, base_dir=tmp_path)
    assert fast.follower.compiled.hat_mode == kernels.HAT_GIVEN
    plain.follower.compiled = None
    xdot = None
    for q, next_xdot in measurement_stream(fast, 200, seed=2):
        assert close(fast.follower.step(q, xdot, 0.01), plain.follower.step(q, xdot, 0.01))
        xdot = next_xdot


def test_damping_branch_agrees() -> None:
    """Near a singular task (arm stretched), the damped solve agrees too."""
    cfg = ROOT / "configs" / "paper_3link.yaml"
    over = {"simulation.damping.threshold": 10.0, "simulation.damping.max": 0.5}
    fast, plain = pf.load_config(cfg, over), pf.load_config(cfg, over)
    plain.follower.compiled = None
    q = np.array([0.0, 0.0, 0.0])  # upright and straight: J has rank 1
    xdot = np.array([0.1, 0.0])
    a = fast.follower.step(q, None, 0.01)
    b = plain.follower.step(q, None, 0.01)
    assert fast.follower.last_sigma < 10.0 and close(a, b)
    assert close(fast.follower.step(q, xdot, 0.01), plain.follower.step(q, xdot, 0.01))


def test_exact_singularity_without_damping_falls_back() -> None:
    """σ = 0 with damping off: the kernel declines and the plain pseudo-inverse answers."""
    cfg = ROOT / "configs" / "paper_3link.yaml"
    over = {"simulation.damping.threshold": 0.0, "simulation.damping.max": 0.0}
    fast, plain = pf.load_config(cfg, over), pf.load_config(cfg, over)
    plain.follower.compiled = None
    q = np.zeros(3)
    a, b = (
        fast.follower.step(q, np.array([0.1, 0.0]), 0.01),
        plain.follower.step(q, np.array([0.1, 0.0]), 0.01),
    )
    assert np.all(np.isfinite(a)) and close(a, b)


@pytest.mark.parametrize(
    "q, xdot, dt",
    [
        (np.array([np.nan, 0.0, 0.0]), np.zeros(2), 0.01),
        (np.array([0.0, 0.0, 0.0]), np.array([np.inf, 0.0]), 0.01),
        (np.array([0.0, -2.0, 0.5]), np.zeros(2), 0.0),
        (np.array([0.0, -2.0, 0.5]), np.zeros(2), -0.01),
        (np.array([0.0, -2.0, 0.5]), np.zeros(2), float("nan")),
    ],
)
@pytest.mark.parametrize("which", ["follower", "controller"])
def test_bad_measurement_is_refused_and_state_kept(
    q: np.ndarray, xdot: np.ndarray, dt: float, which: str
) -> None:
    s = pf.load_config(ROOT / "configs" / "paper_3link.yaml")
    agent = s.follower if which == "follower" else s.controller  # bare and guarded
    agent.step(np.array([0.0, -2.0, 0.5]), np.array([0.05, 0.02]), 0.01)
    before = agent.v_F.copy()
    with pytest.raises(pf.MeasurementError):
        agent.step(q, xdot, dt)
    assert np.array_equal(agent.v_F, before)


def test_smallest_eigenvalue_closed_forms() -> None:
    rng = np.random.default_rng(3)
    for m in (1, 2, 3):
        for _ in range(200):
            B = rng.normal(size=(m, m))
            A = B @ B.T + rng.uniform(0, 1e-3) * np.eye(m)
            assert abs(
                kernels.smallest_eigenvalue_sym(A, m) - np.linalg.eigvalsh(A)[0]
            ) < 1e-10 * max(1, np.abs(A).max())
