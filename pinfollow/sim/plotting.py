"""Figures of a run: task and joint trajectories (matplotlib, headless)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..files.atomic import atomic_open  # noqa: E402
from .trajectory import Trajectory  # noqa: E402


def plot_trajectory(
    traj: Trajectory,
    path: str | os.PathLike[str],
    *,
    leader: Sequence[str] = (),
    follower: Sequence[str] = (),
    title: str | None = None,
) -> Path:
    """Write a four-panel figure: task position vs target, error, joint positions, velocities.

    The error panel has two axes: ‖x − x_d‖ [m] on the left, the intent estimate ‖v_F‖
    [m/s] on the right. Leader joints are drawn solid, follower joints dashed, other
    joints dotted; a continuous joint is drawn by its angle (unwrapped over time).
    """
    path = Path(path)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    t = traj.t
    ax = axes[0, 0]
    for i, name in enumerate(traj.axes):
        (line,) = ax.plot(t, traj.x[:, i], label=f"{name}")
        ax.plot(t, traj.x_d[:, i], "--", color=line.get_color(), lw=1, alpha=0.7)
    ax.set_ylabel("task position [m]")
    ax.set_title("end effector (dashed: target)")
    ax.legend(loc="best", fontsize=8)

    ax = axes[0, 1]
    err = np.linalg.norm(traj.x - traj.x_d, axis=1)
    (err_line,) = ax.semilogy(t, np.where(err > 0, err, np.nan), color="k", label="‖x − x_d‖ [m]")
    ax.set_ylabel("task error ‖x − x_d‖ [m]")
    # the estimate is a velocity: its own axis, on the right
    speed = ax.twinx()
    vf = np.linalg.norm(traj.v_F, axis=1)
    (vf_line,) = speed.semilogy(
        t, np.where(vf > 0, vf, np.nan), color="tab:purple", lw=1, label="‖v_F‖ [m/s]"
    )
    speed.set_ylabel("intent estimate ‖v_F‖ [m/s]", color="tab:purple")
    speed.tick_params(axis="y", colors="tab:purple")
    ax.set_title("task error and intent estimate")
    ax.legend(handles=[err_line, vf_line], loc="best", fontsize=8)

    def style(col: str) -> str:
        joint = col.split(".", 1)[1]
        base = joint.rsplit(".", 1)[0]
        if joint in leader or base in leader:
            return "-"
        if joint in follower or base in follower:
            return "--"
        return ":"

    q_names, positions = traj.positions(unwrap=True)  # continuous joints by their angle
    for ax, data, names, label in (
        (axes[1, 0], positions, q_names, "joint position [rad or m]"),
        (axes[1, 1], traj.qdot, traj.qdot_names, "joint velocity [rad/s or m/s]"),
    ):
        shown = [i for i, c in enumerate(names) if style(c) != ":" or not (leader or follower)]
        for i in shown:
            ax.plot(t, data[:, i], style(names[i]), label=names[i].split(".", 1)[1])
        ax.set_ylabel(label)
        ax.set_xlabel("time [s]")
        if len(shown) <= 12:
            ax.legend(loc="best", fontsize=8)
    axes[1, 0].set_title("joints (solid: leader, dashed: follower)")
    axes[1, 1].set_title("joint velocities")
    if title:
        fig.suptitle(title)
    try:
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, dpi=120, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path
