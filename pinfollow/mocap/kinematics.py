"""Markers bound to a model: their world positions ``x_m(q)`` and Jacobians, on Pinocchio.

Each marker becomes a frame of a private copy of the model, placed at ``at`` in the
marker's frame, so ``updateFramePlacements`` gives every marker's world position. Its
velocity is ``ẋ_m = v + ω × x_m`` with ``(v, ω)`` the spatial velocity of its parent joint
at the world origin, i.e. ``data.J q̇`` over the coordinates that move that joint; one
``computeJointJacobians`` therefore gives every marker's Jacobian
``J_m = S_m ⊙ (J_lin − [x_m]× J_ang)`` (``S_m``: the tangent coordinates that move the
marker; the linear ``LOCAL_WORLD_ALIGNED`` Jacobian of the marker's point).

On a model with coupled joints (``q = q0 + C q_r``: Pinocchio mimic joints, e.g. MyoSuite's
shoulder rhythm) ``data.J`` has a column per joint motion, coupled ones included
(``nvExtended``); there each marker's Jacobian on the independent coordinates,
``J_r = J C``, is Pinocchio's own ``getFrameJacobian`` of the marker's frame.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import ConfigError, UnknownFrameError
from ..models.coupling import source_of
from .markerset import MarkerSet

#: ``E[j, i, k] = ε_ijk``: ``p × v = Σ_j p_j (E[j] v)``, the cross product as a linear map of p.
_LEVI_CIVITA = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_j, _i, _k] = 1.0
    _LEVI_CIVITA[_k, _i, _j] = -1.0
_LEVI_CIVITA_9 = _LEVI_CIVITA.reshape(9, 3)


def joint_of_tangent(model: pin.Model) -> np.ndarray:
    """The joint each tangent coordinate belongs to (nv,)."""
    owner = np.zeros(model.nv, dtype=np.intp)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        owner[joint.idx_v : joint.idx_v + joint.nv] = jid
    return owner


def support_mask(model: pin.Model, joints: np.ndarray) -> np.ndarray:
    """``S[m, k]``: tangent coordinate k moves joint ``joints[m]`` (M × nv, bool).

    Through a coupling too: coordinate k moves a joint when it drives a joint on that
    joint's path from the root, its own or a coupled (mimic) joint following it; the
    independent joint of a coupled coordinate may sit off that path (a leaf added before
    the joints it drives: :mod:`pinfollow.models.coupling`).
    """
    owner = joint_of_tangent(model)
    out = np.zeros((len(joints), model.nv), dtype=bool)
    for m, jid in enumerate(joints):
        sources = {source_of(model, int(s)) for s in model.supports[int(jid)] if int(s) > 0}
        out[m] = [int(o) in sources for o in owner]
    return out


class MarkerKinematics:
    """World positions and Jacobians of a marker set's markers on a model.

    Args:
        model: The Pinocchio model (after locking joints); it is not changed.
        markers: The marker set; every marker needs its ``at``.

    Attributes:
        model: A copy of the model with one frame per marker (``marker:<name>``).
        joints: The parent joint of each marker (M,).
        offsets: Each marker's position in its parent joint's frame ``c_m`` (M × 3) [m].
        support: ``S[m, k]``: tangent coordinate k moves marker m (M × nv).

    Raises:
        UnknownFrameError: A marker's frame is not in the model (with close matches).
        ConfigError: A marker has no ``at``.
    """

    def __init__(self, model: pin.Model, markers: MarkerSet):
        frames = [str(f.name) for f in model.frames]
        own = pin.Model(model)
        joints, offsets, ids = [], [], []
        for m in markers.markers:
            if not model.existFrame(m.frame):
                raise UnknownFrameError(m.frame, frames)
            if m.at is None:
                raise ConfigError(
                    "no position in its frame: give `at`, or calibrate it from a static trial",
                    key=f"markers.set.{m.name}.at",
                )
            fid = model.getFrameId(m.frame)
            frame = model.frames[fid]
            placement = frame.placement * pin.SE3(np.eye(3), np.array(m.at, dtype=float))
            marker_frame = pin.Frame(
                f"marker:{m.name}", frame.parentJoint, fid, placement, pin.FrameType.OP_FRAME
            )
            ids.append(own.addFrame(marker_frame, False))
            joints.append(int(frame.parentJoint))
            offsets.append(np.array(placement.translation))
        self.model = own
        self.data = own.createData()
        self.markers = markers
        self.n = len(ids)
        self.frame_ids = np.array(ids, dtype=np.intp)
        self.joints = np.array(joints, dtype=np.intp)
        self.offsets = np.array(offsets, dtype=float).reshape(-1, 3)
        self.support = support_mask(own, self.joints)
        nv = own.nv
        #: coupled joints: data.J is over every joint motion, Pinocchio reduces it per frame
        self.coupled = own.nvExtended != own.nv
        # views into data: they follow every update of the kinematics
        self._marker_views = [self.data.oMf[int(f)].translation for f in ids]
        J = self.data.J
        self._J_lin = J[:3]  # (Eigen's column-major: reshaping makes a copy, so per call)
        self._J_ang = J[3:]
        self._mask = np.repeat(self.support, 3, axis=0).reshape(self.n, 3 * nv).astype(float)

    def positions(self, q: np.ndarray) -> np.ndarray:
        """World positions of the markers ``x_m(q)`` (M × 3) [m]."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self._marker_views)

    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``x_m(q)`` (M × 3) [m] and Jacobians (M × 3 × nv) [m/rad or 1].

        ``ẋ_m = J_m q̇`` for a tangent velocity ``q̇``.
        """
        P, J = self.evaluate_flat(q)
        return P, J.reshape(self.n, 3, -1)

    def evaluate_flat(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`evaluate` with the Jacobians as rows (M × 3·nv), row-major (3, nv) each."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        P = np.array(self._marker_views)
        if self.coupled:
            frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            rows = [
                pin.getFrameJacobian(self.model, self.data, int(f), frame)[:3]
                for f in self.frame_ids
            ]
            return P, np.array(rows).reshape(self.n, -1)
        G = (_LEVI_CIVITA_9 @ self._J_ang).reshape(3, -1)  # rows j: [e_j]× J_ang, flattened
        J = self._J_lin.reshape(1, -1) - P @ G  # J_lin − [x_m]× J_ang
        J *= self._mask
        return P, J
