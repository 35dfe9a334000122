"""docs/mocap.md: its figures come from the scripts it names, its tables from the configs."""

from __future__ import annotations

import importlib.util
import json
import re

import numpy as np
import pinocchio as pin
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


def test_the_pictures_show_each_marker_where_the_ik_expects_it(tmp_path):
    """The script's markers against their frames' placements times `at`, computed here."""
    pictures = script("mocap_markers")
    for name, config in pictures.PICTURES.items():
        assert f"](mocap_markers_{name}.png)" in DOC
        assert (REPO / "docs" / f"mocap_markers_{name}.png").is_file()
        drawn = pictures.draw(config, tmp_path / f"{name}.png", name)
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        scenario = load_config(config)
        model, data = scenario.robot.model, scenario.robot.model.createData()
        pin.framesForwardKinematics(model, data, scenario.q0)
        markers = MarkerSet.from_config(scenario.config)
        for marker in markers.markers:
            world = data.oMf[model.getFrameId(marker.frame)].act(np.asarray(marker.at))
            np.testing.assert_allclose(drawn[marker.name], world, atol=1e-12)


def test_the_tables_of_the_bundled_sets_are_the_configs():
    rows = {}
    for names, frame in re.findall(r"^\| ([A-Z0-9, ]+) \| (\w+) \|", DOC, flags=re.M):
        for name in names.split(", "):
            rows[name] = frame
    configured = {}
    for config in ("experiment_3link", "human_prosthetic_elbow"):
        markers = MarkerSet.from_config(load_config(REPO / "configs" / f"{config}.yaml").config)
        configured.update({m.name: m.frame for m in markers.markers})
    assert rows == configured
