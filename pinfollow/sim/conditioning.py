"""Conditioning of a run: time near singularities and stalls at a leader singularity.

The guard (:mod:`pinfollow.control.guard`) records per step ``sigma_leader`` = σ_min(J_L W_L⁻¹ J_Lᵀ)
and ``sigma_task`` = σ_min(J W⁻¹ Jᵀ). Near a leader singularity (σ_L → 0) the leader
cannot move the task along the singular direction, so the follower's estimate, driven by
``ẋ`` (eq. 6 line 3), loses its drive there: the run can stall (docs/method.md, "Theory
to test against"). This module finds that failure in a recorded trajectory instead of
hiding it.

A target *stalled at a leader singularity* when, over the last ``window`` seconds of its
hold, the error stayed above δ and σ_L was below the threshold for at least half of
the window's steps.
"""

from __future__ import annotations

import numpy as np


def conditioning_metrics(
    t: np.ndarray,
    x: np.ndarray,
    x_d: np.ndarray,
    sigma_leader: np.ndarray,
    sigma_task: np.ndarray,
    threshold: float,
    delta: float,
    window: float,
) -> dict[str, float]:
    """Conditioning figures of a run recorded with ``sigma_leader``/``sigma_task`` columns.

    Args:
        t: Time of each recorded row [s] (K,); fewer than two rows give no figures.
        x: Task position (K, m) [m].
        x_d: Target (K, m) [m].
        sigma_leader: σ_min(J_L W_L⁻¹ J_Lᵀ) per row (K,).
        sigma_task: σ_min(J W⁻¹ Jᵀ) per row (K,).
        threshold: σ below which the leader or the task counts as near-singular.
        delta: Task tolerance δ [m] (:data:`pinfollow.sim.metrics.REACH_TOLERANCE`).
        window: Length of the judged end of each target's hold [s]
            (:data:`pinfollow.control.guard.DEFAULT_STALL_WINDOW` by default).

    Returns:
        ``min_sigma_leader``, ``min_sigma_task``, ``time_near_leader_singularity`` [s],
        ``time_near_task_singularity`` [s], ``stalled_at_leader_singularity`` (1.0 or
        0.0), ``stalled_targets`` (how many) and ``stall_time`` [s] (when the first
        stalled target's hold ended, ``nan`` without a stall).
    """
    if len(t) < 2:
        return {}
    dt = float(t[1] - t[0])
    body = slice(0, len(t) - 1)
    sL = np.asarray(sigma_leader, dtype=float)
    sT = np.asarray(sigma_task, dtype=float)
    near_L = np.nan_to_num(sL, nan=np.inf) < threshold
    near_T = np.nan_to_num(sT, nan=np.inf) < threshold
    err = np.linalg.norm(x - x_d, axis=1)
    stalls = []
    for start, stop in _holds(x_d):
        n_win = max(1, int(round(window / dt))) if dt > 0 else 1
        lo = max(start, stop - n_win)
        if np.all(err[lo:stop] > delta) and near_L[lo:stop].mean() >= 0.5:
            stalls.append(stop - 1)
    out = {
        "min_sigma_leader": float(np.nanmin(sL)) if np.any(np.isfinite(sL)) else float("nan"),
        "min_sigma_task": float(np.nanmin(sT)) if np.any(np.isfinite(sT)) else float("nan"),
        "time_near_leader_singularity": float(near_L[body].sum() * dt),
        "time_near_task_singularity": float(near_T[body].sum() * dt),
        "stalled_at_leader_singularity": 1.0 if stalls else 0.0,
        "stalled_targets": float(len(stalls)),
    }
    if stalls:
        out["stall_time"] = float(t[stalls[0]])
    return out


def _holds(x_d: np.ndarray) -> list[tuple[int, int]]:
    """Row ranges ``[start, stop)`` over which the target stays the same."""
    change = np.flatnonzero(np.any(np.diff(x_d, axis=0) != 0, axis=1)) + 1
    edges = [0, *change.tolist(), len(x_d)]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def stall_message(metrics: dict[str, float]) -> str | None:
    """A one-line report of a stall at a leader singularity, or ``None``."""
    if not metrics.get("stalled_at_leader_singularity"):
        return None
    return (
        f"stalled at a leader singularity: {int(metrics['stalled_targets'])} target(s) not "
        f"reached, the first by t = {metrics['stall_time']:.3g} s; the leader was near-singular "
        f"for {metrics['time_near_leader_singularity']:.3g} s (min sigma_leader = "
        f"{metrics['min_sigma_leader']:.3g}), where the follower's intent estimate has no "
        "drive along the singular direction"
    )
