"""Figures of a run: task and joint trajectories (matplotlib, headless), and axis helpers.

The helpers are shared by the figures of ``pinfollow`` (trajectory.png, sweep.png) and of
``scripts/`` (fig. 3): :func:`axis_label` gives a metric or a config key its unit,
:func:`fit_y_to_visible` scales a zoomed panel's y axis to the data it shows.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..files.atomic import atomic_open  # noqa: E402
from .trajectory import Trajectory  # noqa: E402

#: Units of the metrics (docs/metrics.md; pinfollow/sim/metrics.py), by name or prefix.
METRIC_UNITS: dict[str, str] = {
    "distance_error": "m",
    "final_error": "m",
    "time_to_reach": "s",
    "path_deviation": "m/s",
    "mean_abs_q.": "rad or m",
    "mean_abs_qdot.": "rad/s or m/s",
    "joint_error": "rad",
    "task_error": "m",
    "nullspace_error": "rad",
    "min_sigma_leader": "m²",
    "min_sigma_task": "m²",
    "time_near_leader_singularity": "s",
    "time_near_task_singularity": "s",
}
#: Units of config keys that are not an agent's parameter, by dotted key or prefix.
KEY_UNITS: dict[str, str] = {
    "weights.": "-",
    "leader.weights.": "-",
    "follower.weights.": "-",
    "task.gain": "1/s",
    "task.target_duration": "s",
    "simulation.dt": "s",
    "simulation.duration": "s",
    "posture.gains.": "1/s",
}


def _lookup(name: str, table: dict[str, str]) -> str | None:
    if name in table:
        return table[name]
    prefixes = [k for k in table if k.endswith(".") and name.startswith(k)]
    return table[max(prefixes, key=len)] if prefixes else None


def parameter_unit(key: str) -> str | None:
    """The unit of an agent's parameter ``leader.X``/``follower.X``, from its declaration."""
    from ..agents.registry import declared_parameters
    from ..followers.registry import FOLLOWERS
    from ..leaders.registry import LEADERS

    section, _, name = key.partition(".")
    if section == "leader":
        classes: list[type] = list(LEADERS.types().values())
    elif section == "follower":
        classes = list(FOLLOWERS.types().values())
    else:
        return None
    for cls in classes:
        for param in declared_parameters(cls):
            if param.name == name:
                units = re.findall(r"\[([^\[\]]+)\]\s*\.?\s*$", param.doc)
                if units:
                    return units[-1]
    return None


def axis_label(name: str) -> str:
    """``name [unit]`` for a metric or a config key; ``[-]`` marks a pure number.

    A name whose unit is unknown (a plug-in's metric) gets ``[unit not declared]``, so a
    figure never shows a bare number without saying so.
    """
    unit = _lookup(name, METRIC_UNITS) or _lookup(name, KEY_UNITS) or parameter_unit(name)
    return f"{name} [{unit or 'unit not declared'}]"


def fit_y_to_visible(ax: plt.Axes, margin: float = 0.05) -> tuple[float, float]:
    """Scale ``ax``'s y axis to the points of its lines inside its current x range.

    Args:
        ax: Axes whose x limits are already set (a zoom).
        margin: Fraction of the data's span added above and below.

    Returns:
        The y limits set.
    """
    lo, hi = ax.get_xlim()
    ys = []
    for line in ax.get_lines():
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        sel = (x >= min(lo, hi)) & (x <= max(lo, hi)) & np.isfinite(y)
        ys.append(y[sel])
    data = np.concatenate(ys) if ys else np.zeros(0)
    if data.size == 0:
        return ax.get_ylim()
    y0, y1 = float(data.min()), float(data.max())
    pad = margin * (y1 - y0) if y1 > y0 else max(abs(y0), 1.0) * margin
    ax.set_ylim(y0 - pad, y1 + pad)
    return y0 - pad, y1 + pad


def joint_panel(
    ax: plt.Axes,
    runs: Sequence[tuple[np.ndarray, np.ndarray, str, str]],
    names: Sequence[str],
    t_max: float,
    title: str,
    relative: bool = False,
) -> None:
    """Joint angles of several runs over ``[0, t_max]`` (fig. 3 b), y scaled to what is shown.

    Args:
        ax: The axes.
        runs: ``(t, q, line style, label)`` per run: times [s], (K, n) angles [rad].
        names: The n joint names (one colour each).
        t_max: End of the time shown [s]; the y axis fits the data before it.
        title: The panel's title.
        relative: Draw each joint's change since its first sample, ``q(t) − q(0)`` [rad]:
            a zoom on the onset, where the joints move by hundredths of a radian from
            angles radians apart, would otherwise show flat lines.
    """
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for t, q, style, label in runs:
        sel = np.asarray(t) <= t_max
        q = np.asarray(q, dtype=float)
        q = q - q[0] if relative else q
        for i, name in enumerate(names):
            ax.plot(
                np.asarray(t)[sel],
                q[sel, i],
                style,
                color=colors[i % len(colors)],
                label=f"q{i + 1} {name}, {label}",
            )
    ax.set_xlim(0.0, t_max)
    fit_y_to_visible(ax)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle change q(t) − q(0) [rad]" if relative else "joint angle [rad]")
    ax.set_title(title)


