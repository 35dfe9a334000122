"""An explicit null means "use the default" for an optional key, "missing" for a required one."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DELETE, PAPER_1D, PAPER_3LINK, read_config, set_key, write_config

import pinfollow as pf
from pinfollow.config import dump_config

#: Optional keys: null must give the same scenario as leaving the key out.
OPTIONAL_KEYS = [
    "model.package_dirs",
    "model.locked",
    "model.free_flyer",
    "model.base_placement",
    "model.attach",
    "task.axes",
    "posture",
    "posture.reference",
    "posture.gains",
    "weights",
    "leader",
    "leader.type",
    "leader.assumes",
    "leader.weights",
    "follower.type",
    "follower.alpha",
    "follower.weights",
    "follower.initial_estimate",
    "simulation.duration",
    "simulation.initial",
    "simulation.damping",
    "simulation.measurement",
    "limits",
    "limits.enabled",
    "limits.position",
    "limits.velocity",
    "limits.margin",
    "limits.saturation",
    "guard",
    "guard.enabled",
    "guard.max_consecutive_faults",
    "guard.max_dt_factor",
    "guard.range_tolerance",
    "guard.max_task_speed",
    "guard.task_speed_factor",
    "guard.singular_threshold",
    "guard.stall_window",
]

#: Required keys: null must say "missing".
REQUIRED_KEYS = [
    "model",
    "model.urdf",
    "partition",
    "partition.leader",
    "partition.follower",
    "task",
    "task.frame",
    "task.gain",
    "task.targets",
    "task.target_duration",
    "follower",
    "simulation",
    "simulation.dt",
]


def outcome(cfg: dict) -> str:
    """The resolved config, or the error (a default may not fit the rest of the config)."""
    try:
        return dump_config(pf.build_scenario(cfg, base_dir=PAPER_3LINK.parent).config)
    except pf.ConfigError as exc:
        return f"error: {exc}"


@pytest.mark.parametrize("key", OPTIONAL_KEYS)
def test_null_optional_key_is_its_default(key):
    cfg = read_config(PAPER_3LINK)
    with_null = outcome(set_key(cfg, key, None))
    assert with_null == outcome(set_key(cfg, key, DELETE))
    assert "got nothing" not in with_null


@pytest.mark.parametrize("key", REQUIRED_KEYS)
def test_null_required_key_is_missing(key):
    cfg = set_key(read_config(PAPER_3LINK), key, None)
    with pytest.raises(pf.ConfigError) as info:
        pf.build_scenario(cfg)
    assert info.value.key == key
    assert "missing" in str(info.value)
    assert "got nothing" not in str(info.value)


@pytest.mark.parametrize(
    ("key", "default"),
    [
        ("simulation.damping.threshold", "threshold"),
        ("simulation.damping.max", "max"),
    ],
)
def test_null_damping_keys_are_their_defaults(key, default):
    s = pf.build_scenario(set_key(read_config(PAPER_3LINK), key, None))
    baseline = pf.build_scenario(read_config(PAPER_3LINK))
    assert s.config["simulation"]["damping"] == baseline.config["simulation"]["damping"]


def test_empty_duration_in_yaml_is_the_default(tmp_path):
    """``duration:`` with nothing after it: number of targets × target_duration."""
    cfg = set_key(read_config(PAPER_3LINK), "simulation.duration", DELETE)
    path = write_config(tmp_path, cfg)
    text = path.read_text().replace("simulation:\n", "simulation:\n  duration:\n", 1)
    path.write_text(text)
    assert "duration:\n" in path.read_text()
    s = pf.load_config(path)
    assert s.duration == len(s.targets) * s.target_duration


def test_null_alpha_is_the_default_alpha():
    s = pf.load_config(PAPER_3LINK, {"follower.alpha": None, "simulation.duration": 0.1})
    assert s.config["follower"]["alpha"] == 10.0
    assert s.follower.alpha == 10.0


def test_empty_set_value_is_the_default():
    s = pf.load_config(PAPER_1D, ["simulation.duration=", "follower.alpha="])
    base = pf.load_config(PAPER_1D, {"simulation.duration": None})
    assert s.duration == base.duration
    assert s.follower.alpha == 10.0


def test_null_measurement_keys_are_their_defaults():
    over = {"simulation.measurement": {"noise": 0.01, "bias": None, "seed": None, "delay": None}}
    s = pf.load_config(PAPER_1D, over)
    ref = pf.load_config(PAPER_1D, {"simulation.measurement": {"noise": 0.01}})
    s.measurement.reset()
    ref.measurement.reset()
    rng = np.random.default_rng(0)
    for _ in range(5):
        xdot = rng.normal(size=s.task.dim)
        np.testing.assert_array_equal(s.measurement.observe(xdot), ref.measurement.observe(xdot))


def test_null_participant_keys_are_their_defaults():
    over = {"leader.type": "simulated-human", "leader.participant": {"delay": None, "seed": None}}
    s = pf.load_config(PAPER_3LINK, over)
    ref = pf.load_config(PAPER_3LINK, {"leader.type": "simulated-human"})
    assert s.config["leader"]["participant"] == ref.config["leader"]["participant"]


def test_null_recording_is_missing():
    with pytest.raises(pf.ConfigError, match="missing key") as info:
        pf.load_config(PAPER_3LINK, {"leader.type": "recorded", "leader.recording": None})
    assert info.value.key == "leader.recording"
