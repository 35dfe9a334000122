"""A resumed sweep reuses a run only when every file it reads and the code are unchanged.

The run's name hashes the bytes of its URDF, attached device URDFs, recording and a user's
modules, and the versions of Python, Pinocchio, NumPy and numba (pinfollow.batch.runinputs,
pinfollow.batch.sweep.identity). Each case edits one input between two sweeps into the same
folder and counts what is run again; the metrics after the edit are those of the edited
model computed from scratch.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest
import yaml
from conftest import CONFIGS, URDF

import pinfollow as pf
from pinfollow.batch.runinputs import pack
from pinfollow.batch.sweep import execute, identity, run_sweep
from pinfollow.cli import main
from pinfollow.errors import InputChangedError

SHORT = {"simulation.duration": 0.5}


def copy_config(folder: Path, config: Path, **files: str) -> Path:
    """``config`` copied into ``folder`` with its files (``key=source``) copied beside it."""
    folder.mkdir(parents=True, exist_ok=True)
    cfg = yaml.safe_load(config.read_text())
    for key, source in files.items():
        section, name = key.split("__")
        shutil.copy(source, folder / Path(source).name)
        cfg[section][name] = Path(source).name
    path = folder / config.name
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_an_edited_urdf_link_length_is_run_again(tmp_path, capsys):
    """The issue's example: a link length edited in the URDF a sweep points at."""
    config = copy_config(tmp_path / "study", CONFIGS / "paper_3link.yaml",
                         model__urdf=str(URDF / "sagittal_arm.urdf"))  # fmt: skip
    args = ["sweep", str(config), "--grid", "follower.alpha=5,10", "--set",
            "simulation.duration=0.5", "--jobs", "1", "--out", str(tmp_path / "out"),
            "--no-progress"]  # fmt: skip
    assert main(args) == 0
    assert main(args) == 0
    assert "0 run now, 2 already done" in capsys.readouterr().out
    urdf = tmp_path / "study" / "sagittal_arm.urdf"
    edit(urdf, '<origin xyz="0 0 0.6" rpy="0 0 0"/>', '<origin xyz="0 0 0.62" rpy="0 0 0"/>')
    assert main(args) == 0
    assert "2 run now, 0 already done" in capsys.readouterr().out
    res = run_sweep(config, {"follower.alpha": [5, 10]}, fixed=SHORT, out=tmp_path / "out",
                    progress=False)  # fmt: skip
    assert res.skipped == 2
    fresh = pf.simulate(pf.load_config(config, {**SHORT, "follower.alpha": 10})).metrics()
    assert res.rows[1]["final_error"] == fresh["final_error"]
    # back to the old bytes: the old records are valid again
    edit(urdf, '<origin xyz="0 0 0.62" rpy="0 0 0"/>', '<origin xyz="0 0 0.6" rpy="0 0 0"/>')
    assert main(args) == 0
    assert "0 run now, 2 already done" in capsys.readouterr().out


def test_an_edited_attached_device_is_run_again(tmp_path):
    device = tmp_path / "prosthesis.urdf"
    shutil.copy(URDF / "transhumeral_prosthesis.urdf", device)
    cfg = yaml.safe_load((CONFIGS / "human_prosthesis_attached.yaml").read_text())
    cfg["model"]["attach"][0]["urdf"] = str(device)
    grid = {"follower.alpha": [10]}
    kw = {"fixed": {"simulation.duration": 0.05}, "out": tmp_path / "out", "progress": False,
          "base_dir": CONFIGS}  # fmt: skip
    assert run_sweep(cfg, grid, **kw).ran == 1
    assert run_sweep(cfg, grid, **kw).skipped == 1
    edit(device, 'xyz="0 0 -0.176"', 'xyz="0 0 -0.19"')
    assert run_sweep(cfg, grid, **kw).ran == 1


def test_an_edited_recording_is_run_again(tmp_path):
    config = copy_config(tmp_path / "study", CONFIGS / "recorded_3link.yaml",
                         model__urdf=str(URDF / "sagittal_arm.urdf"),
                         leader__recording=str(CONFIGS / "recording_example.csv"))  # fmt: skip
    kw = {"fixed": SHORT, "out": tmp_path / "out", "progress": False}
    first = run_sweep(config, {"follower.alpha": [20]}, **kw)
    assert run_sweep(config, {"follower.alpha": [20]}, **kw).skipped == 1
    edit(tmp_path / "study" / "recording_example.csv", "0.02,0.000025,", "0.02,0.010025,")
    again = run_sweep(config, {"follower.alpha": [20]}, **kw)
    assert again.ran == 1
    assert again.rows[0]["mean_abs_qdot.hip"] != first.rows[0]["mean_abs_qdot.hip"]


