"""The task: world position of a frame on chosen axes, and its Jacobian (eq. 1)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError, UnknownFrameError

AXIS_NAMES = ("x", "y", "z")


def task_velocity(x: np.ndarray, x_d: np.ndarray, gain: float) -> np.ndarray:
    """The leader's intended task velocity ``v_L = −γ (x − x_d)`` (eq. 2) [m/s].

    Args:
        x: Task position (m,) [m].
        x_d: Target (m,) [m].
        gain: γ [1/s].
    """
    return -gain * (x - x_d)


class FrameTask:
    """Position of a frame in the world, restricted to some world axes.

    ``x(q)`` is ``oMf.translation[axes]`` and ``J(q)`` the matching rows of the linear
    part of the frame Jacobian in ``LOCAL_WORLD_ALIGNED`` (the frame's origin, world
    axes), so that ``ẋ = J q̇`` (eq. 1) holds for any tangent velocity ``q̇``.

    Attributes:
        frame: Name of the frame.
        frame_id: Its index in the model.
        axes: Names of the world axes kept (``["x", "z"]``).
        axis_index: Their indices (0, 1, 2), in the same order.
    """

    def __init__(self, model: pin.Model, frame: str, axes: Sequence[str] = AXIS_NAMES):
        frames = [str(f.name) for f in model.frames]
        if not isinstance(frame, str) or not model.existFrame(frame):
            raise UnknownFrameError(str(frame), frames)
        self.frame = frame
        self.frame_id = int(model.getFrameId(frame))
        if isinstance(axes, str):
            axes = list(axes)
        axes = [str(a).lower() for a in axes]
        bad = [a for a in axes if a not in AXIS_NAMES]
        if bad or not axes or len(set(axes)) != len(axes):
            raise PinfollowError(
                f"task axes must be distinct names among x, y, z; got {list(axes)}"
            )
        self.axes = axes
        self.axis_index = np.array([AXIS_NAMES.index(a) for a in axes], dtype=np.intp)
        self.axis_index.setflags(write=False)

    @property
    def dim(self) -> int:
        """Task dimension m."""
        return int(self.axis_index.size)

    def evaluate(
        self, model: pin.Model, data: pin.Data, q: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Task position (m,) [m] and Jacobian (m × nv) at ``q``.

        One call of ``pin.computeFrameJacobian``, which also runs the forward kinematics
        of the frame, so the returned position and Jacobian belong to the same ``q``.
        """
        J6 = pin.computeFrameJacobian(model, data, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        x = data.oMf[self.frame_id].translation[self.axis_index]
        return x, J6[self.axis_index]

    def position(self, model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """Task position (m,) [m] at ``q``."""
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[self.frame_id].translation[self.axis_index].copy()

    def __repr__(self) -> str:
        return f"FrameTask(frame={self.frame!r}, axes={self.axes})"
