"""The guard's common tick gives the same runs on every backend as on its reference (1e-12).

The backend is chosen once, when the guard is built (``Guard.backend``). Two backends of
the common tick are held to the ``reference`` one
(:meth:`pinfollow.control.guard.Guard.step_reference`, NumPy): ``compiled`` (numba) and
``floats`` (Python floats: a single ``pinfollow run``, an install without the ``fast``
extra).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pinfollow as pf
from pinfollow.control.backends import FusedTick
from pinfollow.control.guard import Guard
from pinfollow.control.settings import BACKENDS
from pinfollow.fast import kernels

ROOT = Path(__file__).resolve().parents[2]
NO_NUMBA = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")


@pytest.fixture(params=[pytest.param("compiled", marks=NO_NUMBA), "floats"])
def mode(request):
    """The backend under test: compiled (numba) or floats, chosen by default as configs do."""
    previous = kernels.use_compiled(request.param == "compiled")
    yield request.param
    kernels.use_compiled(previous)


SHORT = {"simulation.duration": 12.0}
RUNS = [
    ("paper_3link.yaml", SHORT),
    ("sagittal_reach.yaml", {}),
    ("ur5_base_leader.yaml", {}),
    ("human_prosthetic_elbow.yaml", {}),
    ("experiment_3link.yaml", {}),
]
# tight velocity limits: the follower saturates, with each strategy
SATURATED = [
    ("paper_3link.yaml", {**SHORT, "limits.velocity.elbow": 0.02}),
    ("sagittal_reach.yaml", {"limits.velocity.elbow": 0.2, "limits.saturation": "scale"}),
    ("sagittal_reach.yaml", {"limits.velocity.elbow": 0.2, "limits.saturation": "clamp"}),
    ("ur5_base_leader.yaml", {"limits.velocity.wrist_1_joint": 0.05}),
    ("ur5_base_leader.yaml", {"limits.velocity.wrist_2_joint": 0.05, "limits.saturation": "scale"}),
    ("human_prosthetic_elbow.yaml", {"limits.velocity.right_elbow_Z": 0.2}),
    # saturates only at 133 s of its 168 s (the slow suite; the others saturate within seconds)
    pytest.param("experiment_3link.yaml", {"limits.saturation": "clamp"}, marks=pytest.mark.slow),
]
FOLLOWERS = ["synergy-only", "nullspace-only", "centralized", "fixed"]


def close(a: np.ndarray, b: np.ndarray, tol: float = 1e-12) -> bool:
    """Equal to ``tol`` (relative above 1), NaN where the other is NaN."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    same_nan = np.isnan(a) == np.isnan(b)
    a, b = np.nan_to_num(a), np.nan_to_num(b)
    return bool(same_nan.all() and np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b))))


def with_reference_guard(scenario: pf.Scenario) -> pf.Scenario:
    """The scenario with its guard rebuilt on the reference backend."""
    g = scenario.controller
    scenario.controller = Guard(g.follower, g.settings, g.limits, g.observed, backend="reference")
    return scenario


def assert_mode(guard: Guard, mode: str) -> None:
    """The guard's common tick runs on the backend ``mode``."""
    assert isinstance(guard, Guard)
    assert guard.backend == mode
    assert (guard.compiled is not None) == (mode == "compiled")


def run_pair(config: str, overrides: dict, mode: str) -> tuple[pf.Trajectory, pf.Trajectory]:
    """The same run with the guard's common tick on ``mode`` and on the reference."""
    fast = pf.load_config(ROOT / "configs" / config, overrides)
    ref = with_reference_guard(pf.load_config(ROOT / "configs" / config, overrides))
    assert_mode(fast.controller, mode)
    assert_mode(ref.controller, "reference")
    return pf.simulate(fast), pf.simulate(ref)


