"""The paper's metrics (section V; docs/metrics.md) and errors against a reference run.

For a run of duration ``T`` over ``G`` targets, with ``e = x − x_d`` and ``δ`` the reach
tolerance (:data:`REACH_TOLERANCE`, 0.02 m):

* ``mean_abs_q.<joint>`` = (1/T)∫|q| dt, ``mean_abs_qdot.<joint>`` = (1/T)∫|q̇| dt
  (the paper's "hip utilization" is the hip's ``mean_abs_q``; its table prints the q̇ form);
  a continuous joint's ``q`` is its angle in (−π, π] (:meth:`Trajectory.positions`), a
  joint of several coordinates (a free flyer) gets one figure per coordinate;
* ``distance_error`` = (1/T)∫‖e‖ dt;
* ``time_to_reach`` = (1/G)∫[‖e‖ > δ] dt (time outside the tolerance, per target);
* ``path_deviation`` = (1/T)∫‖ẋ − (ẋᵀe/‖e‖²) e‖ dt (zero where ‖e‖ = 0);
* ``final_error`` = ‖e‖ at the end.

Integrals are left Riemann sums over the recorded steps: rows ``0 … K−2`` of a record of
``K`` rows (the last row is the final state, which no step follows), ``T = (K−1)·dt``.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from ..control.guard import DEFAULT_STALL_WINDOW
from ..errors import PinfollowError
from .conditioning import conditioning_metrics


class RecordedRun(Protocol):
    """What the metrics read of a run: a :class:`~pinfollow.sim.trajectory.Trajectory`.

    (A protocol rather than the class itself: ``Trajectory.metrics()`` calls this module,
    which therefore cannot import the trajectory's.)
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    x_d: np.ndarray
    qdot_names: list[str]
    extra: dict[str, np.ndarray]
    info: dict[str, Any]

    def __len__(self) -> int:
        """The number of recorded rows K."""

    @property
    def dt(self) -> float:
        """The time step [s]."""

    def positions(self) -> tuple[list[str], np.ndarray]:
        """Joint positions as a user reads them (a continuous joint by its angle)."""


#: Tolerance δ of the time-to-reach metric [m].
REACH_TOLERANCE = 0.02


def orthogonal_velocity(xdot: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Norm of the part of ``ẋ`` orthogonal to ``e``, row by row (0 where ``e = 0``)."""
    ee = np.einsum("ij,ij->i", e, e)
    proj = np.divide(np.einsum("ij,ij->i", xdot, e), ee, out=np.zeros_like(ee), where=ee > 0)
    return np.where(ee > 0, np.linalg.norm(xdot - proj[:, None] * e, axis=1), 0.0)


def compute_metrics(
    traj: RecordedRun, delta: float = REACH_TOLERANCE, n_targets: int | None = None
) -> dict[str, float]:
    """The paper's metrics of a trajectory (see the module docstring).

    Args:
        traj: A recorded run with at least two rows.
        delta: Tolerance δ of ``time_to_reach`` [m].
        n_targets: G; default ``traj.info["n_targets"]``, else the number of distinct
            consecutive targets in ``x_d``.
    """
    if len(traj) < 2:
        raise PinfollowError("metrics need a trajectory of at least two rows")
    dt = traj.dt
    body = slice(0, len(traj) - 1)
    T = dt * (len(traj) - 1)
    e = traj.x - traj.x_d
    err = np.linalg.norm(e, axis=1)
    if n_targets is None:
        n_targets = int(traj.info.get("n_targets", 0)) or _count_targets(traj.x_d)
    out: dict[str, float] = {
        "final_error": float(err[-1]),
        "distance_error": float(err[body].sum() * dt / T),
        "time_to_reach": float((err[body] > delta).sum() * dt / n_targets),
        "path_deviation": float(orthogonal_velocity(traj.xdot[body], e[body]).sum() * dt / T),
    }
    names, positions = traj.positions()  # a continuous joint by its angle
    for i, col in enumerate(names):
        out[f"mean_abs_q.{col[2:]}"] = float(np.abs(positions[body, i]).sum() * dt / T)
    for i, col in enumerate(traj.qdot_names):
        out[f"mean_abs_qdot.{col[5:]}"] = float(np.abs(traj.qdot[body, i]).sum() * dt / T)
    threshold = traj.info.get("singular_threshold")
    if threshold is not None:
        window = float(traj.info.get("stall_window", DEFAULT_STALL_WINDOW))
        if "sigma_leader" in traj.extra:
            out.update(
                conditioning_metrics(
                    traj.t, traj.x, traj.x_d, traj.extra["sigma_leader"],
                    traj.extra["sigma_task"], float(threshold), delta, window,
                )
            )  # fmt: skip
    return out


def _count_targets(x_d: np.ndarray) -> int:
    changes = np.any(np.diff(x_d, axis=0) != 0, axis=1)
    return int(changes.sum()) + 1


def joint_error(traj: RecordedRun, reference: RecordedRun) -> float:
    """Mean joint-space distance to a reference run, (1/T)∫‖q − q_ref‖ dt (figs. 2–3)."""
    if traj.q.shape != reference.q.shape:
        raise PinfollowError(
            f"runs differ in shape: {traj.q.shape} vs reference {reference.q.shape}"
        )
    d = np.linalg.norm(traj.q[:-1] - reference.q[:-1], axis=1)
    return float(d.mean())


def task_error(traj: RecordedRun, reference: RecordedRun) -> float:
    """Mean task-space distance to a reference run, (1/T)∫‖x − x_ref‖ dt."""
    if traj.x.shape != reference.x.shape:
        raise PinfollowError(
            f"runs differ in shape: {traj.x.shape} vs reference {reference.x.shape}"
        )
    return float(np.linalg.norm(traj.x[:-1] - reference.x[:-1], axis=1).mean())
