"""A scenario: everything one run needs, wired together."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .followers import Follower
from .partition import JointPartition
from .posture import Posture
from .robot import Robot
from .task import FrameTask


@dataclass
class Scenario:
    """The robot, the split of its joints, the task, both agents and the schedule.

    Attributes:
        robot: The loaded model.
        partition: Leader and follower joints.
        task: Task frame and axes.
        posture: Preferred posture ``q̂`` and gains ``K``.
        leader: The leader agent (``command(q, x_d, t)``).
        follower: The follower agent (``step(q, xdot, dt)``).
        targets: Targets (G × m) [m], reached for in sequence.
        target_duration: How long each target is held [s].
        dt: Time step [s].
        duration: Length of the run [s].
        q0: Initial configuration (nq,).
        config: The resolved configuration (what ``config.yaml`` of a run holds).
        source: The config file, if the scenario came from one.
    """

    robot: Robot
    partition: JointPartition
    task: FrameTask
    posture: Posture
    leader: Any
    follower: Follower
    targets: np.ndarray
    target_duration: float
    dt: float
    duration: float
    q0: np.ndarray
    config: dict[str, Any] = field(default_factory=dict)
    source: Path | None = None

    @property
    def n_steps(self) -> int:
        """Number of integration steps, ``round(duration / dt)``."""
        return int(round(self.duration / self.dt))

    def target_at(self, t: float) -> np.ndarray:
        """The target shown at time ``t``: target ``floor(t / target_duration)``, the last after the end."""
        k = int(np.floor(t / self.target_duration + 1e-9)) if self.target_duration > 0 else 0
        return self.targets[min(max(k, 0), len(self.targets) - 1)]