def assert_same_run(a: pf.Trajectory, b: pf.Trajectory) -> None:
    """Every recorded array, every diagnostic column and the guard's counts agree."""
    for name in ("q", "qdot", "x", "xdot", "v_F"):
        assert close(getattr(a, name), getattr(b, name)), name
    assert set(a.extra) == set(b.extra)
    assert {"sigma_leader", "sigma_task", "damping", "fault", "sat.deficit"} <= set(a.extra)
    for name in a.extra:
        assert close(a.extra[name], b.extra[name]), name
    assert a.info["guard"] == b.info["guard"]


@pytest.mark.parametrize(("config", "overrides"), RUNS)
def test_runs_of_the_bundled_configs_agree(config: str, overrides: dict, mode: str) -> None:
    assert_same_run(*run_pair(config, overrides, mode))


@pytest.mark.parametrize(("config", "overrides"), SATURATED)
def test_saturated_runs_agree(config: str, overrides: dict, mode: str) -> None:
    a, b = run_pair(config, overrides, mode)
    assert a.info["guard"]["saturated"] > 0  # the saturation path was taken
    assert_same_run(a, b)


@pytest.mark.parametrize("ftype", FOLLOWERS)
def test_runs_with_other_followers_agree(ftype: str, mode: str) -> None:
    """Followers without a plan: the guard's common tick around their own step."""
    over = {"follower.type": ftype, "limits.velocity.elbow": 0.5}
    a, b = run_pair("sagittal_reach.yaml", over, mode)
    assert_same_run(a, b)


def test_run_with_a_linear_synergy_follower_agrees(mode: str) -> None:
    over = {"follower.type": "linear-synergy", "limits.velocity.right_elbow_Z": 0.2}
    assert_same_run(*run_pair("human_prosthetic_elbow.yaml", over, mode))


@NO_NUMBA
def test_the_fused_and_the_separate_tick_agree() -> None:
    """With the follower's kernel off, the guard's kernel wraps the follower's NumPy step."""
    cfg = ROOT / "configs" / "ur5_base_leader.yaml"
    over = {"limits.velocity.wrist_1_joint": 0.05}
    fused, separate = pf.load_config(cfg, over), pf.load_config(cfg, over)
    f, g = separate.follower, separate.controller
    f.compiled = None  # the follower's reference step: its plan has no kernel
    separate.controller = Guard(f, g.settings, g.limits, g.observed)
    assert separate.controller.backend == "compiled" and f.intent_plan().kernel is None
    assert isinstance(fused.controller.compiled, FusedTick)
    assert not isinstance(separate.controller.compiled, FusedTick)
    assert_same_run(pf.simulate(fused), pf.simulate(separate))


def test_near_singular_counts_agree(mode: str) -> None:
    """The leader-singularity demo: near-singular ticks counted alike."""
    a, b = run_pair("leader_singularity.yaml", {"simulation.duration": 5.0}, mode)
    assert a.info["guard"]["near_singular_leader"] > 0
    assert_same_run(a, b)


def faulty_stream(scenario: pf.Scenario, n: int, seed: int = 0):
    """Measurements near the start with NaNs, drops, bad dt, fast ẋ and wrong types mixed in."""
    rng = np.random.default_rng(seed)
    q0, m = scenario.q0, scenario.task.dim
    for k in range(n):
        q = q0 + rng.normal(scale=0.2, size=q0.size)
        xdot = rng.normal(scale=0.05, size=m)
        dt = scenario.dt
        kind = k % 15
        if kind in (2, 12):
            q[0] = np.nan
        elif kind in (4, 13):  # the second fault in a row: raises with one tolerated
            xdot = None
        elif kind == 6:
            xdot[0] = np.inf
        elif kind == 8:
            dt = 100 * scenario.dt
        elif kind == 10:
            xdot = xdot * 1e4
        elif kind == 14:
            q, xdot, dt = q.tolist(), list(xdot), np.float32(dt)  # other types: the reference
        yield q, xdot, dt