#: Where a panel's legend goes: above the panel, left-aligned, as its title.
_ABOVE: dict = {"loc": "lower left", "bbox_to_anchor": (0.0, 1.0), "fontsize": 8, "frameon": False}


def plot_trajectory(
    traj: Trajectory,
    path: str | os.PathLike[str],
    *,
    leader: Sequence[str] = (),
    follower: Sequence[str] = (),
    title: str | None = None,
) -> Path:
    """Write :func:`trajectory_figure` to ``path`` (trajectory.png of ``pinfollow run``)."""
    path = Path(path)
    fig = trajectory_figure(traj, leader=leader, follower=follower, title=title)
    try:
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, dpi=120, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path


def trajectory_figure(
    traj: Trajectory,
    *,
    leader: Sequence[str] = (),
    follower: Sequence[str] = (),
    title: str | None = None,
) -> Figure:
    """A four-panel figure: task position vs target, error, joint positions, velocities.

    The error panel has two axes: ‖x − x_d‖ [m] on the left, drawn over the intent
    estimate ‖v_F‖ [m/s] on the right (translucent: a noisy estimate is a band). Leader
    joints are drawn solid, follower joints dashed, other joints dotted; a continuous
    joint is drawn by its angle (unwrapped over time). Legends sit outside the data:
    above the top panels, and one for the joints right of the figure.
    """
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True, layout="constrained")
    t = traj.t
    ax = axes[0, 0]
    for i, name in enumerate(traj.axes):
        (line,) = ax.plot(t, traj.x[:, i], label=f"{name}")
        ax.plot(t, traj.x_d[:, i], "--", color=line.get_color(), lw=1, alpha=0.7)
    ax.set_ylabel("task position [m]")
    # legends above their panel (titled), never on the curves
    ax.legend(title="end effector (dashed: target)", **_ABOVE, ncol=max(len(traj.axes), 1))

    ax = axes[0, 1]
    err = np.linalg.norm(traj.x - traj.x_d, axis=1)
    # the estimate is a velocity: its own axis, on the right
    speed = ax.twinx()
    vf = np.linalg.norm(traj.v_F, axis=1)
    (vf_line,) = speed.semilogy(
        t, np.where(vf > 0, vf, np.nan), color="tab:purple", lw=0.8, alpha=0.55, label="‖v_F‖ [m/s]"
    )
    speed.set_ylabel("intent estimate ‖v_F‖ [m/s]", color="tab:purple")
    speed.tick_params(axis="y", colors="tab:purple")
    (err_line,) = ax.semilogy(
        t, np.where(err > 0, err, np.nan), color="k", lw=1.4, label="‖x − x_d‖ [m]"
    )
    ax.set_ylabel("task error ‖x − x_d‖ [m]")
    # the error is drawn over the estimate (a noisy ‖v_F‖ is a band that would hide it)
    ax.set_zorder(speed.get_zorder() + 1)
    ax.patch.set_visible(False)
    ax.legend(handles=[err_line, vf_line], title="task error and intent estimate", **_ABOVE, ncol=2)

    def style(col: str) -> str:
        joint = col.split(".", 1)[1]
        base = joint.rsplit(".", 1)[0]
        if joint in leader or base in leader:
            return "-"
        if joint in follower or base in follower:
            return "--"
        return ":"

    q_names, positions = traj.positions(unwrap=True)  # continuous joints by their angle
    handles: list = []
    for ax, data, names, label in (
        (axes[1, 0], positions, q_names, "joint position [rad or m]"),
        (axes[1, 1], traj.qdot, traj.qdot_names, "joint velocity [rad/s or m/s]"),
    ):
        shown = [i for i, c in enumerate(names) if style(c) != ":" or not (leader or follower)]
        lines = [
            ax.plot(t, data[:, i], style(names[i]), label=names[i].split(".", 1)[1])[0]
            for i in shown
        ]
        handles = handles or lines
        ax.set_ylabel(label)
        ax.set_xlabel("time [s]")
    if handles:
        # one legend for both joint panels (same joints, same colours), right of the figure
        fig.legend(
            handles=handles,
            loc="outside right lower",
            fontsize=8,
            title="joints",
            ncol=1 if len(handles) <= 18 else 2,
        )
    axes[1, 0].set_title("joints (solid: leader, dashed: follower)")
    axes[1, 1].set_title("joint velocities")
    if title:
        fig.suptitle(title)
    return fig
