"""The preferred posture and the joint velocity toward it (eq. 3)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError, UnknownJointError
from ..models.robot import joint_configuration
from .partition import tangent_vector

_EUCLIDEAN_JOINTS = {
    f"JointModel{kind}"
    # a mimic joint (a coupled joint) has no coordinate of its own: nothing to subtract
    for kind in (
        "RX",
        "RY",
        "RZ",
        "PX",
        "PY",
        "PZ",
        "RevoluteUnaligned",
        "PrismaticUnaligned",
        "Mimic",
    )
}


class Posture:
    """Joint velocity toward a preferred configuration: ``q̂̇ = −K · (q ⊖ q̂)`` (eq. 3).

    ``q ⊖ q̂`` is ``pin.difference(model, q̂, q)``, the tangent vector from ``q̂`` to
    ``q``, so the posture term is valid on any joint (continuous, spherical, free-flyer).

    Attributes:
        reference: ``q̂``, a configuration of the model (nq,).
        gains: Diagonal of ``K`` over the tangent space (nv,), each ≥ 0 [1/s].
    """

    def __init__(self, model: pin.Model, reference: np.ndarray, gains: np.ndarray):
        reference = np.array(reference, dtype=float).reshape(-1)
        gains = np.array(gains, dtype=float).reshape(-1)
        if reference.size != model.nq:
            raise PinfollowError(
                f"posture reference needs {model.nq} coordinates, got {reference.size}"
            )
        if gains.size != model.nv:
            raise PinfollowError(f"posture gains need {model.nv} entries, got {gains.size}")
        if not np.all(np.isfinite(gains)) or np.any(gains < 0):
            raise PinfollowError(f"posture gains must be finite and >= 0; got {gains.tolist()}")
        self.model = model
        self.reference = reference
        self.gains = gains
        self.reference.setflags(write=False)
        self.gains.setflags(write=False)
        # Revolute and prismatic joints only (nq == nv, no Lie group): q ⊖ q̂ = q − q̂.
        self._vector_space = all(j.shortname() in _EUCLIDEAN_JOINTS for j in model.joints[1:])

    @property
    def is_euclidean(self) -> bool:
        """Whether every joint is revolute or prismatic: ``q ⊖ q̂ = q − q̂``, same indices in q and v."""
        return self._vector_space

    def velocity(self, q: np.ndarray) -> np.ndarray:
        """``q̂̇`` at ``q`` (nv,) [rad/s or m/s], eq. 3."""
        if self._vector_space:
            return -self.gains * (q - self.reference)
        return -self.gains * pin.difference(self.model, self.reference, q)


def posture_from_names(
    model: pin.Model,
    reference: dict[str, float | list[float]] | None = None,
    gains: dict[str, float | list[float]] | None = None,
) -> Posture:
    """A :class:`Posture` from values by joint name.

    Joints missing from ``reference`` take their neutral value, joints missing from
    ``gains`` a zero gain (eq. 3 then leaves them free).
    """
    q_hat = pin.neutral(model)
    for name, value in (reference or {}).items():
        if not model.existJointName(name):
            raise UnknownJointError(name, [str(n) for n in model.names[1:]])
        jid = int(model.getJointId(name))
        conf = joint_configuration(model, jid, value)
        idx = model.joints[jid].idx_q
        q_hat[idx : idx + conf.size] = conf
    return Posture(model, q_hat, tangent_vector(model, gains or {}))
