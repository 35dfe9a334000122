"""Bundled configs by name, from any folder, with their data inside the package.

``pinfollow run paper_3link`` / ``check NAME`` / ``configs``; the files are found through
``importlib.resources`` (the data packages ``pinfollow.configs`` and ``pinfollow.urdf``),
and every file a bundled config reads lies inside them and matches the package-data
patterns of ``pyproject.toml`` (so the wheel carries it: ``scripts/check_wheel.py`` checks
the built wheel itself in CI).
"""

from __future__ import annotations

import fnmatch
import importlib.resources
import json
from pathlib import Path

import pytest
import yaml
from conftest import CONFIGS, REPO, URDF

import pinfollow as pf
from pinfollow.cli import main
from pinfollow.models import bundled

NAMES = sorted(p.stem for p in CONFIGS.glob("*.yaml"))


def test_the_data_packages_are_the_repository_folders():
    assert bundled.configs_dir() == Path(importlib.resources.files("pinfollow.configs"))
    assert bundled.configs_dir().resolve() == CONFIGS.resolve()
    assert bundled.urdf_dir().resolve() == URDF.resolve()
    assert bundled.config_names() == NAMES and len(NAMES) >= 10


def test_configs_lists_every_bundled_config_with_its_description(capsys):
    assert main(["configs"]) == 0
    out = capsys.readouterr().out.splitlines()
    listed = [line.split()[0] for line in out[:-1]]
    assert listed == NAMES
    for name, line in zip(NAMES, out, strict=False):
        description = yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())["description"]
        assert description and line.endswith(description), (name, line)
    assert out[NAMES.index(bundled.DEFAULT_CONFIG_NAME)].split()[1] == "*"


@pytest.mark.parametrize("name", ["paper_1d", "recorded_3link", "human_prosthetic_elbow"])
def test_check_by_name_from_an_unrelated_folder(name, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["check", name]) == 0
    assert capsys.readouterr().out.startswith(f"{bundled.configs_dir() / name}.yaml: valid")


def test_run_by_name_writes_runs_name_in_the_working_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "recorded_3link.yaml", "--no-plot", "--set", "simulation.duration=1"]) == 0
    metrics = json.loads((tmp_path / "runs" / "recorded_3link" / "metrics.json").read_text())
    assert metrics["final_error"] >= 0
    # the API takes the name too
    assert pf.load_config("paper_1d").source == bundled.configs_dir() / "paper_1d.yaml"


def test_a_file_in_the_working_folder_wins_over_a_bundled_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = yaml.safe_load((CONFIGS / "paper_1d.yaml").read_text())
    cfg["model"]["urdf"] = str(URDF / "prismatic_1d.urdf")
    cfg["simulation"]["duration"] = 0.5
    (tmp_path / "paper_1d.yaml").write_text(yaml.safe_dump(cfg))
    assert pf.load_config("paper_1d.yaml").duration == 0.5
    assert bundled.resolve_config("paper_1d.yaml") == Path("paper_1d.yaml")


def test_a_name_that_is_neither_a_file_nor_bundled_lists_the_bundled_ones(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    for command in (["run", "paper3link"], ["check", "paper3link"],
                    ["sweep", "paper3link", "--grid", "follower.alpha=1", "--out", "o"],
                    ["experiment", "paper3link", "--out", "o"]):  # fmt: skip
        assert main(command) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: paper3link: config file not found, and no bundled config")
        assert "Did you mean 'paper_3link'" in err
        assert ", ".join(NAMES) in err
    assert not (tmp_path / "o").exists() and not (tmp_path / "runs").exists()
    # a checkout's path outside a checkout: the name to give instead
    assert main(["check", "configs/paper_3link.yaml"]) == 2
    err = capsys.readouterr().err
    assert "a bundled config has that name: give it as 'paper_3link'" in err


def _strings(node):
    if isinstance(node, str):
        yield node
    elif isinstance(node, dict):
        for value in node.values():
            yield from _strings(value)
    elif isinstance(node, list):
        for value in node:
            yield from _strings(value)


def test_every_file_a_bundled_config_reads_ships_in_the_package_data():
    """A file named in a bundled config (a model, a device, a recording) is package data."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    setup = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    data = setup["package-data"]
    folders = {package: REPO / folder for package, folder in setup["package-dir"].items()}
    read = set()
    for name in NAMES:
        for text in _strings(yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())):
            path = (CONFIGS / text).resolve()
            if text and path.is_file():
                read.add(path)
    assert {p.name for p in read} >= {"sagittal_arm.urdf", "recording_example.csv",
                                      "transhumeral_prosthesis.urdf", "prismatic_1d.urdf"}  # fmt: skip
    for path in read:
        owners = [pkg for pkg, folder in folders.items()
                  if pkg != "pinfollow" and path.is_relative_to(folder.resolve())]  # fmt: skip
        assert owners, f"{path} is outside the data packages"
        rel = path.relative_to(folders[owners[0]].resolve()).as_posix()
        assert any(fnmatch.fnmatch(rel, pattern) for pattern in data[owners[0]]), (path, data)
