"""leader.recording: any file may be named; errors name what is missing, never what the file holds."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CONFIGS, REPO

import pinfollow as pf
from pinfollow.agents.human import read_recording

RECORDED = CONFIGS / "recorded_3link.yaml"


@pytest.mark.parametrize(
    "named", [RECORDED, REPO / "pyproject.toml", REPO / "urdf" / "sagittal_arm.urdf"]
)
def test_a_text_file_that_is_no_recording_is_not_echoed(named):
    with pytest.raises(pf.ConfigError) as info:
        pf.load_config(RECORDED, {"leader.recording": str(named)})
    message = str(info.value)
    assert "missing t, q.hip (or hip), q.shoulder (or shoulder)" in message
    first_line = named.read_text().splitlines()[0]
    assert first_line not in message and "columns:" not in message


@pytest.mark.slow  # reads 200 000 rows for the comparison
def test_only_the_samples_a_run_needs_are_read(tmp_path):
    rec = tmp_path / "long.csv"
    t = np.arange(200_000) * 0.02  # 4000 s at 50 Hz
    rows = "\n".join(f"{x:.2f},{0.1 * np.sin(x):.6f},{-2.7:.6f}" for x in t)
    rec.write_text("t,hip,shoulder\n" + rows + "\n")
    s = pf.load_config(RECORDED, {"leader.recording": str(rec), "simulation.duration": 1.0})
    times = s.leader.times
    assert times[-1] >= 1.0 + s.dt and times[-2] < 1.0 + s.dt  # up to the end of the run
    assert len(times) == 52
    full_t, full_q = read_recording(rec, ["hip", "shoulder"])
    assert len(full_t) == 200_000
    np.testing.assert_array_equal(s.leader.angles, full_q[:52])


def test_a_run_trajectory_is_a_recording(tmp_path):
    s = pf.load_config(RECORDED, {"simulation.duration": 0.5})
    path = pf.simulate(s).write_csv(tmp_path / "trajectory.csv")
    t, q = read_recording(path, ["hip", "shoulder"])
    assert len(t) == 26 and q.shape == (26, 2)
