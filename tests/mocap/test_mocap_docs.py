"""docs/mocap.md: its figures come from the scripts it names, its tables from the configs."""

from __future__ import annotations

import importlib.util
import json
import re

import numpy as np
import pinocchio as pin
import pytest
import yaml
from mocap_cases import REPO

from pinfollow import load_config
from pinfollow.mocap import MarkerSet

DOC = (REPO / "docs" / "mocap.md").read_text()


def script(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_speed_table_is_bench_ik_s_saved_run_and_meets_the_targets():
    bench = script("bench_ik")
    saved = json.loads((REPO / "docs" / "bench_ik.json").read_text())
    assert bench.report(saved) in DOC
    assert "python scripts/bench_ik.py --save docs/bench_ik.json" in DOC
    for name, (_, target) in bench.MODELS.items():
        figures = saved["models"][name]
        assert figures["target_us"] == target
        assert figures["frame"]["median_us"] <= target and figures["trial"]["median_us"] <= target
        assert figures["long"]["frames"] == 120_000 and figures["command"]["seconds"] < 60


#: the pictures (scripts/mocap_markers.py) whose configs need the biomech extra
NEEDS_BIOMECH = ("myo", "myo_supernumerary")


def biomech_installed() -> bool:
    return all(importlib.util.find_spec(m) is not None for m in ("mujoco", "myo_sim"))


def test_every_picture_of_the_script_is_tested():
    assert set(script("mocap_markers").PICTURES) == {"arm", "human", *NEEDS_BIOMECH}


@pytest.mark.parametrize(
    "name",
    ["arm", "human", *(pytest.param(n, marks=pytest.mark.slow) for n in NEEDS_BIOMECH)],
)
def test_the_pictures_show_each_marker_where_the_ik_expects_it(tmp_path, name):
    """The script's markers against their frames' placements times `at`, computed here."""
    if name in NEEDS_BIOMECH and not biomech_installed():
        pytest.skip("needs the biomech extra (mujoco, myo-sim)")
    config = script("mocap_markers").PICTURES[name]
    assert f"](mocap_markers_{name}.png)" in DOC
    assert (REPO / "docs" / f"mocap_markers_{name}.png").is_file()
    drawn = script("mocap_markers").draw(config, tmp_path / f"{name}.png", name)
    assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    scenario = load_config(config)
    model, data = scenario.robot.model, scenario.robot.model.createData()
    pin.framesForwardKinematics(model, data, scenario.q0)
    markers = MarkerSet.from_config(scenario.config)
    assert set(drawn) == set(markers.names)
    for marker in markers.markers:
        world = data.oMf[model.getFrameId(marker.frame)].act(np.asarray(marker.at))
        np.testing.assert_allclose(drawn[marker.name], world, atol=1e-12)


def tables() -> list[dict[str, str]]:
    """The marker tables of docs/mocap.md, in order: marker → frame."""
    out: list[dict[str, str]] = []
    previous = False
    for line in DOC.splitlines():
        row = re.match(r"^\| ([A-Z0-9_, ]+) \| (\w+) \|", line)
        if row and row.group(1) != "marker":
            if not previous:
                out.append({})
            out[-1].update({name: row.group(2) for name in row.group(1).split(", ")})
        previous = bool(row)
    return out


def config_set(config: str) -> dict[str, str]:
    """A bundled config's marker set, read as YAML (the MyoSuite models need not be installed)."""
    cfg = yaml.safe_load((REPO / "configs" / f"{config}.yaml").read_text())
    return {name: entry["frame"] for name, entry in cfg["markers"]["set"].items()}


def test_the_tables_of_the_bundled_sets_are_the_configs():
    arm, human, myo, z1 = tables()
    assert arm == config_set("experiment_3link") == config_set("paper_3link")
    assert human == config_set("human_prosthetic_elbow") == config_set("human_participant_elbow")
    assert myo == config_set("myo_prosthetic_elbow")
    assert {**myo, **z1} == config_set("myo_supernumerary_arm")
    assert not set(myo) & set(z1)


def test_the_bundled_sets_are_valid_sets():
    """The tables' source checked as `pinfollow ik` reads it (the 3-link and human models)."""
    for config in ("experiment_3link", "human_prosthetic_elbow"):
        markers = MarkerSet.from_config(load_config(REPO / "configs" / f"{config}.yaml").config)
        assert {m.name: m.frame for m in markers.markers} == config_set(config)
