"""PC-S: the intent filter without its null-space term."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..inverse import DEFAULT_DAMPING, Damping
from ..partition import JointPartition
from ..posture import Posture
from ..task import FrameTask
from .intent_filter import IntentFilterFollower


class SynergyOnlyFollower(IntentFilterFollower):
    """Eq. 6 line 2 without the null-space term: ``q̇_F = J_F# v_F``.

    The same estimate ``v_F`` as :class:`IntentFilterFollower` (and the same arguments),
    with ``use_nullspace=False``.
    """

    type_name = "synergy-only"
    condition = "PC-S"

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        weights: np.ndarray,
        alpha: float,
        *,
        damping: Damping = DEFAULT_DAMPING,
        v_F0: np.ndarray | None = None,
        fast: bool | None = None,
    ):
        super().__init__(
            model, partition, task, posture, weights, alpha,
            use_nullspace=False, damping=damping, v_F0=v_F0, fast=fast,
        )  # fmt: skip
