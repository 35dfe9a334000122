"""The marker set: validation with the key that is wrong, round trip through a mapping."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from mocap_cases import ARM_SET, Y_UP, marker_set

from pinfollow import ConfigError
from pinfollow.mocap import Marker, MarkerSet


def test_a_set_round_trips_through_its_mapping():
    markers = MarkerSet(
        (Marker("HIP", "trunk", (0.05, -0.1, 0.08), 2.0), Marker("WRIST", "forearm")), Y_UP
    )
    back = MarkerSet.from_mapping(markers.to_mapping())
    assert back.names == ("HIP", "WRIST") and back.uncalibrated == ("WRIST",)
    assert back.marker("HIP") == markers.marker("HIP")
    np.testing.assert_allclose(back.world.homogeneous, Y_UP.homogeneous, atol=1e-12)
    assert markers.to_mapping()["set"]["WRIST"] == {"frame": "forearm"}


def test_lab_points_are_placed_in_the_world():
    markers = marker_set(ARM_SET, Y_UP)
    up_in_lab = np.array([0.0, 1.0, 0.0])  # Motive's y is up
    world = markers.lab_to_world(up_in_lab) - markers.lab_to_world(np.zeros(3))
    np.testing.assert_allclose(world, [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(markers.lab_to_world(np.zeros(3)), Y_UP.translation)


@pytest.mark.parametrize(
    "section, key, problem",
    [
        (
            {"set": {"HIP": {"frame": "trunk", "at": [0, 0]}}},
            "markers.set.HIP.at",
            "3 finite numbers [m], got [0, 0]",
        ),
        (
            {"set": {"HIP": {"frame": "trunk", "at": [0, 0, "x"]}}},
            "markers.set.HIP.at",
            "3 finite numbers",
        ),
        (
            {"set": {"HIP": {"frame": "trunk", "at": [0, 0, float("nan")]}}},
            "markers.set.HIP.at",
            "finite",
        ),
        (
            {"set": {"HIP": {"frame": "trunk", "weight": 0}}},
            "markers.set.HIP.weight",
            "positive number",
        ),
        (
            {"set": {"HIP": {"frame": "trunk", "wieght": 1}}},
            "markers.set.HIP",
            "unknown key(s) wieght",
        ),
        ({"set": {"HIP": {"at": [0, 0, 0]}}}, "markers.set.HIP.frame", "missing"),
        ({"set": {"HIP": [0, 0, 0]}}, "markers.set.HIP", "expected a mapping"),
        ({"set": {}}, "markers.set", "expected a mapping of marker names"),
        ({"set": {"HIP": {"frame": "trunk"}}, "word": {}}, "markers", "unknown key(s) word"),
        (
            {"set": {"HIP": {"frame": "trunk"}}, "world": {"rpy": [0, 0]}},
            "markers.world.rpy",
            "3 finite numbers [rad]",
        ),
        (
            {"set": {"HIP": {"frame": "trunk"}}, "world": {"xyz": [0, 0, 1], "up": "y"}},
            "markers.world",
            "unknown key(s) up",
        ),
    ],
)
def test_bad_sections_name_the_file_and_key(section, key, problem):
    with pytest.raises(ConfigError) as err:
        MarkerSet.from_mapping(section, file="lab.yaml")
    assert err.value.key == key and err.value.file == "lab.yaml"
    assert problem in err.value.problem
    assert str(err.value).startswith(f"lab.yaml: {key}: ")


def test_names_are_unique_and_the_world_a_rotation():
    with pytest.raises(ConfigError, match="named twice"):
        MarkerSet((Marker("A", "trunk"), Marker("A", "forearm")))
    skew = pin.SE3(np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(ConfigError, match="not a rotation"):
        MarkerSet((Marker("A", "trunk"),), skew)
    with pytest.raises(ConfigError, match="no marker 'B' in the set; it has A"):
        MarkerSet((Marker("A", "trunk"),)).marker("B")
