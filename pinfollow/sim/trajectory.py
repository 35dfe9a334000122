"""The record of a run: time, configuration, velocities, task position and intent estimate.

The CSV layout is a contract (one row per step ``k``, ``t_k = k·dt``; columns ``t``,
``q.<joint>``, ``qdot.<joint>``, ``x.<axis>``, ``xdot.<axis>``, ``vF.<axis>``,
``xd.<axis>``; a joint with several coordinates gets ``q.<joint>.<i>``). ``qdot``, ``xdot``
and ``vF`` on row ``k`` are the values used over the step from ``t_k`` to ``t_{k+1}``.

A continuous joint (a revolute joint without limits) has two configuration coordinates in
Pinocchio, ``(cos θ, sin θ)``, and one velocity. Its angle ``θ = atan2(sin, cos)`` in
(−π, π] [rad] is what a user reads: the CSV gives it as the joint's own column
``q.<joint>``, followed by the coordinates ``q.<joint>.0``, ``q.<joint>.1`` (what a replay
needs), and the metrics, the console summary and the plot show the angle
(:meth:`Trajectory.positions`). :meth:`Trajectory.read_csv` reads files with or without the
angle column.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError
from ..files.atomic import atomic_open
from ..files.csvtable import read_numeric_csv
from ..law.task import AXIS_NAMES
from .metrics import REACH_TOLERANCE, compute_metrics


def coordinate_names(model: pin.Model, prefix: str, tangent: bool) -> list[str]:
    """Column names of the configuration (``tangent=False``) or velocity coordinates."""
    names = []
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        n = joint.nv if tangent else joint.nq
        name = str(model.names[jid])
        if n == 1:
            names.append(f"{prefix}.{name}")
        else:
            names.extend(f"{prefix}.{name}.{i}" for i in range(n))
    return names


def angle_joints(q_names: list[str], qdot_names: list[str]) -> dict[str, tuple[int, int]]:
    """The continuous joints of a record: name → positions of ``cos θ``, ``sin θ`` in ``q``.

    A joint is continuous when it has exactly two configuration coordinates
    (``q.<joint>.0``, ``q.<joint>.1``) and one velocity (``qdot.<joint>``): of Pinocchio's
    joints only the unbounded revolute ones have that shape.
    """
    index = {name: i for i, name in enumerate(q_names)}
    velocities = set(qdot_names)
    out = {}
    for name, i in index.items():
        if not name.endswith(".0"):
            continue
        joint = name[len("q.") : -len(".0")]
        j = index.get(f"q.{joint}.1")
        if j is not None and f"q.{joint}.2" not in index and f"qdot.{joint}" in velocities:
            out[joint] = (i, j)
    return out


@dataclass
class Trajectory:
    """Arrays recorded by the kinematic loop, one row per time step.

    Attributes:
        t: Time [s], shape (K,).
        q: Configuration, shape (K, nq).
        qdot: Tangent velocity commanded over the step, shape (K, nv).
        x: Task position [m], shape (K, m).
        xdot: Task velocity ``J q̇`` over the step [m/s], shape (K, m).
        v_F: The follower's intent estimate used over the step [m/s], shape (K, m).
        x_d: The target held during the step [m], shape (K, m).
        q_names: Column names of ``q`` (``q.<joint>`` ...).
        qdot_names: Column names of ``qdot``.
        axes: Names of the task axes (``["x", "z"]``).
        extra: Further per-step columns (name → array of shape (K,)), written after the
            contract's columns (for example conditioning figures).
        info: Run facts that are not per-step (status, where a run stopped).
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    v_F: np.ndarray
    x_d: np.ndarray
    q_names: list[str]
    qdot_names: list[str]
    axes: list[str]
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def dt(self) -> float:
        """The time step [s] (0 for a run of one step)."""
        return float(self.t[1] - self.t[0]) if len(self) > 1 else 0.0

    def positions(self, unwrap: bool = False) -> tuple[list[str], np.ndarray]:
        """Joint positions as a user reads them: one column per coordinate, angles for continuous joints.

        A continuous joint's two coordinates ``(cos θ, sin θ)`` become its angle
        ``θ = atan2(sin θ, cos θ)`` [rad], named ``q.<joint>``; every other coordinate is
        kept as it is. The angle lies in (−π, π]; with ``unwrap`` it is made continuous in
        time instead (``numpy.unwrap``: for a plot of a joint that turns past ±π).

        Returns:
            The column names and the values (K, columns).
        """
        angles = angle_joints(self.q_names, self.qdot_names)
        if not angles:
            return list(self.q_names), self.q
        cos_index = {i: (joint, j) for joint, (i, j) in angles.items()}
        sin_index = {j for _, j in angles.values()}
        names, columns = [], []
        for i, name in enumerate(self.q_names):
            if i in cos_index:
                joint, j = cos_index[i]
                theta = np.arctan2(self.q[:, j], self.q[:, i])
                names.append(f"q.{joint}")
                columns.append(np.unwrap(theta) if unwrap and len(theta) else theta)
            elif i not in sin_index:
                names.append(name)
                columns.append(self.q[:, i])
        return names, np.column_stack(columns) if columns else np.zeros((len(self), 0))

    def _q_columns(self) -> tuple[list[str], list[np.ndarray]]:
        """The CSV's configuration columns: each continuous joint's angle before its coordinates."""
        angles = angle_joints(self.q_names, self.qdot_names)
        cos_index = {i: (joint, j) for joint, (i, j) in angles.items()}
        names: list[str] = []
        columns: list[np.ndarray] = []
        for i, name in enumerate(self.q_names):
            if i in cos_index:
                joint, j = cos_index[i]
                names.append(f"q.{joint}")
                columns.append(np.arctan2(self.q[:, j], self.q[:, i]))
            names.append(name)
            columns.append(self.q[:, i])
        return names, columns

    def columns(self) -> list[str]:
        """CSV column names, in the contract's order."""
        ax = self.axes
        cols = ["t", *self._q_columns()[0], *self.qdot_names]
        for prefix in ("x", "xdot", "vF", "xd"):
            cols += [f"{prefix}.{a}" for a in ax]
        return cols + list(self.extra)

    def table(self) -> np.ndarray:
        """All columns as one (K, C) array, in :meth:`columns` order."""
        q_cols = self._q_columns()[1]
        q = np.column_stack(q_cols) if q_cols else self.q
        parts = [self.t[:, None], q, self.qdot, self.x, self.xdot, self.v_F, self.x_d]
        parts += [np.asarray(v, dtype=float)[:, None] for v in self.extra.values()]
        return np.hstack(parts)

    def head(self, n: int) -> Trajectory:
        """The first ``n`` steps."""
        return Trajectory(
            self.t[:n],
            self.q[:n],
            self.qdot[:n],
            self.x[:n],
            self.xdot[:n],
            self.v_F[:n],
            self.x_d[:n],
            self.q_names,
            self.qdot_names,
            self.axes,
            {k: v[:n] for k, v in self.extra.items()},
            dict(self.info),
        )

    def write_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the CSV atomically (a temporary file renamed into place)."""
        path = Path(path)
        with atomic_open(path, newline="") as fh:
            csv.writer(fh).writerow(self.columns())
            # every number by repr (it reads back exactly), rows ended as csv.writer ends
            # them (\r\n); one join per row instead of csv.writer's per-field work
            fh.writelines(",".join(map(repr, row)) + "\r\n" for row in self.table().tolist())
        return path

    @classmethod
    def read_csv(cls, path: str | os.PathLike[str]) -> Trajectory:
        """Read a CSV written by :meth:`write_csv`.

        The file is read with :func:`pinfollow.files.csvtable.read_numeric_csv` (a binary or
        garbage file is refused by line and column, its content never quoted).

        Raises:
            PinfollowError: When the file is missing, not a numeric table, or lacks the
                contract's columns (the missing ones are named).
        """
        path = Path(path)
        header, data = read_numeric_csv(path, what="trajectory")
        col = {name: i for i, name in enumerate(header)}
        if "t" not in col:
            raise PinfollowError(f"{path}: no 't' column; not a trajectory written by pinfollow")

        def group(prefix: str) -> list[str]:
            return [h for h in header if h.startswith(prefix + ".")]

        axes = [h.split(".", 1)[1] for h in group("x")]
        if not axes or any(a not in AXIS_NAMES for a in axes) or len(set(axes)) != len(axes):
            raise PinfollowError(
                f"{path}: expected task position columns among x.x, x.y, x.z; "
                "not a trajectory written by pinfollow"
            )
        q_names, qdot_names = group("q"), group("qdot")
        known = {"t", *q_names, *qdot_names}
        # a continuous joint's angle column is computed from its two coordinates
        derived = {f"q.{joint}" for joint in angle_joints(q_names, qdot_names)}
        q_names = [name for name in q_names if name not in derived]
        for prefix in ("x", "xdot", "vF", "xd"):
            names = [f"{prefix}.{a}" for a in axes]
            missing = [n for n in names if n not in col]
            if missing:
                raise PinfollowError(f"{path}: missing columns {', '.join(missing)}")
            known.update(names)

        def take(names: list[str]) -> np.ndarray:
            return data[:, [col[n] for n in names]] if names else np.zeros((len(data), 0))

        return cls(
            t=data[:, col["t"]].copy(),
            q=take(q_names),
            qdot=take(qdot_names),
            x=take([f"x.{a}" for a in axes]),
            xdot=take([f"xdot.{a}" for a in axes]),
            v_F=take([f"vF.{a}" for a in axes]),
            x_d=take([f"xd.{a}" for a in axes]),
            q_names=q_names,
            qdot_names=qdot_names,
            axes=axes,
            extra={h: data[:, col[h]].copy() for h in header if h not in known},
        )

    def metrics(
        self, delta: float = REACH_TOLERANCE, n_targets: int | None = None
    ) -> dict[str, float]:
        """The paper's metrics of this run (docs/metrics.md); see :mod:`pinfollow.sim.metrics`."""
        return compute_metrics(self, delta=delta, n_targets=n_targets)
