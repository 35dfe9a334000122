"""The bundled models' angles as the ISB reports them (Wu et al. 2005).

``pinfollow ik`` gives joint angles with the model's zero and sign. A lab reports ISB
angles: the thoracohumeral rotation (the humerus relative to the thorax) as the Euler
sequence Y-X'-Y'' (plane of elevation, elevation, axial rotation) and the elbow (the
forearm relative to the humerus) as Z-X'-Y'' (flexion, carrying angle, pronation). The
bundled human's segment frames are ISB-aligned at its zero posture (x anterior, y up
along the segment, z to the right), so:

* ISB elbow flexion = ``right_elbow_Z`` (zero at full extension, flexion positive);
* the model's shoulder is the sequence Z-X'-Y'' from the clavicle: ``right_shoulder_Z``
  is flexion about +z, ``right_shoulder_X`` abduction about −x, ``right_shoulder_Y``
  axial rotation about the humerus' +y (internal rotation positive);
* the ISB thoracohumeral angles are another decomposition of the same rotation (with the
  clavicle's ``right_clavicle_joint_X`` in it): not an offset and a sign, so
  :func:`thoracohumeral` computes them. Their elevation is negative (the ISB's sign for a
  rotation about the rotated x axis that raises the right arm); plane of elevation 0 is
  abduction, 90° forward flexion.

The 3-link sagittal arm (``urdf/sagittal_arm.urdf``) turns each joint about −y, from
the trunk upright and the arm pointing up: :func:`sagittal_flexion` gives the ISB-style
flexions (forward positive, zero upright / hanging / straight).

The mapping is in ``docs/mocap.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import UnknownFrameError

#: The bundled human's frames the ISB angles relate.
THORAX, HUMERUS, FOREARM = "middle_thorax", "right_upperarm", "right_lowerarm"


def yxy(R: np.ndarray) -> tuple[float, float, float]:
    """``(α, β, γ)`` with ``R = R_y(α) R_x(β) R_y(γ)`` and ``β ∈ [−π, 0]`` [rad].

    The ISB thoracohumeral sequence: plane of elevation, elevation (negative), axial
    rotation. At ``β = 0`` the sequence is in gimbal lock: ``α`` is then 0 and ``γ``
    carries the whole rotation about y.
    """
    beta = -math.acos(max(-1.0, min(1.0, float(R[1, 1]))))
    if abs(math.sin(beta)) < 1e-12:
        return 0.0, beta, math.atan2(float(R[0, 2]), float(R[0, 0]))
    return (
        math.atan2(-float(R[0, 1]), -float(R[2, 1])),
        beta,
        math.atan2(-float(R[1, 0]), float(R[1, 2])),
    )


def zxy(R: np.ndarray) -> tuple[float, float, float]:
    """``(a, b, c)`` with ``R = R_z(a) R_x(b) R_y(c)`` and ``b ∈ [−π/2, π/2]`` [rad].

    The ISB elbow sequence: flexion, carrying angle, pronation.
    """
    b = math.asin(max(-1.0, min(1.0, float(R[2, 1]))))
    return (
        math.atan2(-float(R[0, 1]), float(R[1, 1])),
        b,
        math.atan2(-float(R[2, 0]), float(R[2, 2])),
    )


@dataclass(frozen=True)
class IsbAngles:
    """The ISB angles of the bundled human's right arm at one posture [rad].

    Attributes:
        plane_of_elevation: Thoracohumeral Y: 0 abduction, π/2 forward flexion.
        elevation: Thoracohumeral X' (negative when the arm is raised).
        axial_rotation: Thoracohumeral Y'' (internal rotation positive).
        elbow_flexion: Elbow Z (0 at full extension).
        carrying_angle: Elbow X'.
        pronation: Elbow Y''.
    """

    plane_of_elevation: float
    elevation: float
    axial_rotation: float
    elbow_flexion: float
    carrying_angle: float
    pronation: float


def thoracohumeral(model: pin.Model, data: pin.Data, q: np.ndarray) -> IsbAngles:
    """The ISB angles of the bundled human's right arm at ``q`` (nq,) [rad].

    Args:
        model: The bundled 3-D human (``configs/human_prosthetic_elbow.yaml``'s model), or
            any model with ISB-aligned frames named :data:`THORAX`, :data:`HUMERUS` and
            :data:`FOREARM`.
        data: Its data.
        q: The posture, e.g. a row of ``pinfollow ik``'s ``trajectory.csv``.

    Raises:
        UnknownFrameError: A frame the model does not have (with the frames it has).
    """
    for name in (THORAX, HUMERUS, FOREARM):
        if not model.existFrame(name):
            raise UnknownFrameError(name, [f.name for f in model.frames])
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    thorax, humerus, forearm = (
        data.oMf[model.getFrameId(n)].rotation for n in (THORAX, HUMERUS, FOREARM)
    )
    shoulder = yxy(thorax.T @ humerus)
    elbow = zxy(humerus.T @ forearm)
    return IsbAngles(*shoulder, *elbow)


def sagittal_flexion(q: np.ndarray) -> tuple[float, float, float]:
    """The 3-link arm's ``(hip, shoulder, elbow)`` (3,) as ISB-style flexions [rad].

    Trunk flexion ``−hip`` (forward lean positive; the model's hip leans back), shoulder
    flexion ``shoulder + π`` (zero with the arm hanging; the model's zero points it up),
    elbow flexion ``elbow`` (zero straight).
    """
    hip, shoulder, elbow = (float(v) for v in q)
    return -hip, shoulder + math.pi, elbow
