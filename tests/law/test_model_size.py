"""A small URDF cannot exhaust memory: the model's size is bounded before any data is made.

A Pinocchio data holds four nv × nv × nv tensors (``pinfollow.law.kinematics.data_bytes``):
a 60 kB URDF chain of 300 extra joints made ``check`` take 4.6 GB (issue 19, item 12).
Memory is measured as a fact: the peak resident set of real ``pinfollow check`` processes
(``os.wait4``), and the growth of a process's resident set when it makes a data.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pinocchio as pin
import pytest

import pinfollow as pf
from pinfollow.law.kinematics import MAX_DOF, TaskKinematics, check_model_size, data_bytes
from pinfollow.law.partition import JointPartition
from pinfollow.law.task import FrameTask

MB = 1e6


def chain_urdf(extra: int) -> str:
    """The 3-link arm (hip, shoulder, elbow, hand) with ``extra`` revolute joints past the hand."""

    def link(name: str) -> str:
        return (
            f'<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" '
            'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )

    def joint(name: str, parent: str, child: str, z: float) -> str:
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 {z}"/><axis xyz="0 1 0"/>'
            '<limit lower="-3" upper="3" effort="10" velocity="3"/></joint>'
        )

    parts = ['<robot name="chain">', '<link name="base"/>', link("thigh"), link("upper"),
             link("fore"), '<link name="hand"/>', joint("hip", "base", "thigh", 0.0),
             joint("shoulder", "thigh", "upper", 0.5), joint("elbow", "upper", "fore", 0.3),
             '<joint name="wrist" type="fixed"><parent link="fore"/><child link="hand"/>'
             '<origin xyz="0 0 0.3"/></joint>']  # fmt: skip
    prev = "hand"
    for i in range(extra):
        parts += [link(f"x{i}"), joint(f"extra{i}", prev, f"x{i}", 0.001)]
        prev = f"x{i}"
    return "\n".join([*parts, "</robot>"])


def chain_config(folder: Path, extra: int, locked: bool = False) -> Path:
    """A config of the chain (its URDF beside it); ``locked``: the extra joints locked at 0."""
    urdf = folder / f"chain{extra}.urdf"
    urdf.write_text(chain_urdf(extra))
    lock = ", ".join(f"extra{i}: 0.0" for i in range(extra)) if locked else ""
    cfg = folder / f"chain{extra}{'_locked' if locked else ''}.yaml"
    cfg.write_text(
        f"model: {{urdf: {urdf.name}, locked: {{{lock}}}}}\n"
        "partition: {leader: [hip, shoulder], follower: [elbow]}\n"
        "task: {frame: hand, axes: [x, z], gain: 1.0, targets: [[0.3, 0.6]], "
        "target_duration: 1.0}\n"
        "follower: {type: intent-filter, alpha: 10.0}\n"
        "simulation: {dt: 0.01, initial: {shoulder: 0.5, elbow: 0.5}}\n"
    )
    return cfg


def check_peak(cfg: Path) -> tuple[int, str, float]:
    """``pinfollow check cfg`` in a process of its own: exit code, stderr, peak RSS [bytes]."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "pinfollow", "check", str(cfg)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PINFOLLOW_NO_JIT": "1"},
    )
    assert proc.stderr is not None
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, err, usage.ru_maxrss * 1024.0  # kB on Linux


DATA_GROWTH = """
import os, sys
import pinocchio as pin
sys.path.insert(0, {tests!r})
from law.test_model_size import chain_urdf
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
model = pin.buildModelFromXML(chain_urdf({extra}))
before = rss()
data = model.createData()
print(model.nv, rss() - before)
"""


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="needs /proc (Linux)")
@pytest.mark.parametrize("extra", [97, 197])
def test_a_pinocchio_data_holds_about_data_bytes(extra):
    """The cubic term is real: a data's resident growth is data_bytes(nv) within 25 %."""
    tests = str(Path(__file__).resolve().parents[1])
    out = subprocess.run(
        [sys.executable, "-c", DATA_GROWTH.format(tests=tests, extra=extra)],
        capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    nv, grown = int(out[0]), int(out[1])
    assert nv == extra + 3
    assert 0.75 * data_bytes(nv) <= grown <= 1.25 * data_bytes(nv)


@pytest.mark.slow
def test_check_of_a_long_chain_is_refused_up_front_within_the_memory_of_a_small_one(tmp_path):
    """300 and 2000 extra joints (96 kB and 650 kB of URDF): exit 2 naming the bound, with
    memory linear in the joints (before: 4.6 GB for 300, cubic); up to the bound, the memory
    grows by at most the agents' data (six of data_bytes(nv), 39 MB each at nv = 100)."""
    code, err, small = check_peak(chain_config(tmp_path, 0))
    assert code == 0, err
    for extra in (300, 2000):
        cfg = chain_config(tmp_path, extra)
        assert (tmp_path / f"chain{extra}.urdf").stat().st_size < 1_000_000
        code, err, peak = check_peak(cfg)
        assert code == 2, err
        assert "model.urdf" in err and f"has {extra + 3} degrees of freedom" in err
        assert f"more than the {MAX_DOF}" in err and "model.locked" in err
        assert "Traceback" not in err
        # what remains grows linearly: reading the URDF and the model, ~50 kB a joint
        assert peak - small < 20 * MB + extra * 60_000, (extra, peak / MB, small / MB)
    for extra in (47, MAX_DOF - 3):
        code, err, peak = check_peak(chain_config(tmp_path, extra))
        assert code == 0, err
        assert peak - small < 6 * data_bytes(extra + 3) + 40 * MB, (extra, peak / MB)


@pytest.mark.slow
def test_locking_the_joints_a_run_does_not_move_makes_a_long_chain_usable(tmp_path):
    """The message's advice holds: the 300 extra joints locked, check passes at small memory."""
    code, err, small = check_peak(chain_config(tmp_path, 0))
    assert code == 0, err
    code, err, peak = check_peak(chain_config(tmp_path, 300, locked=True))
    assert code == 0, err
    assert peak - small < 40 * MB


def test_the_python_api_refuses_a_model_above_the_bound_before_making_its_data():
    model = pin.buildModelFromXML(chain_urdf(MAX_DOF))
    assert model.nv == MAX_DOF + 3
    part = JointPartition(model, ["hip", "shoulder"], ["elbow"])
    task = FrameTask(model, "hand", ["x", "z"])
    with pytest.raises(pf.ModelError, match=f"has {MAX_DOF + 3} degrees of freedom"):
        TaskKinematics(model, part, task)
    check_model_size(pin.buildModelFromXML(chain_urdf(MAX_DOF - 3)))  # at the bound: fine
    assert data_bytes(2 * MAX_DOF) > 7 * data_bytes(MAX_DOF)  # cubic
