"""What the mocap tests share: the models, their marker sets, reaching motions.

The marker sets: the paper's four clusters on the 3-link arm, and an ISB-style upper-body
set of 12 markers on the 3-D human (its frames: x anterior, y up, z right).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pinocchio as pin

import pinfollow as pf
from pinfollow.mocap import Marker, MarkerSet
from pinfollow.mocap.synthetic import reaching

REPO = Path(__file__).resolve().parents[2]

ARM_SET = {
    "HIP": ("trunk", (0.05, -0.10, 0.08)),
    "SHOULDER": ("trunk", (0.0, -0.12, 0.60)),
    "ELBOW": ("upper_arm", (0.0, -0.06, 0.30)),
    "WRIST": ("forearm", (0.0, -0.04, 0.25)),
}

HUMAN_SET = {
    "C7": ("middle_thorax", (-0.06, 0.23, 0.0)),
    "T8": ("middle_thorax", (-0.11, 0.06, 0.0)),
    "IJ": ("middle_thorax", (0.05, 0.17, 0.0)),
    "PX": ("middle_thorax", (0.10, 0.0, 0.0)),
    "L3": ("middle_abdomen", (-0.09, 0.08, 0.0)),
    "AC": ("right_clavicle", (0.0, -0.035, 0.20)),
    "UA": ("right_upperarm", (0.0, -0.13, 0.045)),
    "EL": ("right_upperarm", (0.0, -0.27, 0.04)),
    "EM": ("right_upperarm", (0.0, -0.27, -0.045)),
    "RS": ("right_lowerarm", (0.0, -0.275, 0.035)),
    "US": ("right_lowerarm", (0.0, -0.275, -0.035)),
    "MCP2": ("right_hand", (0.01, -0.08, 0.025)),
}

#: Motive's Y-up capture volume standing in a Z-up world, 2 m behind and 0.5 m left of it.
Y_UP = pin.SE3(pin.rpy.rpyToMatrix(np.array([np.pi / 2, 0.0, 0.0])), np.array([-2.0, 0.5, 0.0]))
#: The 3-link arm's posture of the experiment (configs/experiment_3link.yaml).
ARM_Q0 = np.array([0.0, -2.7, 0.5235987755982988])


def marker_set(spec: dict, world: pin.SE3 | None = None, drop: tuple[str, ...] = ()) -> MarkerSet:
    """A MarkerSet of ``spec``; ``drop`` lists markers whose ``at`` is left out."""
    markers = tuple(
        Marker(name, frame, None if name in drop else at) for name, (frame, at) in spec.items()
    )
    return MarkerSet(markers, world if world is not None else pin.SE3.Identity())


@functools.cache
def arm_model() -> pin.Model:
    return pf.load_robot(REPO / "urdf" / "sagittal_arm.urdf").model


@functools.cache
def human() -> tuple[pin.Model, np.ndarray]:
    """The 3-D human of configs/human_prosthetic_elbow.yaml and its initial posture."""
    s = pf.load_config(REPO / "configs" / "human_prosthetic_elbow.yaml")
    return s.robot.model, s.q0.copy()


def arm_motion(t: np.ndarray) -> np.ndarray:
    """A reach of the arm about the experiment's posture (N × 3), within the limits."""
    return reaching(arm_model(), ARM_Q0, t, amplitude=0.4)


def human_motion(t: np.ndarray) -> np.ndarray:
    """A reach of the human's trunk and arm about its initial posture (N × 10)."""
    model, q0 = human()
    return reaching(model, q0, t, amplitude=0.25)
