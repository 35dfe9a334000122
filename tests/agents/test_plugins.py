"""A user's own follower (and leader) from YAML: run, sweep, experiment, view, and every refusal.

The plug-in modules are real files in tmp_path, named in configs by their import path;
the CLI runs in subprocesses, started from another folder than the config's.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CONFIGS, REPO, read_config

import pinfollow as pf
from pinfollow import cli

DOC = REPO / "docs" / "agents.md"
SHORT = 1.5


def doc_blocks() -> str:
    """The Python code blocks of docs/agents.md that define a user's follower, as a module."""
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    mine = [b for b in blocks if "(pf.Follower)" in b]
    assert len(mine) == 2, "docs/agents.md: expected the two examples of a user's follower"
    return "\n\n".join(mine)


def write_case(folder: Path, follower: dict, config: Path = CONFIGS / "paper_3link.yaml",
               duration: float = SHORT, **sections) -> Path:  # fmt: skip
    """A config of ``config`` with this follower section (and others), in ``folder``."""
    cfg = read_config(config)
    cfg["follower"] = follower
    cfg["simulation"]["duration"] = duration
    cfg.update(sections)
    path = folder / "case.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def pinfollow_cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "pinfollow", *args]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture
def plugin_dir(tmp_path: Path) -> Path:
    """A folder with the docs' user followers in my_followers.py (not on sys.path)."""
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "my_followers.py").write_text(doc_blocks())
    return folder


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return {h: np.array([float(r[i]) for r in rows[1:]]) for i, h in enumerate(rows[0])}


def test_the_docs_minimal_follower_runs_through_pinfollow_run(plugin_dir, tmp_path):
    """Only step(q, xdot, dt) overridden: it runs behind the guard, and the run is its law."""
    cfg = write_case(plugin_dir, {"type": "my_followers:ElbowDamper"})
    out = tmp_path / "run"
    res = pinfollow_cli("run", str(cfg), "--out", str(out), "--no-plot")
    assert res.returncode == 0, res.stderr
    assert "follower my_followers:ElbowDamper" in res.stdout and "safety:" in res.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert {"final_error", "distance_error", "min_sigma_task"} <= set(metrics)
    t = read_csv(out / "trajectory.csv")
    assert {"sigma_leader", "fault", "sat.elbow", "sat.deficit"} <= set(t)  # the guard ran
    # q̇_elbow at tick k = −0.5 ẋ_x observed over tick k − 1 (0 at the first tick)
    assert t["qdot.elbow"][0] == 0.0
    np.testing.assert_array_equal(t["qdot.elbow"][1:], -0.5 * t["xdot.x"][:-1])
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["follower"]["module_path"] == [str(plugin_dir.resolve())]
    # the run folder loads again anywhere: the resolved config names the module's folder
    again = pf.load_config(out / "config.yaml")
    assert type(again.follower).__name__ == "ElbowDamper"
    if importlib.util.find_spec("meshcat") is not None:  # the viewer's export [viz]
        res = pinfollow_cli("view", str(out), "--html", str(tmp_path / "run.html"))
        assert res.returncode == 0 and (tmp_path / "run.html").stat().st_size > 0, res.stderr


def test_declared_parameters_are_read_validated_and_used(plugin_dir, tmp_path, capsys):
    cfg = write_case(plugin_dir, {"type": "my_followers:ShoulderCoupling", "coupling": 0.5})
    out = tmp_path / "run"
    res = pinfollow_cli("run", str(cfg), "--out", str(out), "--no-plot")
    assert res.returncode == 0, res.stderr
    t = read_csv(out / "trajectory.csv")
    # uses_qdot: step gets this tick's leader velocities; q̇_elbow = 0.5 q̇_shoulder
    np.testing.assert_array_equal(t["qdot.elbow"], 0.5 * t["qdot.shoulder"])
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["follower"]["coupling"] == 0.5
    # a default fills in, a bad value and a misspelt key are exit-2 errors at their key
    for over, needle in [
        ("follower.coupling=fast", "follower.coupling: expected a number"),
        ("follower.couplng=1", "follower.couplng: unknown key"),
    ]:
        assert cli.main(["check", str(cfg), "--set", over]) == 2
        err = capsys.readouterr().err
        assert str(cfg) in err and needle in err, err
    assert "Did you mean 'coupling'" in err


