"""The follower joints moved by a simulated participant itself (condition HC)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError
from ..partition import JointPartition
from ..posture import Posture
from ..task import FrameTask
from .base import Follower

if TYPE_CHECKING:
    from ..leaders.simulated_human import SimulatedHuman


class ParticipantJoints(Follower):
    """The follower joints moved by the participant itself (condition HC, centralized).

    Returns the follower rows of the participant's last full plan
    (:class:`~pinfollow.leaders.SimulatedHuman` in mode ``"all"``); the loop asks the
    leader first. Not a config type: a simulated participant puts it in place of a
    centralized follower.
    """

    #: It carries out the participant's plan, made with the target (a device's follower
    #: could not: :mod:`pinfollow.bridge` refuses such a follower).
    knows_target = True

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        human: SimulatedHuman,
    ):
        super().__init__(model, partition, task, posture)
        if human.mode != "all":
            raise PinfollowError("ParticipantJoints needs a participant planning all joints")
        self.human = human

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102 (documented in Follower)
        self.check_measurement(q, xdot, dt)
        return np.array(self.human.last_plan[self.partition.follower_slice])
