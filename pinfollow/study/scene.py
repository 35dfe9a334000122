"""What the participant's page draws: the chain from its base to the hand, in 2-D or 3-D.

The chain is the path of joints from the model's root to the task frame's joint, then
the task frame itself (the hand). A planar chain — a task on two world axes (the sagittal
plane's ``x, z`` of the paper's arm) and a chain that moves only in that plane
(:func:`moves_in_plane`) — is drawn in those two axes; any other in 3-D, seen by a fixed
perspective (pinhole) camera behind the person, over the shoulder of the reaching arm
(:func:`camera`): the person's right is the screen's right, the targets lie ahead.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

#: Radius of the target drawn [m] (the paper's reach tolerance δ).
TARGET_RADIUS = 0.02
#: Margin around the chain's reach and the targets in the view [m].
VIEW_MARGIN = 0.05
#: The 3-D camera's angle from straight behind the person towards the reaching arm [rad].
CAMERA_SIDE = 0.6
#: The 3-D camera's elevation above the horizontal [rad].
CAMERA_ELEVATION = 0.45
#: The 3-D camera's distance from the view's centre, in half-extents of the view.
CAMERA_DISTANCE = 3.0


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
        j_hand = int(model.frames[frame_id].parentJoint)
        planar = len(axes) == 2 and moves_in_plane(model, self.data, j_hand, axes)
        self.dims = 2 if planar else 3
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
        out: dict[str, Any] = {
            "dims": self.dims,
            "axes": ["xyz"[a] for a in self.axes],
            "bounds": {"min": lo.tolist(), "max": hi.tolist()},
            "target_radius": TARGET_RADIUS,
        }
        if self.dims == 3:
            out["camera"] = camera(pts, np.vstack(shown[1:]), lo, hi)
        return out


def moves_in_plane(model: pin.Model, data: pin.Data, joint: int, axes: list[int]) -> bool:
    """Whether every joint from the root to ``joint`` keeps the chain in planes of ``axes``.

    A joint's motion keeps every point's coordinate along the plane's normal ``n`` (the
    world axis not in ``axes``) when its twist at the world's origin, ``(v, ω)``, has
    ``n·v = 0`` and ``n × ω = 0`` (the velocity of a point ``p`` is ``v + ω × p``, and
    ``n·(ω × p) = p·(n × ω)``). Checked at the neutral configuration on the columns of
    the joint's world Jacobian; for revolute and prismatic joints that is every
    configuration: turning about axes parallel to ``n`` and sliding within the plane keep
    the joints further out parallel to ``n`` and within the plane.

    Args:
        model: The Pinocchio model.
        data: Its data (overwritten).
        joint: The hand's joint.
        axes: Two distinct world axes (indices into x, y, z).
    """
    normal = np.zeros(3)
    normal[({0, 1, 2} - set(axes)).pop()] = 1.0
    pin.computeJointJacobians(model, data, pin.neutral(model))
    jac = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.WORLD)
    v, w = jac[:3], jac[3:]
    return bool(np.all(np.abs(normal @ v) < 1e-9) and np.all(np.abs(np.cross(normal, w.T)) < 1e-9))


def camera(
    chain: np.ndarray, targets: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> dict[str, Any]:
    """The 3-D page's pinhole camera: where it stands, what it looks at, what it frames.

    The person faces the targets: *ahead* is the horizontal direction from the chain's
    base to the targets' centre (to the hand when they are above the base). The camera
    stands behind the person, turned by :data:`CAMERA_SIDE` towards the side the chain
    lies on, seen from its base along *ahead* (the side of the reaching arm's shoulder:
    the sum of the chain's points' signed distances from that line), raised by
    :data:`CAMERA_ELEVATION`, :data:`CAMERA_DISTANCE` half-extents from the view's centre,
    and looks at that centre with the world's z up.

    A point ``p`` is seen at ``(u, v) = (r·(p−eye), s·(p−eye)) / (f·(p−eye))`` with ``f``
    the unit vector from the eye to the centre, ``r = f × z / |f × z|`` (the screen's
    right) and ``s = r × f`` (its up). ``window`` is the box of the eight corners of the
    view's bounds in ``(u, v)``: the page scales it to fill its canvas.

    Args:
        chain: The chain's points at the start, from its base to the hand [m] (n × 3).
        targets: Every target [m] (G × 3).
        lo: The view's lower bounds [m] (3,).
        hi: The view's upper bounds [m] (3,).
    """
    base, hand = chain[0], chain[-1]
    ahead = np.mean(targets, axis=0)[:2] - base[:2] if len(targets) else np.zeros(2)
    if np.linalg.norm(ahead) < 1e-6:
        ahead = hand[:2] - base[:2]
    if np.linalg.norm(ahead) < 1e-6:
        ahead = np.array([1.0, 0.0])
    ahead = ahead / np.linalg.norm(ahead)
    off = chain[:, :2] - base[:2]
    side = float(np.sum(ahead[0] * off[:, 1] - ahead[1] * off[:, 0]))  # > 0: on the left
    turn = CAMERA_SIDE if side <= 0.0 else -CAMERA_SIDE  # behind-right for a right arm
    c, s = np.cos(turn), np.sin(turn)
    back = -np.array([c * ahead[0] - s * ahead[1], s * ahead[0] + c * ahead[1]])
    centre = (lo + hi) / 2.0
    distance = CAMERA_DISTANCE * float(np.max(hi - lo)) / 2.0
    eye = centre + distance * np.array(
        [np.cos(CAMERA_ELEVATION) * back[0], np.cos(CAMERA_ELEVATION) * back[1],
         np.sin(CAMERA_ELEVATION)]
    )  # fmt: skip
    f = (centre - eye) / np.linalg.norm(centre - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    up = np.cross(r, f)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])  # fmt: skip
    rel = corners - eye
    uv = np.stack([rel @ r, rel @ up], axis=1) / (rel @ f)[:, None]
    return {
        "eye": eye.tolist(),
        "center": centre.tolist(),
        "up": [0.0, 0.0, 1.0],
        "window": {"min": uv.min(axis=0).tolist(), "max": uv.max(axis=0).tolist()},
    }