def test_an_edited_helper_module_of_a_user_follower_is_run_again(tmp_path, monkeypatch):
    # this process may hold another test's study of the same module names (imported, and
    # its folder on sys.path): this test's study must be the one imported
    for name in ("coupled", "law"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    others = [p for p in sys.path if p and Path(p).resolve().is_relative_to(tmp_path.parent)]
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in others])
    folder = tmp_path / "study"
    folder.mkdir()
    data = Path(__file__).resolve().parents[1] / "data" / "cluster_study"
    for name in ("coupled.py", "law.py"):
        shutil.copy(data / name, folder / name)
    config = copy_config(folder, CONFIGS / "recorded_3link.yaml",
                         model__urdf=str(URDF / "sagittal_arm.urdf"),
                         leader__recording=str(CONFIGS / "recording_example.csv"))  # fmt: skip
    cfg = yaml.safe_load(config.read_text())
    cfg["follower"] = {"type": "coupled:Coupled"}
    config.write_text(yaml.safe_dump(cfg))
    kw = {"fixed": SHORT, "out": tmp_path / "out", "progress": False}
    assert run_sweep(config, {"follower.coupling": [0.5]}, **kw).ran == 1
    assert run_sweep(config, {"follower.coupling": [0.5]}, **kw).skipped == 1
    edit(folder / "law.py", "coupling * shoulder", "coupling * shoulder * 1.0")
    assert run_sweep(config, {"follower.coupling": [0.5]}, **kw).ran == 1


def test_a_moved_study_keeps_its_records(tmp_path):
    """The name hashes files by role and bytes, not by where they lie."""
    config = copy_config(tmp_path / "a", CONFIGS / "paper_3link.yaml",
                         model__urdf=str(URDF / "sagittal_arm.urdf"))  # fmt: skip
    kw = {"fixed": SHORT, "out": tmp_path / "out", "progress": False}
    assert run_sweep(config, {"follower.alpha": [5]}, **kw).ran == 1
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    assert run_sweep(tmp_path / "b" / config.name, {"follower.alpha": [5]}, **kw).skipped == 1


@pytest.mark.parametrize("package", ["pinfollow", "python", "pin", "numpy", "numba"])
def test_another_version_of_the_code_or_a_package_is_another_run(tmp_path, monkeypatch, package):
    env = identity.environment()
    assert set(env) == {"pinfollow", "python", "pin", "numpy", "numba"}
    cfg, point = {"a": 1}, {"b": 2}
    other = {**env, package: "0.0.0-other"}
    assert identity.run_id(cfg, point, env=other) != identity.run_id(cfg, point, env=env)
    if package == "numpy":  # and through a whole sweep
        kw = {"fixed": SHORT, "out": tmp_path, "progress": False}
        config = CONFIGS / "paper_1d.yaml"
        assert run_sweep(config, {"follower.alpha": [5, 10]}, **kw).ran == 2
        monkeypatch.setattr(execute, "environment", lambda: other)
        assert run_sweep(config, {"follower.alpha": [5, 10]}, **kw).ran == 2


def test_a_file_edited_during_a_sweep_fails_its_run_instead_of_mislabelling_it(tmp_path):
    config = copy_config(tmp_path / "study", CONFIGS / "paper_3link.yaml",
                         model__urdf=str(URDF / "sagittal_arm.urdf"))  # fmt: skip
    cfg = yaml.safe_load(config.read_text())
    run = pack(cfg, tmp_path / "study", carry=False)
    assert run.open() == (run.config, run.base_dir)
    edit(tmp_path / "study" / "sagittal_arm.urdf", 'xyz="0 0 0.6"', 'xyz="0 0 0.7"')
    with pytest.raises(InputChangedError, match=r"model\.urdf: .*sagittal_arm\.urdf changed"):
        run.open()


def test_a_run_that_travels_carries_its_files_and_rebuilds_them_elsewhere(tmp_path):
    config = copy_config(tmp_path / "study", CONFIGS / "recorded_3link.yaml",
                         model__urdf=str(URDF / "sagittal_arm.urdf"),
                         leader__recording=str(CONFIGS / "recording_example.csv"))  # fmt: skip
    cfg = yaml.safe_load(config.read_text())
    run = pack(cfg, tmp_path / "study", carry=True)
    assert {f.role for f in run.inputs.files} == {"model.urdf", "leader.recording"}
    shutil.rmtree(tmp_path / "study")  # the worker has none of the client's files
    there, base = run.open()
    for key, name in (("model", "urdf"), ("leader", "recording")):
        path = Path(there[key][name])
        assert path.is_file() and not path.is_relative_to(tmp_path)
    assert (Path(there["model"]["urdf"]).read_bytes()
            == (URDF / "sagittal_arm.urdf").read_bytes())  # fmt: skip
    traj = pf.simulate(pf.build_scenario(there, base_dir=base))
    ref = pf.simulate(pf.load_config(CONFIGS / "recorded_3link.yaml"))
    assert traj.metrics() == ref.metrics()


def test_a_worker_with_other_versions_refuses_the_run():
    """A task says what its name was computed for; a worker that differs refuses it."""
    cfg = yaml.safe_load((CONFIGS / "paper_1d.yaml").read_text())
    run = pack(cfg, CONFIGS, carry=True)
    env = identity.environment()
    assert execute.run_one(execute.RunSpec(run, environment=env)).metrics  # the same: runs
    other = {**env, "numpy": "1.0.0"}
    with pytest.raises(identity.EnvironmentMismatchError, match=r"numpy \S+ \(client: 1\.0\.0\)"):
        execute.run_one(execute.RunSpec(run, environment=other))
