"""Figures: units on every axis, a zoom scaled to its data, legends off the curves."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from conftest import CONFIGS, PAPER_3LINK  # noqa: E402

import pinfollow as pf  # noqa: E402
from pinfollow.batch.sweep.execute import SweepResult  # noqa: E402
from pinfollow.batch.sweep.plots import sweep_figure  # noqa: E402
from pinfollow.sim.plotting import axis_label, joint_panel, trajectory_figure  # noqa: E402

UNIT = r"\[[^\]]+\]"


def test_zoom_on_the_onset_is_scaled_to_the_data_it_shows():
    ref = pf.simulate(pf.load_config(PAPER_3LINK, {"simulation.duration": 6.0}))
    lf = pf.simulate(
        pf.load_config(
            PAPER_3LINK,
            {"simulation.duration": 6.0, "follower.type": "centralized", "weights.elbow": 0.05},
        )
    )
    runs = [(ref.t, ref.q, "--", "a"), (lf.t, lf.q, "-", "b")]
    fig, (full, zoom) = plt.subplots(1, 2)
    joint_panel(full, runs, ["hip", "shoulder", "elbow"], 6.0, "full")
    joint_panel(zoom, runs, ["hip", "shoulder", "elbow"], 0.5, "zoom", relative=True)
    # the zoom shows each joint's change since t = 0, its y axis fitted to 0-0.5 s
    shown = np.concatenate([(q - q[0])[t <= 0.5].ravel() for t, q, *_ in runs])
    lo, hi = shown.min(), shown.max()
    pad = 0.05 * (hi - lo)
    np.testing.assert_allclose(zoom.get_ylim(), (lo - pad, hi + pad), rtol=1e-12)
    assert zoom.get_xlim() == (0.0, 0.5)
    # no flat line: the joint that moves most spans most of the zoom's height, while on
    # the angles' own axis (radians apart) it would span under a tenth
    moves = max(np.ptp((q - q[0])[t <= 0.5], axis=0).max() for t, q, *_ in runs)
    assert moves > 0.5 * np.ptp(zoom.get_ylim())
    assert moves < 0.1 * np.ptp(full.get_ylim())
    assert "[rad]" in zoom.get_ylabel() and "[s]" in zoom.get_xlabel()
    plt.close(fig)


def test_axis_labels_carry_units():
    assert axis_label("distance_error") == "distance_error [m]"
    assert axis_label("time_to_reach") == "time_to_reach [s]"
    assert axis_label("mean_abs_qdot.hip") == "mean_abs_qdot.hip [rad/s or m/s]"
    # an agent's parameter: the unit its declaration gives (intent filter's α [1/s])
    assert axis_label("follower.alpha") == "follower.alpha [1/s]"
    assert axis_label("leader.weights.elbow") == "leader.weights.elbow [-]"
    assert axis_label("a_plugin_metric") == "a_plugin_metric [unit not declared]"


@pytest.mark.parametrize(
    "grid",
    [
        {"follower.alpha": [5.0, 10.0, 20.0]},
        {"follower.alpha": [5.0, 10.0], "leader.weights.elbow": [0.05, 0.5]},
    ],
)
def test_sweep_figure_axes_have_units(grid):
    keys = list(grid)
    rows = []
    for i, values in enumerate(np.array(np.meshgrid(*grid.values())).T.reshape(-1, len(keys))):
        rows.append(
            {"status": "done", **dict(zip(keys, values.tolist(), strict=True)), "distance_error": i}
        )
    fig = sweep_figure(SweepResult(grid=grid, rows=rows), "distance_error")
    labels = [a.get_xlabel() for a in fig.axes] + [a.get_ylabel() for a in fig.axes]
    labels = [lab for lab in labels if lab]
    assert len(labels) == (2 if len(keys) == 1 else 3)  # x, y (and the colour bar)
    import re

    for lab in labels:
        assert re.search(UNIT, lab), lab
    assert any("[1/s]" in lab for lab in labels) and any("[m]" in lab for lab in labels)
    plt.close(fig)


@pytest.fixture(scope="module")
def human_figure():
    scenario = pf.load_config(
        CONFIGS / "human_participant_elbow.yaml", {"simulation.duration": 14.0}
    )
    traj = pf.simulate(scenario)
    fig = trajectory_figure(
        traj,
        leader=scenario.partition.leader_names,
        follower=scenario.partition.follower_names,
    )
    fig.canvas.draw()
    yield traj, fig
    plt.close(fig)


def test_legends_of_the_ten_joint_human_cover_no_curve(human_figure):
    traj, fig = human_figure
    assert traj.q.shape[1] == 10
    legends = [a.get_legend() for a in fig.axes if a.get_legend()] + list(fig.legends)
    assert len(legends) == 3  # task position, error/estimate, joints
    renderer = fig.canvas.get_renderer()
    boxes = [lg.get_window_extent(renderer) for lg in legends]
    for ax in fig.axes:
        for line in ax.get_lines():
            x, y = line.get_data()
            pts = ax.transData.transform(np.column_stack([x, y])[np.isfinite(y)])
            for box in boxes:
                inside = (
                    (pts[:, 0] > box.x0)
                    & (pts[:, 0] < box.x1)
                    & (pts[:, 1] > box.y0)
                    & (pts[:, 1] < box.y1)
                )
                assert not inside.any(), f"a legend covers {line.get_label()!r}"


def test_task_error_is_drawn_over_the_intent_estimate(human_figure):
    _, fig = human_figure
    error_ax = next(a for a in fig.axes if "task error" in a.get_ylabel())
    estimate_ax = next(a for a in fig.axes if "intent estimate" in a.get_ylabel())
    # matplotlib draws axes by zorder: the error's axes last, over the estimate's band
    assert error_ax.get_zorder() > estimate_ax.get_zorder()
    assert not error_ax.patch.get_visible()  # and it does not paint the band over
    (band,) = estimate_ax.get_lines()
    assert band.get_alpha() < 1.0