def test_a_sweep_over_a_user_parameter_runs_in_worker_processes(plugin_dir, tmp_path):
    cfg = write_case(plugin_dir, {"type": "my_followers:ShoulderCoupling"})
    out = tmp_path / "sweep"
    res = pinfollow_cli("sweep", str(cfg), "--grid", "follower.coupling=0.25,1.5",
                        "--jobs", "2", "--out", str(out), "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "2 run now, 0 already done, 0 failed" in res.stdout
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["follower.coupling"]) for r in rows] == [0.25, 1.5]
    for row in rows:  # each worker's run is the run this process computes
        c = float(row["follower.coupling"])
        traj = pf.simulate(pf.load_config(cfg, {"follower.coupling": c}))
        assert float(row["distance_error"]) == traj.metrics()["distance_error"]
    # a rerun resumes, unless the module changed: its runs are computed again
    args = ["sweep", str(cfg), "--grid", "follower.coupling=0.25,1.5", "--jobs", "1",
            "--out", str(out), "--no-progress"]  # fmt: skip
    assert "0 run now, 2 already done" in pinfollow_cli(*args).stdout
    module = plugin_dir / "my_followers.py"
    module.write_text(
        module.read_text().replace("self.coupling * shoulder", "-self.coupling * shoulder")
    )
    res = pinfollow_cli(*args)
    assert "2 run now, 0 already done" in res.stdout, res.stdout + res.stderr


