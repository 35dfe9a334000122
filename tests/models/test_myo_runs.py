"""The bundled MyoSuite configs run, sweep and go through the experiment; without the extra, exit 2."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import pinfollow as pf

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
ELBOW = CONFIGS / "myo_prosthetic_elbow.yaml"
SUPERNUMERARY = CONFIGS / "myo_supernumerary_arm.yaml"


def cli(*args: str, prelude: str = "pass") -> subprocess.CompletedProcess:
    """``pinfollow ARGS`` in a fresh interpreter; ``prelude`` runs first (e.g. hides a package)."""
    code = f"import sys; {prelude}; from pinfollow.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=ROOT, timeout=600
    )


@pytest.mark.parametrize(
    ("key", "value", "missing", "extra"),
    [
        ("mjcf", "myo-sim:myoarm", "mujoco", "pip install 'pinfollow[biomech]'"),
        ("mjcf", "arm.xml", "mujoco", "pip install 'pinfollow[biomech]'"),
        ("mjcf", "myo-sim:myoarm", "myo_sim", "pip install 'pinfollow[biomech]'"),
        ("osim", "arm.osim", "opensim", "pip install 'pinfollow[opensim]'"),
    ],
)
def test_without_the_extra_exit_2_names_what_to_install(tmp_path, key, value, missing, extra):
    """The package hidden as Python does for one that is not installed (``sys.modules[name] = None``)."""
    if not value.startswith("myo-sim:"):
        (tmp_path / value).write_text("<mujoco/>")
    cfg = yaml.safe_load(ELBOW.read_text())
    cfg["model"] = {key: value}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    res = cli("check", str(tmp_path / "c.yaml"), prelude=f"sys.modules[{missing!r}] = None")
    assert res.returncode == 2, res.stderr
    assert f"model.{key}" in res.stderr and extra in res.stderr
    assert "Traceback" not in res.stderr


def test_check_names_the_model_and_its_couplings():
    pytest.importorskip("myo_sim", reason="needs the biomech extra (myo-sim)")
    res = cli("check", str(ELBOW))
    assert res.returncode == 0, res.stderr
    assert (
        "model      myo-sim:myotorso_arm_r (nq=7, nv=7, 32 joints, 25 of them coupled)"
        in res.stdout
    )


@pytest.mark.slow
@pytest.mark.parametrize("config", [ELBOW, SUPERNUMERARY])
def test_the_bundled_configs_reach_every_target(config):
    pytest.importorskip("myo_sim", reason="needs the biomech extra (myo-sim)")
    scenario = pf.load_config(config)
    traj = pf.simulate(scenario)
    steps = round(scenario.config["task"]["target_duration"] / scenario.dt)
    for k in range(1, len(scenario.targets) + 1):
        i = min(k * steps, len(traj.t)) - 1
        assert ((traj.x[i] - traj.x_d[i]) ** 2).sum() ** 0.5 < 0.01, (config.name, k)


@pytest.mark.slow
def test_a_run_and_a_sweep_on_the_myosuite_arm(tmp_path):
    pytest.importorskip("myo_sim", reason="needs the biomech extra (myo-sim)")
    res = cli("run", str(ELBOW), "--out", str(tmp_path / "run"), "--set", "simulation.duration=2")
    assert res.returncode == 0, res.stderr
    with (tmp_path / "run" / "trajectory.csv").open() as fh:
        header = next(csv.reader(fh))
    q = [h for h in header if h.startswith("q.")]
    assert len(q) == 7 and "q.elbow_flexion_r" in q  # the independent coordinates only
    assert not [h for h in header if "sternoclavicular" in h or "L4_L5" in h]  # coupled joints
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert {"mean_abs_q.flex_extension", "mean_abs_q.elbow_flexion_r"} <= set(metrics)
    res = cli("sweep", str(ELBOW), "--grid", "follower.alpha=10,40", "--set", "simulation.duration=1",
              "--out", str(tmp_path / "sweep"), "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    with (tmp_path / "sweep" / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert sorted(float(r["follower.alpha"]) for r in rows) == [10.0, 40.0]
    assert all(float(r["distance_error"]) > 0 for r in rows)


@pytest.mark.slow
def test_an_experiment_on_the_myosuite_arm_the_elbow_spares_the_trunk(tmp_path):
    """FE against PC: with the elbow fixed the participant leans more (the paper's point)."""
    pytest.importorskip("myo_sim", reason="needs the biomech extra (myo-sim)")
    from pinfollow.batch.experiment import run_experiment

    cfg = yaml.safe_load(ELBOW.read_text())
    cfg["task"]["targets"] = cfg["task"]["targets"][:2]
    cfg["task"]["target_duration"] = 2.0
    cfg["simulation"]["dt"] = 0.02
    cfg["leader"] = {"type": "simulated-human", "assumes": "paper", "participant": {
        "weights": cfg["weights"], "posture_gains": cfg["posture"]["gains"], "delay": 0.1,
        "noise": 0.01, "signal_noise": 0.05, "max_speed": 3.0, "reaching": "minimum-jerk",
        "movement_time": 1.0, "seed": 0}}  # fmt: skip
    res = run_experiment(cfg, participants=1, conditions=("HC", "PC", "FE"), base_dir=CONFIGS,
                         out=tmp_path, progress=False)  # fmt: skip
    by = {r["condition"]: r for r in res.rows}
    assert "mean_abs_q.flex_extension" in res.metrics  # the first leader joint, not "hip"
    assert by["FE"]["mean_abs_q.elbow_flexion_r"] == pytest.approx(0.5, abs=1e-12)
    assert by["FE"]["mean_abs_q.flex_extension"] > 3 * by["PC"]["mean_abs_q.flex_extension"]
    assert (tmp_path / "fig5.png").is_file() and (tmp_path / "percent_of_hc.csv").is_file()
