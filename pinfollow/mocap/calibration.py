"""Calibrating marker offsets from a static trial at a known posture.

The participant stands still at a posture ``q_s`` (the config's ``simulation.initial``, or
one given joint by joint). A marker whose ``at`` is left out then sits at its mean world
position ``x̄_m`` over the trial, so ``at_m = oMf(q_s)⁻¹ x̄_m`` in its frame. A static
trial that moves is refused: a marker's largest distance from its mean position must stay
within ``tolerance``. The markers whose ``at`` is given are checked too: their distance
from the model's prediction at ``q_s`` is reported (a large one says the posture is not
the one held).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError, UnknownFrameError
from .markerset import MarkerSet
from .trial import MarkerTrial

#: The default largest distance of a marker from its mean position in a static trial [m].
STATIC_TOLERANCE = 0.01


@dataclass(frozen=True)
class StaticReport:
    """What a static trial showed.

    Attributes:
        posture: The posture it was taken at (nq,).
        frames: Frames in the trial.
        spread: Each marker's largest distance from its mean position [m] (seen markers).
        residual: For markers whose ``at`` was given: distance between their mean position
            and the model's prediction at the posture [m].
        calibrated: The markers whose ``at`` was calibrated.
    """

    posture: np.ndarray
    frames: int
    spread: dict[str, float]
    residual: dict[str, float]
    calibrated: tuple[str, ...]


def calibrate(
    model: pin.Model,
    markers: MarkerSet,
    static: MarkerTrial,
    posture: np.ndarray,
    *,
    tolerance: float = STATIC_TOLERANCE,
) -> tuple[MarkerSet, StaticReport]:
    """Calibrate the offsets left out of ``markers`` from a static trial.

    Args:
        model: The Pinocchio model.
        markers: The marker set; markers without ``at`` are calibrated.
        static: The static trial (it must hold every marker of the set).
        posture: The posture held during it (nq,) [rad or m].
        tolerance: The largest distance of a marker from its mean position [m].

    Returns:
        The set with every ``at`` known, and what the trial showed.

    Raises:
        PinfollowError: A marker missing from the trial, a marker to calibrate never
            seen in it, or a trial that moves (naming the marker and how much).
        UnknownFrameError: A marker on a frame the model does not have.
    """
    posture = np.asarray(posture, dtype=float)
    lab = static.select(markers.names)  # N × M × 3
    world = markers.lab_to_world(lab)
    seen = np.isfinite(world).all(axis=2)
    spread: dict[str, float] = {}
    means: dict[str, np.ndarray] = {}
    for m, name in enumerate(markers.names):
        if not seen[:, m].any():
            if markers.markers[m].at is None:
                raise PinfollowError(
                    f"{static.source}: marker {name} is never seen in the static trial, so its "
                    "position on the model cannot be calibrated"
                )
            continue
        points = world[seen[:, m], m]
        means[name] = points.mean(axis=0)
        spread[name] = float(np.linalg.norm(points - means[name], axis=1).max())
    moving = sorted(((s, n) for n, s in spread.items() if s > tolerance), reverse=True)
    if moving:
        listed = ", ".join(f"{n} by {1e3 * s:.1f} mm" for s, n in moving[:4])
        raise PinfollowError(
            f"{static.source}: the static trial moves: {listed} from its mean position "
            f"(at most {1e3 * tolerance:.1f} mm allowed); record a static trial standing still"
        )
    data = model.createData()
    pin.framesForwardKinematics(model, data, posture)
    frames = [str(f.name) for f in model.frames]
    offsets: dict[str, tuple[float, float, float]] = {}
    residual: dict[str, float] = {}
    for marker in markers.markers:
        if not model.existFrame(marker.frame):
            raise UnknownFrameError(marker.frame, frames)
        oMf = data.oMf[model.getFrameId(marker.frame)]
        if marker.at is None:
            local = oMf.actInv(means[marker.name])
            offsets[marker.name] = (float(local[0]), float(local[1]), float(local[2]))
        elif marker.name in means:
            predicted = oMf.act(np.array(marker.at))
            residual[marker.name] = float(np.linalg.norm(predicted - means[marker.name]))
    report = StaticReport(posture.copy(), len(static), spread, residual, tuple(offsets))
    return markers.with_offsets(offsets), report
