"""YAML configs: every user error is a ConfigError naming the file and the dotted key."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from cases import ERROR_CASES
from conftest import DELETE, PAPER_1D, PAPER_3LINK, read_config, set_key, write_config
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinfollow as pf
from pinfollow.config import apply_overrides


def case_file(tmp_path, key, value):
    return write_config(tmp_path, set_key(read_config(PAPER_3LINK), key, value))


@pytest.mark.parametrize(
    ("key", "value", "err_key", "text"),
    [c[1:] for c in ERROR_CASES],
    ids=[c[0] for c in ERROR_CASES],
)
def test_config_error_names_file_and_key(tmp_path, key, value, err_key, text):
    path = case_file(tmp_path, key, value)
    with pytest.raises(pf.ConfigError) as info:
        pf.load_config(path)
    err = info.value
    assert err.file == str(path)
    assert err.key == err_key
    msg = str(err)
    assert str(path) in msg and err_key in msg
    assert text in msg


def test_error_without_file_names_the_key():
    cfg = set_key(read_config(PAPER_3LINK), "follower.alpha", -1)
    with pytest.raises(pf.ConfigError) as info:
        pf.build_scenario(cfg)
    assert info.value.file is None and info.value.key == "follower.alpha"


def test_missing_config_file(tmp_path):
    path = tmp_path / "absent.yaml"
    with pytest.raises(pf.ConfigError, match="absent.yaml.*not found") as info:
        pf.load_config(path)
    assert info.value.file == str(path)


@pytest.mark.parametrize(
    ("text", "match"),
    [("model: [1, 2\n", "not valid YAML.*line"), ("- a\n- b\n", "mapping"), ("", "mapping")],
)
def test_malformed_yaml(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(pf.ConfigError, match=match) as info:
        pf.load_config(path)
    assert info.value.file == str(path)


def test_urdf_rejected_by_pinocchio_names_the_file(tmp_path):
    urdf = tmp_path / "broken.urdf"
    urdf.write_text('<robot name="x"><link name="a">')
    path = case_file(tmp_path, "model.urdf", "broken.urdf")  # relative to the config
    with pytest.raises(pf.ConfigError) as info:
        pf.load_config(path)
    assert info.value.key == "model.urdf"
    assert str(urdf) in str(info.value) and str(path) in str(info.value)


def test_urdf_path_is_relative_to_the_config(tmp_path):
    (tmp_path / "sub").mkdir()
    urdf = tmp_path / "arm.urdf"
    urdf.write_text((PAPER_3LINK.parent / "../urdf/sagittal_arm.urdf").read_text())
    cfg = set_key(read_config(PAPER_3LINK), "model.urdf", "../arm.urdf")
    path = write_config(tmp_path / "sub", cfg)
    s = pf.load_config(path)
    assert s.robot.urdf_path == urdf.resolve()


def test_overrides():
    s = pf.load_config(PAPER_3LINK, {"follower.alpha": 20, "simulation.duration": 1.0})
    assert s.follower.alpha == 20.0 and s.n_steps == 100
    s = pf.load_config(PAPER_3LINK, ["follower.alpha=30", "task.targets=[[0.4, 0.6]]"])
    assert s.follower.alpha == 30.0
    np.testing.assert_array_equal(s.targets, [[0.4, 0.6]])
    with pytest.raises(pf.ConfigError, match="KEY=VALUE") as info:
        pf.load_config(PAPER_3LINK, ["follower.alpha"])
    assert info.value.file == str(PAPER_3LINK)
    with pytest.raises(pf.ConfigError, match="not a section"):
        pf.load_config(PAPER_3LINK, ["follower.alpha.x=1"])
    with pytest.raises(pf.ConfigError, match="dotted key"):
        pf.load_config(PAPER_3LINK, ["follower..alpha=1"])
    with pytest.raises(pf.ConfigError) as info:
        pf.load_config(PAPER_3LINK, ["follower.alfa=1"])
    assert info.value.key == "follower.alfa"


def test_apply_overrides_does_not_touch_the_input():
    cfg = {"follower": {"alpha": 1.0}}
    out = apply_overrides(cfg, {"follower.alpha": 2.0, "simulation.dt": 0.1})
    assert cfg == {"follower": {"alpha": 1.0}}
    assert out == {"follower": {"alpha": 2.0}, "simulation": {"dt": 0.1}}


def test_paper_configs_hold_the_paper_settings():
    s = pf.load_config(PAPER_3LINK)
    np.testing.assert_allclose(s.q0, [0.0, -7 * np.pi / 8, np.pi / 6], atol=1e-12)
    np.testing.assert_array_equal(s.targets, [[0.5, 0.5]])
    assert s.dt == 0.01 and s.leader.gain == 0.1
    np.testing.assert_array_equal(s.posture.gains, [2.0, 0.0, 0.0])
    np.testing.assert_array_equal(s.follower.inverse.weights, [1.0, 0.1, 0.5])
    np.testing.assert_array_equal(s.leader.inverse.weights, [1.0, 0.1, 0.5])
    s = pf.load_config(PAPER_1D)
    np.testing.assert_allclose(s.q0, [0.5, 0.1])
    np.testing.assert_array_equal(s.targets, [[1.0]])
    assert s.leader.gain == 1.2
    np.testing.assert_array_equal(s.posture.gains, [1.0, 0.0])
    np.testing.assert_array_equal(s.follower.v_F, [0.0])


def test_leader_and_follower_weights_override_the_common_ones():
    s = pf.load_config(
        PAPER_3LINK, {"leader.weights": {"elbow": 0.1}, "follower.weights": {"elbow": 2.0}}
    )
    np.testing.assert_array_equal(s.leader.inverse.weights, [1.0, 0.1, 0.1])
    np.testing.assert_array_equal(s.follower.inverse.weights, [1.0, 0.1, 2.0])


def test_infinite_weight_from_yaml(tmp_path):
    path = tmp_path / "inf.yaml"
    text = PAPER_1D.read_text().replace("q_F: 0.5}", "q_F: .inf}")
    path.write_text(text.replace("../urdf/", str(PAPER_1D.parent.parent / "urdf") + "/"))
    s = pf.load_config(path)
    assert np.isinf(s.follower.inverse.weights[1])


def test_resolved_config_reloads_to_the_same_scenario(tmp_path):
    s = pf.load_config(PAPER_3LINK, {"follower.alpha": 15})
    path = tmp_path / "resolved.yaml"
    path.write_text(pf.config.dump_config(s.config))
    s2 = pf.load_config(path)
    assert s2.follower.alpha == 15.0
    np.testing.assert_array_equal(s2.q0, s.q0)
    np.testing.assert_array_equal(s2.targets, s.targets)


def test_multiple_targets_in_sequence():
    cfg = read_config(PAPER_3LINK)
    cfg = set_key(cfg, "task.targets", [[0.5, 0.5], [0.3, 0.6]])
    cfg = set_key(cfg, "task.target_duration", 0.5)
    cfg = set_key(cfg, "task.gain", 1.0)
    s = pf.build_scenario(set_key(cfg, "simulation.duration", DELETE))
    assert s.duration == 1.0
    traj = pf.simulate(s)
    np.testing.assert_array_equal(traj.x_d[:50], [[0.5, 0.5]] * 50)
    np.testing.assert_array_equal(traj.x_d[50:], [[0.3, 0.6]] * 51)
    assert traj.metrics()["time_to_reach"] > 0


@pytest.mark.parametrize(
    ("over", "match"),
    [
        ({"follower.alpha": 0.05}, "alpha > gamma"),
        ({"follower.alpha": 1.5}, "alpha > K"),
    ],
)
def test_warning_not_failure_on_the_sufficient_condition(over, match):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = pf.load_config(PAPER_3LINK, {**over, "simulation.duration": 0.05})
    assert any(
        issubclass(w.category, pf.PinfollowWarning) and match in str(w.message) for w in caught
    )
    assert len(pf.simulate(s)) == 6


def test_no_warning_for_the_paper_configs():
    with warnings.catch_warnings():
        warnings.simplefilter("error", pf.PinfollowWarning)
        pf.load_config(PAPER_3LINK)
        pf.load_config(PAPER_1D)


# --- property: random overrides fail only with PinfollowError ---------------------------

KEYS = [
    "model.urdf",
    "model.free_flyer",
    "model.locked",
    "model.package_dirs",
    "partition.leader",
    "partition.follower",
    "task.frame",
    "task.axes",
    "task.gain",
    "task.targets",
    "task.target_duration",
    "posture.reference",
    "posture.gains",
    "posture",
    "weights",
    "weights.elbow",
    "leader.type",
    "leader.assumes",
    "leader.weights",
    "follower.type",
    "follower.alpha",
    "follower.weights",
    "follower.synergy",
    "follower.initial_estimate",
    "simulation.dt",
    "simulation.duration",
    "simulation.initial",
    "simulation.initial.hip",
    "simulation.damping",
    "simulation",
    "task",
    "name",
    "extra",
]
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5),
    st.floats(allow_nan=True),
    st.sampled_from(
        [
            "hip",
            "elbow",
            "hand",
            "x",
            "inf",
            "",
            "intent-filter",
            "centralized",
            "linear-synergy",
            "aware",
            "fixed",
        ]
    ),
    st.text(max_size=5),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3),
        st.dictionaries(
            st.sampled_from(["hip", "shoulder", "elbow", "x", "threshold", "max"]),
            inner,
            max_size=3,
        ),
    ),
    max_leaves=6,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(KEYS), values, min_size=1, max_size=3))
def test_random_overrides_raise_only_pinfollow_errors(over):
    cfg = read_config(PAPER_3LINK)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            cfg2 = apply_overrides(cfg, over)
            s = pf.build_scenario(cfg2, base_dir=PAPER_3LINK.parent)
        except pf.PinfollowError:
            return
    assert s.n_steps >= 1


@settings(max_examples=80, deadline=None)
@given(st.text(max_size=40))
def test_random_yaml_text_raises_only_config_errors(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("y") / "c.yaml"
    try:
        path.write_text(text)
    except UnicodeEncodeError:
        return
    with pytest.raises(pf.PinfollowError):  # a random text is never a whole config
        pf.load_config(path)


def test_joints_in_both_lists_are_named_at_the_follower():
    cfg = read_config(PAPER_3LINK)
    cfg = set_key(cfg, "partition.leader", ["hip", "shoulder", "elbow"])
    cfg = set_key(cfg, "partition.follower", ["elbow", "shoulder"])
    with pytest.raises(pf.ConfigError) as info:
        pf.build_scenario(cfg)
    assert info.value.key == "partition.follower"
    assert "joints 'elbow', 'shoulder' are in both lists" in str(info.value)
    assert "also leader joints" in str(info.value)
