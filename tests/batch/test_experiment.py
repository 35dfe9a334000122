"""The experiment protocol (fig. 5) on tiny cases checked by hand."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from pinfollow.batch.experiment import CONDITIONS, percent_of_hc, run_experiment
from pinfollow.cli import main
from pinfollow.errors import ConfigError, PinfollowError

ROOT = Path(__file__).resolve().parents[2]
EXP = ROOT / "configs" / "experiment_3link.yaml"
GAMMA, DT = 2.0, 0.02


def tiny(targets=((0.4, 0.5),), duration=1.0, **participant):
    cfg = yaml.safe_load(EXP.read_text())
    cfg["model"]["urdf"] = str(ROOT / "urdf" / "sagittal_arm.urdf")
    cfg["task"]["targets"] = [list(t) for t in targets]
    cfg["task"]["target_duration"] = duration
    cfg["leader"]["participant"].update(participant)
    return cfg


def test_percent_of_hc_by_hand():
    rows = [
        {"condition": c, "participant": p, "mean_abs_q.hip": h, "mean_abs_qdot.hip": 1.0,
         "distance_error": 0.1, "time_to_reach": t, "path_deviation": 0.5}
        for c, p, h, t in [("HC", 0, 0.1, 2.0), ("PC", 0, 0.05, 3.0), ("HC", 1, 0.2, 1.0),
                           ("PC", 1, 0.3, 1.0)]
    ]  # fmt: skip
    pct = percent_of_hc(rows)
    assert [r["mean_abs_q.hip"] for r in pct] == pytest.approx([100, 50, 100, 150])
    assert [r["time_to_reach"] for r in pct] == pytest.approx([100, 150, 100, 100])
    with pytest.raises(PinfollowError, match="no HC run"):
        percent_of_hc(rows[1:2])


def test_fixed_elbow_metrics_by_hand(tmp_path):
    """FE, a quiet aware participant (no delay, noise, speed bound), one target.

    The elbow stays at π/6: mean |q_elbow| = π/6 and mean |q̇_elbow| = 0 exactly. The
    hand obeys e_{k+1} ≈ (1 − γ dt) e_k along a straight line, so distance error is the
    geometric mean (1/T)Σ e0 (1 − γdt)^k dt, time to reach is the first k with
    e_k ≤ δ times dt, and the path deviation is ~0.
    """
    cfg = tiny(
        duration=2.0, delay=0.0, noise=0.0, signal_noise=0.0, max_speed=100.0,
        reaching="proportional",
    )  # fmt: skip
    res = run_experiment(
        cfg, participants=1, conditions=("HC", "FE"), base_dir=ROOT / "configs",
        out=tmp_path, progress=False, spread=0.0,
    )  # fmt: skip
    fe = next(r for r in res.rows if r["condition"] == "FE")
    assert fe["mean_abs_q.elbow"] == pytest.approx(math.pi / 6, abs=1e-12)
    assert fe["mean_abs_qdot.elbow"] == 0.0
    e0 = math.dist([0.4, 0.5], _start_hand())
    n = round(2.0 / DT)
    decay = (1 - GAMMA * DT) ** np.arange(n)
    assert fe["distance_error"] == pytest.approx(e0 * decay.mean(), rel=0.02)
    k_reach = int(np.argmax(e0 * decay <= 0.02))
    assert 0 < k_reach < n  # reached within the run: about 1.4 s
    assert abs(fe["time_to_reach"] - k_reach * DT) <= 2 * DT
    assert fe["path_deviation"] < 0.02 * e0
    with (tmp_path / "percent_of_hc.csv").open() as fh:
        pct = list(csv.DictReader(fh))
    hc = next(r for r in res.rows if r["condition"] == "HC")
    fe_pct = next(r for r in pct if r["condition"] == "FE")
    assert float(fe_pct["distance_error"]) == pytest.approx(
        100 * fe["distance_error"] / hc["distance_error"]
    )
    assert (tmp_path / "metrics.csv").is_file() and (tmp_path / "fig5.png").is_file()


def _start_hand() -> list[float]:
    q1, q2, q3 = 0.0, -2.7, math.pi / 6
    phi = np.cumsum([q1, q2, q3])
    lengths = np.array([0.6, 0.3, 0.25])
    return [float(-(lengths * np.sin(phi)).sum()), float((lengths * np.cos(phi)).sum())]


def test_same_seed_same_numbers_all_conditions(tmp_path):
    cfg = tiny(targets=((0.4, 0.5), (0.3, 0.7)), duration=0.4)
    a = run_experiment(cfg, participants=2, seed=5, base_dir=ROOT / "configs", progress=False)
    b = run_experiment(cfg, participants=2, seed=5, base_dir=ROOT / "configs", progress=False)
    c = run_experiment(cfg, participants=2, seed=6, base_dir=ROOT / "configs", progress=False)
    assert [r["condition"] for r in a.rows][::2] == list(CONDITIONS)
    assert a.rows == b.rows
    assert a.rows != c.rows
    assert all(r["mean_abs_q.hip"] == 100.0 for r in a.percent if r["condition"] == "HC")


def test_experiment_needs_a_simulated_participant_and_hc():
    cfg = tiny()
    cfg["leader"] = {"type": "paper"}
    with pytest.raises(ConfigError, match="simulated-human"):
        run_experiment(cfg, participants=1, base_dir=ROOT / "configs", progress=False)
    with pytest.raises(ConfigError, match="include HC"):
        run_experiment(tiny(), conditions=("PC",), base_dir=ROOT / "configs", progress=False)


def test_cli_experiment(tmp_path, capsys):
    cfg = tiny(duration=0.3)
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "out"
    args = ["experiment", str(path), "--participants", "1", "--jobs", "1", "--out", str(out),
            "--no-progress"]  # fmt: skip
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "median % of HC" in printed and "PC-N" in printed
    assert main([*args[:-1], "--participants", "0"]) == 2


def test_overrides_of_the_participant_reach_every_run(tmp_path):
    """--set leader.participant.* changes the median participant the others are drawn around."""
    from pinfollow.batch.experiment import run_experiment

    cfg = ROOT / "configs" / "experiment_3link.yaml"
    short = {"simulation.duration": 2.0}
    common = dict(participants=2, seed=0, conditions=("HC", "PC"), progress=False)
    a = run_experiment(cfg, overrides=short, **common)
    b = run_experiment(
        cfg, overrides={**short, "leader.participant.posture_gains.hip": 0.2}, **common
    )
    assert a.participants[0].posture_gains["hip"] != b.participants[0].posture_gains["hip"]
    assert b.participants[0].posture_gains["hip"] < 0.2 * 3  # drawn around 0.2, not 2.0
    hip_a = [r["mean_abs_q.hip"] for r in a.rows]
    hip_b = [r["mean_abs_q.hip"] for r in b.rows]
    assert hip_a != hip_b


def test_a_config_without_a_simulated_participant_names_the_file(tmp_path, capsys):
    from pinfollow.models import bundled

    path = bundled.configs_dir() / "paper_3link.yaml"
    with pytest.raises(ConfigError) as info:
        run_experiment("paper_3link", participants=2, out=tmp_path / "e")
    assert info.value.file == str(path) and info.value.key == "leader.type"
    assert main(["experiment", str(path), "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        f"error: {path}: leader.type: the experiment needs a simulated participant"
    )
    assert not (tmp_path / "e").exists()


def test_the_figure_scripts_write_to_runs_unless_asked():
    import importlib.util

    root = Path(__file__).resolve().parents[2]
    for n in (2, 3):
        spec = importlib.util.spec_from_file_location(
            f"fig{n}", root / "scripts" / f"reproduce_fig{n}.py"
        )
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        assert module.parse_args([]).png == str(root / "runs" / f"fig{n}.png")
        assert module.parse_args(["--out", "docs/"]).png == str(Path("docs") / f"fig{n}.png")


def test_cli_experiment_writes_to_runs_by_default_as_run_does(tmp_path, monkeypatch, capsys):
    """Without --out, like ``pinfollow run``: ``runs/<config name>-experiment`` in the working folder."""
    cfg = tiny(duration=0.3)
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(cfg))
    monkeypatch.chdir(tmp_path)
    assert (
        main(["experiment", str(path), "--participants", "1", "--jobs", "1", "--no-progress"]) == 0
    )
    out = tmp_path / "runs" / "exp-experiment"
    assert (out / "metrics.csv").is_file() and (out / "percent_of_hc.csv").is_file()
    assert f"wrote {Path('runs') / 'exp-experiment'}/metrics.csv" in capsys.readouterr().out