def test_faulty_streams_agree_tick_by_tick(mode: str) -> None:
    """Faults, their messages and counts, the latch: the common tick hands over exactly."""
    over = {"guard.max_consecutive_faults": 1, "limits.velocity.elbow": 0.3}
    cfg = ROOT / "configs" / "sagittal_reach.yaml"
    fast = pf.load_config(cfg, over)
    ref = with_reference_guard(pf.load_config(cfg, over))
    f, p = fast.controller, ref.controller
    assert_mode(f, mode)
    f.reset()
    p.reset()
    totals: dict[str, int] = {"raised": 0}

    def add(summary: dict[str, int]) -> None:
        for key, value in summary.items():
            totals[key] = totals.get(key, 0) + value

    for q, xdot, dt in faulty_stream(fast, 400):
        results = []
        for g in (f, p):
            try:
                results.append(("ok", g.step(q, xdot, dt)))
            except pf.MeasurementError as exc:
                results.append(("raised", str(exc)))
        (ka, a), (kb, b) = results
        assert ka == kb
        if ka == "ok":
            assert close(a, b)
        else:
            assert a == b
            add(f.summary())
            totals["raised"] += 1
            f.reset()
            p.reset()
        assert close(f.last_record, p.last_record)
        assert close(f.v_F, p.v_F)
        assert f.last_fault == p.last_fault
        assert f.summary() == p.summary()
    add(f.summary())
    assert all(
        totals[key] > 0 for key in ("saturated", "q", "xdot", "dt", "dropped xdot", "raised")
    )


@NO_NUMBA
def test_the_compiled_backend_can_be_required() -> None:
    previous = kernels.use_compiled(False)  # switched off: asked for anyway
    try:
        scenario = pf.load_config(ROOT / "configs" / "sagittal_reach.yaml")
        g = scenario.controller
        assert g.backend == "floats"
        required = Guard(g.follower, g.settings, g.limits, g.observed, backend="compiled")
    finally:
        kernels.use_compiled(previous)
    assert required.backend == "compiled" and required.compiled is not None


def test_every_backend_can_be_asked_for_by_its_one_name() -> None:
    """The names of BACKENDS, and only they; a task of m > 3 has the reference only."""
    scenario = pf.load_config(ROOT / "configs" / "sagittal_reach.yaml")
    g = scenario.controller
    for name in BACKENDS:
        if name == "compiled" and not kernels.AVAILABLE:
            continue
        assert Guard(g.follower, g.settings, g.limits, g.observed, backend=name).backend == name
    for wrong in ("plain", "numpy", "fast", ""):
        with pytest.raises(pf.PinfollowError, match="backend must be one of compiled, floats"):
            Guard(g.follower, g.settings, g.limits, g.observed, backend=wrong)


def test_free_flyer_run_agrees(tmp_path, mode: str) -> None:
    """A posture velocity from ``pin.difference`` (no fused tick): the separate path."""
    cfg = {
        "model": {"urdf": str(ROOT / "urdf" / "sagittal_arm.urdf"), "free_flyer": True},
        "partition": {"leader": ["root_joint", "hip", "shoulder"], "follower": ["elbow"]},
        "task": {"frame": "hand", "axes": ["x", "y", "z"], "gain": 1.0,
                 "targets": [[0.4, 0.0, 0.5]], "target_duration": 2.0},
        "posture": {"gains": {"root_joint": 1.0, "hip": 2.0}},
        "follower": {"type": "intent-filter", "alpha": 20.0},
        "limits": {"velocity": {"elbow": 0.001}},
        "simulation": {"dt": 0.01, "initial": {"shoulder": -2.0, "elbow": 0.5}},
    }  # fmt: skip
    fast = pf.build_scenario(cfg, base_dir=tmp_path)
    ref = with_reference_guard(pf.build_scenario(cfg, base_dir=tmp_path))
    assert_mode(fast.controller, mode)
    if mode == "compiled":
        assert fast.follower.compiled.hat_mode == kernels.HAT_GIVEN
    a, b = pf.simulate(fast), pf.simulate(ref)
    assert a.info["guard"]["saturated"] > 0
    assert_same_run(a, b)
