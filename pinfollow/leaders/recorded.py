"""A recorded leader: replays leader joint angles over time (e.g. motion capture)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..agents.base import AgentContext
from ..agents.human import read_recording
from ..agents.parameters import Parameter
from ..errors import PinfollowError
from ..law.partition import JointPartition
from ..law.posture import Posture
from ..law.task import FrameTask
from .base import Leader

if TYPE_CHECKING:
    from typing_extensions import Self

RECORDING = Parameter(
    "recording",
    "path",
    "A CSV of leader joint angles over time (below), relative to the config.",
)


class RecordedLeader(Leader):
    """Replays recorded leader joint angles in open loop (no task feedback).

    ``q̇_L,k = (q_rec(t_k + dt) − q_rec(t_k)) / dt`` with ``q_rec`` the linear
    interpolation of the samples (held at the ends), so a run started at
    ``q_L(0) = q_rec(0)`` passes through ``q_rec(t_k)`` at every step: under the
    forward-Euler loop ``q_L(t_k) = q_rec(t_k)`` exactly.

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints (one-coordinate leader joints).
        task: The task frame and axes.
        posture: q̂ and K (unused: a recording has no posture term).
        times: Sample times (K,) [s], increasing.
        angles: Samples (K × l) [rad or m].
        dt: The loop's time step [s].
    """

    type_name = "recorded"
    parameters = (RECORDING,)

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        times: np.ndarray,
        angles: np.ndarray,
        dt: float,
    ):
        super().__init__(model, partition, task, posture)
        times = np.asarray(times, dtype=float)
        angles = np.asarray(angles, dtype=float).reshape(times.size, -1)
        if angles.shape[1] != partition.n_leader:
            raise PinfollowError(
                f"a recording of {angles.shape[1]} joints for {partition.n_leader} leader coordinates"
            )
        if not dt > 0:
            raise PinfollowError(f"dt must be positive; got {dt!r}")
        self.times, self.angles, self.dt = times, angles, float(dt)

    @classmethod
    def from_config(cls, ctx: AgentContext, params: Mapping[str, Any]) -> Self:
        """The recording of ``leader.recording`` (one-coordinate leader joints), at the loop's dt."""
        model, partition = ctx.model, ctx.partition
        for name in partition.leader_names:
            joint = model.joints[model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ctx.error("recording", f"joint {name!r} has more than one coordinate")
        with ctx.located("recording"):
            # a run needs the samples up to its end only
            until = ctx.duration + ctx.dt
            times, angles = read_recording(params["recording"], partition.leader_names, until=until)
            return cls(ctx.model, partition, ctx.task, ctx.posture, times, angles, ctx.dt)

    def position(self, t: float) -> np.ndarray:
        """The recorded leader angles at ``t`` (linear interpolation) (l,)."""
        return np.array([np.interp(t, self.times, a) for a in self.angles.T])

    def initial_positions(self) -> dict[str, float]:
        """The recording's first sample: the leader joints' initial values."""
        start = self.position(0.0)
        names = self.partition.leader_names
        return {name: float(value) for name, value in zip(names, start, strict=True)}

    def command(self, q: np.ndarray, x_d: np.ndarray, t: float) -> np.ndarray:
        """Forward difference of the recording over the coming step (l,) [rad/s]."""
        return (self.position(t + self.dt) - self.position(t)) / self.dt