def test_the_experiment_runs_a_user_follower_as_one_more_condition(plugin_dir, tmp_path):
    cfg = write_case(
        plugin_dir,
        {"type": "my_followers:ShoulderCoupling", "coupling": 0.8, "alpha": 40.0},
        config=CONFIGS / "experiment_3link.yaml",
        duration=8.0,
    )
    out = tmp_path / "exp"
    res = pinfollow_cli("experiment", str(cfg), "--participants", "2", "--jobs", "2",
                        "--out", str(out), "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    with (out / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    assert conditions == ["HC", "FE", "SS", "PC", "PC-S", "PC-N", "ShoulderCoupling"]
    assert len(rows) == 7 * 2
    assert "ShoulderCoupling" in res.stdout and (out / "fig5.png").is_file()
    with (out / "percent_of_hc.csv").open() as fh:
        assert sum(r["condition"] == "ShoulderCoupling" for r in csv.DictReader(fh)) == 2


def test_a_user_follower_without_parameters_is_an_experiment_condition_too(plugin_dir):
    """In-process: the paper's conditions are left unchanged, the user's is added."""
    from pinfollow.batch.experiment import CONDITIONS, own_condition

    cfg = read_config(CONFIGS / "experiment_3link.yaml")
    cfg["follower"] = {"type": "my_followers:ShoulderCoupling", "coupling": 2.0}
    name, over, own = own_condition(cfg, str(plugin_dir))
    assert name == "ShoulderCoupling" and own == ["coupling"]
    assert over == {
        "follower.type": "my_followers:ShoulderCoupling",
        "leader.assumes": "paper",
        "follower.coupling": 2.0,
    }
    assert "ShoulderCoupling" not in CONDITIONS
    cfg["follower"] = {"type": "intent-filter"}
    assert own_condition(cfg, str(plugin_dir)) is None


REFUSALS = [
    ("no module", "nowhere_mod:X", None, ["no module named 'nowhere_mod'", "study"]),
    ("no class", "plug_a:Nope", "import pinfollow as pf\n", ["has no 'Nope'"]),
    ("misspelt class", "plug_b:elbowdamper",
     "import pinfollow as pf\nclass ElbowDamper(pf.Follower):\n"
     "    def step(self, q, xdot, dt):\n        return q[:1]\n",
     ["Did you mean 'ElbowDamper'"]),
    ("not a follower", "plug_c:Thing", "class Thing:\n    pass\n",
     ["not a subclass of pinfollow.Follower"]),
    ("a leader as follower", "plug_d:L",
     "import pinfollow as pf\nclass L(pf.Leader):\n    def command(self, q, x_d, t):\n        return q[:2]\n",
     ["not a subclass of pinfollow.Follower"]),
    ("import fails", "plug_e:X", "import numpy\nraise RuntimeError('no device attached')\n",
     ["importing module 'plug_e' failed", "RuntimeError: no device attached"]),
    ("syntax error", "plug_f:X", "def broken(:\n", ["importing module 'plug_f' failed", "line 1"]),
    ("missing dependency", "plug_g:X", "import a_package_nobody_has\n",
     ["importing module 'plug_g' failed", "a_package_nobody_has"]),
    ("abstract", "plug_h:F", "import pinfollow as pf\nclass F(pf.Follower):\n    pass\n",
     ["does not implement step"]),
    ("clashing parameter", "plug_i:F",
     "import pinfollow as pf\nclass F(pf.Follower):\n"
     "    parameters = (pf.Parameter('weights', 'number', 'w'),)\n"
     "    def step(self, q, xdot, dt):\n        return q[:1]\n",
     ["declares parameter 'weights'"]),
    ("claims a condition", "plug_j:F",
     "import pinfollow as pf\nclass F(pf.Follower):\n    condition = 'PC'\n"
     "    def step(self, q, xdot, dt):\n        return q[:1]\n",
     ["condition 'PC'"]),
    ("constructor fails", "plug_k:F",
     "import pinfollow as pf\nclass F(pf.Follower):\n"
     "    def __init__(self, *args):\n        raise ValueError('needs an EMG stream')\n"
     "    def step(self, q, xdot, dt):\n        return q[:1]\n",
     ["building plug_k:F failed", "ValueError: needs an EMG stream"]),
    ("bad path", "my.follower:X y", None, ["expected an import path"]),
]  # fmt: skip


@pytest.mark.parametrize(
    ("case", "spec", "source", "parts"), REFUSALS, ids=[r[0] for r in REFUSALS]
)
def test_unusable_import_paths_are_exit_2_naming_file_and_key(
    tmp_path, capsys, case, spec, source, parts
):
    folder = tmp_path / "study"
    folder.mkdir()
    if source is not None:
        (folder / f"{spec.split(':')[0]}.py").write_text(source)
    cfg = write_case(folder, {"type": spec})
    assert cli.main(["check", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert f"{cfg}: follower.type:" in err, err
    for part in parts:
        assert part in err, err
    assert "Traceback" not in err


def test_a_refusal_through_the_cli_process_is_exit_2(tmp_path):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "plug_z.py").write_text("class Thing:\n    pass\n")
    cfg = write_case(folder, {"type": "plug_z:Thing"})
    res = pinfollow_cli("run", str(cfg), "--out", str(tmp_path / "run"))
    assert res.returncode == 2
    assert f"{cfg}: follower.type: plug_z:Thing is the class Thing" in res.stderr
    assert "Traceback" not in res.stderr


def test_a_command_of_the_wrong_size_is_a_clear_error(tmp_path):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "plug_size.py").write_text(
        "import numpy as np\nimport pinfollow as pf\n"
        "class Two(pf.Follower):\n    def step(self, q, xdot, dt):\n        return np.zeros(2)\n"
    )
    for guard in (True, False):
        cfg = write_case(folder, {"type": "plug_size:Two"}, guard={"enabled": guard})
        with pytest.raises(
            pf.PinfollowError, match=r"Two.step returned shape \(2,\); expected the 1"
        ):
            pf.simulate(pf.load_config(cfg))


def test_module_path_names_other_folders(tmp_path):
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    (plugins / "plug_far.py").write_text(
        textwrap.dedent("""
        import numpy as np
        import pinfollow as pf

        class Still(pf.Follower):
            def step(self, q, xdot, dt):
                return np.zeros(self.partition.n_follower)
    """)
    )
    study = tmp_path / "study"
    study.mkdir()
    cfg = write_case(study, {"type": "plug_far:Still"})
    with pytest.raises(pf.ConfigError, match="no module named 'plug_far'"):
        pf.load_config(cfg)
    cfg = write_case(study, {"type": "plug_far:Still", "module_path": ["../plugins"]})
    traj = pf.simulate(pf.load_config(cfg))
    np.testing.assert_array_equal(traj.qdot[:, 2], 0.0)
    with pytest.raises(pf.ConfigError, match="module_path: not a folder"):
        pf.load_config(cfg, {"follower.module_path": ["../nowhere"]})


def test_a_user_leader_that_overrides_only_command(tmp_path):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "plug_leader.py").write_text(
        textwrap.dedent("""
        import numpy as np
        import pinfollow as pf

        class Sway(pf.Leader):
            '''The hip sways at 0.1 rad/s; the shoulder stays.'''

            def command(self, q, x_d, t):
                return np.array([0.1, 0.0])
    """)
    )
    cfg = write_case(folder, {"type": "intent-filter"}, leader={"type": "plug_leader:Sway"})
    s = pf.load_config(cfg)
    traj = pf.simulate(s)
    np.testing.assert_array_equal(traj.qdot[:, 0], 0.1)
    np.testing.assert_array_equal(traj.qdot[:, 1], 0.0)
    assert np.abs(traj.qdot[5:, 2]).max() > 0  # the intent filter follows the sway
    with pytest.raises(pf.ConfigError, match="leader.type: .*not a subclass of pinfollow.Leader"):
        pf.load_config(cfg, {"leader.type": "pinfollow.followers.fixed:FixedFollower"})


