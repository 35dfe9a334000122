"""What the participant's page draws: the chain from its base to the hand, in 2-D or 3-D.

The chain is the path of joints from the model's root to the task frame's joint, then
the task frame itself (the hand). A task on two world axes (the sagittal plane's ``x, z``
of the paper's arm) is drawn in those two axes; any other task in 3-D, seen by a fixed
perspective camera.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

#: Radius of the target drawn [m] (the paper's reach tolerance δ).
TARGET_RADIUS = 0.02
#: Margin around the chain's reach and the targets in the view [m].
VIEW_MARGIN = 0.05


class ChainView:
    """World positions of the chain's joints and hand for a configuration.

    Args:
        model: The Pinocchio model.
        frame_id: The task frame (the hand).
        axis_index: The task's world axes (indices into x, y, z).
    """

    def __init__(self, model: pin.Model, frame_id: int, axis_index: np.ndarray):
        self.model = model
        self.data = model.createData()
        self.frame_id = int(frame_id)
        joints = []
        j = int(model.frames[frame_id].parentJoint)
        while j > 0:
            joints.append(j)
            j = int(model.parents[j])
        self.joints = joints[::-1]  # from the root outwards
        axes = [int(a) for a in axis_index]
        self.dims = 2 if len(axes) == 2 else 3
        self.axes = axes if self.dims == 2 else [0, 1, 2]

    def points(self, q: np.ndarray) -> tuple[list[list[float]], list[float]]:
        """The chain's points (joints, then the hand) and the hand, in the drawn axes [m]."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacement(self.model, self.data, self.frame_id)
        ax = self.axes
        chain = [[float(self.data.oMi[j].translation[a]) for a in ax] for j in self.joints]
        hand = [float(self.data.oMf[self.frame_id].translation[a]) for a in ax]
        chain.append(hand)
        return chain, hand

    def target(self, x_d: np.ndarray | None, task_axes: np.ndarray, q: np.ndarray) -> Any:
        """The target in the drawn axes [m] (task axes the target leaves free: the hand's)."""
        if x_d is None or not np.all(np.isfinite(x_d)):
            return None
        if self.dims == 2:
            return [float(v) for v in x_d]
        _, hand = self.points(q)
        out = list(hand)
        for value, a in zip(x_d, task_axes, strict=True):
            out[int(a)] = float(value)
        return out

    def scene(self, q0: np.ndarray, targets: np.ndarray, task_axes: np.ndarray) -> dict[str, Any]:
        """The page's scene: dims and the view's bounds.

        The view holds the chain's base, the chain at ``q0`` and every target, with a
        margin of a quarter of the chain's length around them (the person's reach in front
        of the body, not the whole circle the chain could sweep).
        """
        chain, _ = self.points(q0)
        pts = np.asarray(chain)
        reach = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        shown = [pts]
        for x_d in targets:
            shown.append(np.asarray([self.target(x_d, task_axes, q0)], dtype=float))
        every = np.vstack(shown)
        margin = 0.25 * reach + VIEW_MARGIN
        lo, hi = every.min(axis=0) - margin, every.max(axis=0) + margin
        return {
            "dims": self.dims,
            "axes": ["xyz"[a] for a in self.axes],
            "bounds": {"min": lo.tolist(), "max": hi.tolist()},
            "target_radius": TARGET_RADIUS,
        }
