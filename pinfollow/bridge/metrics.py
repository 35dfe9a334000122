"""The paper's metrics (:mod:`pinfollow.sim.metrics`) over a stream of rows, in bounded memory.

:class:`StreamMetrics` gets one trajectory row at a time and keeps only sums, the
previous row and, for the stall detection of :mod:`pinfollow.sim.conditioning`, the flags of
the last ``stall_window`` seconds. On a run of uniform steps it gives what
:func:`pinfollow.sim.metrics.compute_metrics` gives on the whole trajectory (left Riemann
sums over rows ``0 … K−2``, ``T = (K−1)·dt``; tested to 1e-9). Rows of a bridge log
need not be uniform: row ``k`` is weighted by ``t_{k+1} − t_k``, or by the nominal step
when a gap (a lost link, a new session) follows it.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from ..sim.metrics import REACH_TOLERANCE


class StreamMetrics:
    """Accumulate the metrics of ``pinfollow run`` row by row.

    Args:
        q_names: Column names of ``q`` (``q.<joint>``).
        qdot_names: Column names of ``qdot``.
        n_targets: G of ``time_to_reach``.
        dt: The nominal step [s] (weight of a row before a gap; stall window in rows).
        delta: Tolerance δ [m].
        singular_threshold: σ below which the leader or the task is near-singular, or
            ``None`` for a log without ``sigma_*`` columns (no conditioning metrics).
        stall_window: Judged end of each target's hold [s].
    """

    def __init__(
        self,
        q_names: list[str],
        qdot_names: list[str],
        n_targets: int,
        dt: float,
        *,
        delta: float = REACH_TOLERANCE,
        singular_threshold: float | None = None,
        stall_window: float = 2.0,
    ):
        self.q_names, self.qdot_names = list(q_names), list(qdot_names)
        self.n_targets = max(1, int(n_targets))
        self.dt = float(dt)
        self.delta = float(delta)
        self.threshold = singular_threshold
        self.rows = 0
        self.T = 0.0
        self._dist = 0.0
        self._outside = 0.0
        self._path = 0.0
        self._abs_q = np.zeros(len(q_names))
        self._abs_qdot = np.zeros(len(qdot_names))
        self._prev: tuple | None = None  # (t, q, qdot, e, xdot, err, near_L, near_T)
        self._final_error = math.nan
        n_win = max(1, int(round(stall_window / dt))) if dt > 0 else 1
        self._window: collections.deque[tuple[bool, bool]] = collections.deque(maxlen=n_win)
        self._hold_xd: np.ndarray | None = None
        self._hold_last_t = 0.0
        self._stalls: list[float] = []
        self._min_sL = math.inf
        self._min_sT = math.inf
        self._seen_sigma = False
        self._near_L = 0.0
        self._near_T = 0.0

    def add(
        self,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        x: np.ndarray,
        xdot: np.ndarray,
        x_d: np.ndarray,
        *,
        sigma_leader: float = math.nan,
        sigma_task: float = math.nan,
        gap_before: bool = False,
    ) -> None:
        """One row (its values as in trajectory.csv).

        Args:
            t: Time [s].
            q: Configuration.
            qdot: Velocity over the step after ``t``.
            x: Task position [m].
            xdot: Task velocity over the step [m/s].
            x_d: Target [m].
            sigma_leader: The guard's σ_L of this row (nan: none).
            sigma_task: The guard's σ_task of this row.
            gap_before: A gap precedes this row: the previous row is weighted by the
                nominal step, not by the time between them.
        """
        e = np.asarray(x, dtype=float) - np.asarray(x_d, dtype=float)
        err = float(math.sqrt(float(e @ e)))
        near_L = near_T = False
        if self.threshold is not None:
            if math.isfinite(sigma_leader) or math.isfinite(sigma_task):
                self._seen_sigma = True
            self._min_sL = (
                min(self._min_sL, sigma_leader) if sigma_leader == sigma_leader else self._min_sL
            )
            self._min_sT = (
                min(self._min_sT, sigma_task) if sigma_task == sigma_task else self._min_sT
            )
            near_L = sigma_leader < self.threshold  # nan counts as not near
            near_T = sigma_task < self.threshold
            xd = np.asarray(x_d, dtype=float)
            if self._hold_xd is not None and np.any(xd != self._hold_xd):
                self._close_hold()
            if self._hold_xd is None:
                self._hold_xd = xd.copy()
            self._window.append((err > self.delta, near_L))
            self._hold_last_t = float(t)
        if self._prev is not None:
            pt, pq, pqd, pe, pxd, perr, pnl, pnt = self._prev
            w = self.dt if gap_before else float(t) - pt
            self._accumulate(w, pq, pqd, pe, pxd, perr, pnl, pnt)
        self._prev = (
            float(t),
            np.array(q, dtype=float),
            np.array(qdot, dtype=float),
            e,
            np.array(xdot, dtype=float),
            err,
            near_L,
            near_T,
        )
        self._final_error = err
        self.rows += 1

    def _accumulate(self, w, q, qdot, e, xdot, err, near_L, near_T) -> None:  # noqa: ANN001
        self.T += w
        self._dist += err * w
        self._outside += w if err > self.delta else 0.0
        ee = float(e @ e)
        if ee > 0:
            orth = xdot - (float(xdot @ e) / ee) * e
            self._path += math.sqrt(float(orth @ orth)) * w
        self._abs_q += np.abs(q) * w
        self._abs_qdot += np.abs(qdot) * w
        self._near_L += w if near_L else 0.0
        self._near_T += w if near_T else 0.0

    def _close_hold(self) -> None:
        if self._window:
            outside = all(o for o, _ in self._window)
            near = sum(1 for _, n in self._window if n) / len(self._window)
            if outside and near >= 0.5:
                self._stalls.append(self._hold_last_t)
        self._window.clear()
        self._hold_xd = None

    def result(self) -> dict[str, float]:
        """The metrics so far, keyed as in metrics.json (empty with fewer than two rows)."""
        if self.rows < 2 or self.T <= 0:
            return {}
        T = self.T
        out: dict[str, float] = {
            "final_error": self._final_error,
            "distance_error": self._dist / T,
            "time_to_reach": self._outside / self.n_targets,
            "path_deviation": self._path / T,
        }
        for name, v in zip(self.q_names, self._abs_q, strict=True):
            out[f"mean_abs_q.{name[2:]}"] = float(v / T)
        for name, v in zip(self.qdot_names, self._abs_qdot, strict=True):
            out[f"mean_abs_qdot.{name[5:]}"] = float(v / T)
        if self.threshold is not None and self._seen_sigma:
            stalls = list(self._stalls)
            if self._window:  # the hold still open at the end
                outside = all(o for o, _ in self._window)
                near = sum(1 for _, n in self._window if n) / len(self._window)
                if outside and near >= 0.5:
                    stalls.append(self._hold_last_t)
            out.update(
                min_sigma_leader=self._min_sL if math.isfinite(self._min_sL) else math.nan,
                min_sigma_task=self._min_sT if math.isfinite(self._min_sT) else math.nan,
                time_near_leader_singularity=self._near_L,
                time_near_task_singularity=self._near_T,
                stalled_at_leader_singularity=1.0 if stalls else 0.0,
                stalled_targets=float(len(stalls)),
            )
            if stalls:
                out["stall_time"] = stalls[0]
        return out
