"""The wearable-robot configs run and reach their targets; the elbow spares the trunk."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import pinfollow as pf

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
sys.path.insert(0, str(ROOT / "scripts"))

from trunk_table import TRUNK, trunk_row  # noqa: E402

WEARABLE = [
    "human_prosthetic_elbow.yaml",
    "human_prosthesis_attached.yaml",
    "human_supernumerary_arm.yaml",
    "ur5_base_leader.yaml",
]


@pytest.mark.parametrize("config", WEARABLE)
def test_intent_filter_reaches_every_target(config: str) -> None:
    scenario = pf.load_config(CONFIGS / config)
    traj = pf.simulate(scenario)
    assert traj.metrics()["final_error"] < 0.01
    # Every target, not only the last: the error at the end of each target's window.
    steps = int(round(scenario.config["task"]["target_duration"] / scenario.dt))
    for k in range(1, len(scenario.targets) + 1):
        i = min(k * steps, len(traj.t)) - 1
        err = ((traj.x[i] - traj.x_d[i]) ** 2).sum() ** 0.5
        assert err < 0.01, (config, k, err)


@pytest.mark.parametrize(
    "config", ["human_prosthetic_elbow.yaml", "human_prosthesis_attached.yaml"]
)
def test_elbow_spares_the_trunk(config: str) -> None:
    intent = trunk_row(str(CONFIGS / config), "intent-filter")
    fixed = trunk_row(str(CONFIGS / config), "fixed", "aware")
    assert fixed["final_error"] < 0.01  # the aware leader reaches with the elbow fixed...
    assert intent["trunk"] < 0.5 * fixed["trunk"]  # ...but leans at least twice as much


def test_trunk_joints_are_in_the_human_models() -> None:
    model = pf.load_config(CONFIGS / "human_prosthetic_elbow.yaml").robot.model
    assert all(model.existJointName(j) for j in TRUNK)