def test_a_built_in_type_by_its_import_path_is_that_type():
    s = pf.load_config(CONFIGS / "paper_3link.yaml", {
        "follower.type": "pinfollow.followers.fixed:FixedFollower", "simulation.duration": 0.1,
    })  # fmt: skip
    assert type(s.follower) is pf.FixedFollower


def test_a_second_study_with_same_named_modules_runs_its_own_code(tmp_path):
    # one process building the configs of two studies in turn (a notebook, a test session):
    # each study's follower module and the helper it imports are its own, never the
    # first study's cached copies
    made = []
    for sign, folder in ((1.0, tmp_path / "a"), (-1.0, tmp_path / "b")):
        folder.mkdir()
        (folder / "gain_helper.py").write_text(f"SIGN = {sign!r}\n")
        (folder / "study_follower.py").write_text(
            "import numpy as np\n"
            "import gain_helper\n"
            "import pinfollow as pf\n\n\n"
            "class Signed(pf.Follower):\n"
            "    def step(self, q, xdot, dt):\n"
            "        return np.full(self.partition.n_follower, gain_helper.SIGN)\n"
        )
        s = pf.load_config(write_case(folder, {"type": "study_follower:Signed"}))
        made.append(float(s.follower.step(s.q0, None, s.dt)[0]))
    assert made == [1.0, -1.0]


def test_check_names_the_plug_in_modules_it_imported(tmp_path):
    """Importing a plug-in runs its top-level code, in ``check`` too (that is what an
    import is); ``check`` says so, naming the module and the helper it imported."""
    (tmp_path / "noisy_helper.py").write_text(
        "from pathlib import Path\n\nPath(__file__).with_name('ran.txt').write_text('ran')\n"
    )
    (tmp_path / "noisy_follower.py").write_text(
        "import numpy as np\n"
        "import noisy_helper\n"
        "import pinfollow as pf\n\n\n"
        "class Quiet(pf.Follower):\n"
        "    def step(self, q, xdot, dt):\n"
        "        return np.zeros(self.partition.n_follower)\n"
    )
    cfg = write_case(tmp_path, {"type": "noisy_follower:Quiet"})
    done = pinfollow_cli("check", str(cfg))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "ran.txt").read_text() == "ran"  # the module's code ran
    line = next(x for x in done.stdout.splitlines() if x.startswith("  plug-ins"))
    assert f"noisy_follower ({tmp_path.resolve() / 'noisy_follower.py'})" in line
    assert f"noisy_helper ({tmp_path.resolve() / 'noisy_helper.py'})" in line
    assert line.endswith("their top-level code ran")
    # a config of built-in types only imports no user's module: no such line
    plain = pinfollow_cli("check", str(CONFIGS / "paper_3link.yaml"))
    assert plain.returncode == 0 and "plug-ins" not in plain.stdout
