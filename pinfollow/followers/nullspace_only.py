"""PC-N: the intent filter without its synergy term (``v_F = 0``)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..inverse import DEFAULT_DAMPING, Damping
from ..partition import JointPartition
from ..posture import Posture
from ..task import FrameTask
from .intent_filter import IntentFilterFollower


class NullspaceOnlyFollower(IntentFilterFollower):
    """Eq. 6 line 2 without the synergy term: ``q̇_F = N_F q̂̇`` (``v_F`` held at zero).

    The same arguments as :class:`IntentFilterFollower`, with ``use_synergy=False``
    (``alpha`` is accepted and kept, and has no effect; so is ``v_F0``).
    """

    type_name = "nullspace-only"
    condition = "PC-N"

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
            use_synergy=False, damping=damping, v_F0=v_F0, fast=fast,
        )  # fmt: skip
