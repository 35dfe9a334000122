"""Shared fixtures: paths of the bundled models and configs, config files in tmp dirs."""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import settings

import pinfollow as pf

# A suite started in the background of a non-interactive shell (``cmd &``) inherits SIGINT
# ignored, and so would every process it starts: the tests of Ctrl-C (SIGINT to a sweep,
# an experiment, a viewer's owner) need their processes to see it as a terminal's Ctrl-C.
# A handler set here becomes the default disposition in the processes the tests start.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# CI draws the same examples at every run (a red CI then means a real change); locally
# hypothesis explores new examples each time.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"
URDF = REPO / "urdf"
DATA = Path(__file__).resolve().parent / "data"

PAPER_1D = CONFIGS / "paper_1d.yaml"
PAPER_3LINK = CONFIGS / "paper_3link.yaml"
ARM_URDF = URDF / "sagittal_arm.urdf"
PRISMATIC_URDF = URDF / "prismatic_1d.urdf"
CONTINUOUS_URDF = DATA / "continuous_arm.urdf"

#: Link lengths of the sagittal arm (docs/method.md, "Models of the paper").
ARM_LENGTHS = np.array([0.6, 0.3, 0.25])


def finished_runs(out: Path) -> list[Path]:
    """The ``metrics.json`` of each finished run of a sweep or experiment in ``out``.

    A hidden ``.RUN.staging-*`` folder is a run being written: it holds ``metrics.json``
    before the rename that finishes it, so a test that waits for a record skips it.
    """
    runs = (out / "runs").glob("*/metrics.json")
    return [p for p in runs if not p.parent.name.startswith(".")]


def read_config(path: Path) -> dict:
    """A bundled config as a dict, its model path made absolute."""
    cfg = yaml.safe_load(path.read_text())
    cfg["model"]["urdf"] = str((path.parent / cfg["model"]["urdf"]).resolve())
    return cfg


def set_key(cfg: dict, dotted: str, value) -> dict:
    """Set (or with ``value is DELETE`` remove) a dotted key in a copy of ``cfg``."""
    out = copy.deepcopy(cfg)
    parts = dotted.split(".")
    node = out
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    if value is DELETE:
        node.pop(parts[-1], None)
    else:
        node[parts[-1]] = value
    return out


DELETE = object()


def write_config(tmp_path: Path, cfg: dict, name: str = "case.yaml") -> Path:
    """Write a config dict as YAML in ``tmp_path``; return its path."""
    path = tmp_path / name
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


@pytest.fixture
def cfg_3link() -> dict:
    return read_config(PAPER_3LINK)


@pytest.fixture
def cfg_1d() -> dict:
    return read_config(PAPER_1D)


@pytest.fixture(scope="session")
def arm() -> pf.Robot:
    return pf.load_robot(ARM_URDF)


@pytest.fixture(scope="session")
def continuous_robot() -> pf.Robot:
    return pf.load_robot(CONTINUOUS_URDF)


@pytest.fixture(scope="session")
def free_flyer_arm() -> pf.Robot:
    return pf.load_robot(ARM_URDF, free_flyer=True)


def random_configuration(model: pin.Model, rng: np.random.Generator, scale: float = 1.0):
    """A configuration away from the neutral one, valid on any joint (integrate a random v)."""
    return pin.integrate(model, pin.neutral(model), scale * rng.standard_normal(model.nv))


def arm_forward(q: np.ndarray) -> np.ndarray:
    """Hand position (x, z) of the sagittal arm: the closed form of docs/method.md ("Models")."""
    phi = np.cumsum(q)
    return np.array([-(ARM_LENGTHS * np.sin(phi)).sum(), (ARM_LENGTHS * np.cos(phi)).sum()])


def arm_jacobian(q: np.ndarray) -> np.ndarray:
    """Analytic Jacobian (2 × 3) of :func:`arm_forward`."""
    phi = np.cumsum(q)
    c = ARM_LENGTHS * np.cos(phi)
    s = ARM_LENGTHS * np.sin(phi)
    J = np.empty((2, 3))
    for j in range(3):
        J[0, j] = -c[j:].sum()
        J[1, j] = -s[j:].sum()
    return J


def weighted_pinv(J: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed form of eq. 5 with a full SPD W: ``J# = W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹``, ``N = I − J#J``."""
    Winv = np.linalg.inv(W)
    Jp = Winv @ J.T @ np.linalg.inv(J @ Winv @ J.T)
    return Jp, np.eye(J.shape[1]) - Jp @ J


@pytest.fixture(scope="session")
def make_run_dir(tmp_path_factory):
    """A function writing a run folder with ``pinfollow run CONFIG --out DIR`` (a subprocess)."""

    def make(config: Path = PAPER_3LINK, duration: float = 1.0) -> Path:
        out = tmp_path_factory.mktemp("run")
        cmd = [sys.executable, "-m", "pinfollow", "run", str(config), "--out", str(out)]
        cmd += ["--set", f"simulation.duration={duration}", "--no-plot"]
        subprocess.run(cmd, check=True, capture_output=True, cwd=REPO)
        return out

    return make


def _mount(args: list[str]) -> bool:
    try:
        done = subprocess.run(args, capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


@pytest.fixture
def small_disk(tmp_path):
    """A real filesystem of 256 kB (a tmpfs), to fill up; skipped where mounting is not allowed."""
    point = tmp_path / "disk"
    point.mkdir()
    if not _mount(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(point)]):
        pytest.skip("cannot mount a tmpfs here (needs root or CAP_SYS_ADMIN)")
    yield point
    _mount(["umount", "-l", str(point)])


@pytest.fixture
def read_only_disk(tmp_path):
    """A real read-only filesystem holding an empty folder ``old/``; skipped where mounting is not allowed."""
    point = tmp_path / "ro"
    point.mkdir()
    if not _mount(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(point)]):
        pytest.skip("cannot mount a tmpfs here (needs root or CAP_SYS_ADMIN)")
    (point / "old").mkdir()
    if not _mount(["mount", "-o", "remount,ro", str(point)]):
        _mount(["umount", "-l", str(point)])
        pytest.skip("cannot remount read-only here")
    yield point
    _mount(["umount", "-l", str(point)])
