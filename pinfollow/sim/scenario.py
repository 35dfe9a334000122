"""A scenario: everything one run needs, wired together."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..control.controller import Controller
from ..followers.base import Follower
from ..law.partition import JointPartition
from ..law.posture import Posture
from ..law.task import FrameTask
from ..leaders.base import Leader
from ..models.robot import Robot
from .noise import MeasurementModel


@dataclass
class Scenario:
    """The robot, the split of its joints, the task, both agents and the schedule.

    Attributes:
        robot: The loaded model.
        partition: Leader and follower joints.
        task: Task frame and axes.
        posture: Preferred posture ``q̂`` and gains ``K``.
        leader: The leader agent (``command(q, x_d, t)``).
        follower: The follower agent, bare (``step(q, xdot, dt)``).
        controller: What the loop (and a real-time caller) drives: the follower behind
            the safety stage (:class:`~pinfollow.control.guard.Guard`) when the config's guard is
            on, else a plain :class:`~pinfollow.control.controller.Controller` of it. Default:
            ``Controller(follower)``. It must drive ``follower``.
        targets: Targets (G × m) [m], reached for in sequence.
        target_duration: How long each target is held [s].
        dt: Time step [s].
        duration: Length of the run [s].
        q0: Initial configuration (nq,).
        measurement: The simulated sensor of the follower's ``ẋ`` (noise, bias, delay),
            or ``None`` for a perfect one.
        config: The resolved configuration (what ``config.yaml`` of a run holds).
        source: The config file, if the scenario came from one.
        leader_speed_limit: Velocity limits [rad/s or m/s] of the leader's tangent
            coordinates that a simulated leader keeps to (its command is scaled down,
            direction kept, when a coordinate would exceed its limit), or ``None``.
        out_of_reach: Indices of the targets outside the chain's reach
            (:mod:`pinfollow.law.reach`).
    """

    robot: Robot
    partition: JointPartition
    task: FrameTask
    posture: Posture
    leader: Leader
    follower: Follower
    targets: np.ndarray
    target_duration: float
    dt: float
    duration: float
    q0: np.ndarray
    measurement: MeasurementModel | None = None
    config: dict[str, Any] = field(default_factory=dict)
    source: Path | None = None
    controller: Controller = None  # type: ignore[assignment]  # set in __post_init__
    leader_speed_limit: np.ndarray | None = None
    out_of_reach: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.controller is None:
            self.controller = Controller(self.follower)

    @property
    def n_steps(self) -> int:
        """Number of integration steps, ``round(duration / dt)``."""
        return int(round(self.duration / self.dt))

    def target_at(self, t: float) -> np.ndarray:
        """The target shown at time ``t``: target ``floor(t / target_duration)``, the last after the end."""
        k = int(np.floor(t / self.target_duration + 1e-9)) if self.target_duration > 0 else 0
        return self.targets[min(max(k, 0), len(self.targets) - 1)]

    def targets_at(self, t: np.ndarray) -> np.ndarray:
        """:meth:`target_at` of every time of ``t`` (K,) at once, (K × m)."""
        t = np.asarray(t, dtype=float)
        if self.target_duration > 0:
            k = np.floor(t / self.target_duration + 1e-9).astype(np.int64)
        else:
            k = np.zeros(t.shape, dtype=np.int64)
        return self.targets[np.clip(k, 0, len(self.targets) - 1)]
