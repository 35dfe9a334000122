"""A trial's markers → its joint angles: calibrate, check, solve (what ``pinfollow ik`` does).

:func:`convert` takes a model, a marker set, a trial and optionally a static trial; it
calibrates the offsets left out, refuses what cannot give angles (markers the trial does
not hold, a set that cannot determine the joints, frames without any marker) and solves
every frame, warm-started from the posture given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ConfigError, PinfollowError
from .calibration import STATIC_TOLERANCE, StaticReport, calibrate
from .ik import IKResult, IKSettings, MarkerIK, seen_markers
from .markerset import MarkerSet
from .trial import MarkerTrial, frame_ranges


@dataclass(frozen=True)
class Conversion:
    """A solved trial.

    Attributes:
        markers: The marker set used, every offset known (calibrated ones included).
        trial: The trial.
        result: The angles, errors and flags per frame; times start at 0 (the trial's
            first time stamp is ``time_offset``).
        time_offset: The trial's first time stamp [s].
        posture: The posture the first frame started from (the static trial's) (nq,).
        static: What the static trial showed, when there was one.
        compiled: Whether the compiled kernels solved it.
    """

    markers: MarkerSet
    trial: MarkerTrial
    result: IKResult
    time_offset: float
    posture: np.ndarray
    static: StaticReport | None
    compiled: bool


def convert(
    model: pin.Model,
    markers: MarkerSet,
    trial: MarkerTrial,
    posture: np.ndarray,
    *,
    static: MarkerTrial | None = None,
    static_tolerance: float = STATIC_TOLERANCE,
    settings: IKSettings | None = None,
    fast: bool | None = None,
) -> Conversion:
    """Solve a trial's joint angles.

    Args:
        model: The Pinocchio model.
        markers: The marker set (offsets left out are calibrated from ``static``).
        trial: The trial to solve.
        posture: The posture of the static trial, and the first frame's start (nq,).
        static: A static trial at ``posture``.
        static_tolerance: How far a marker may move in the static trial [m].
        settings: Solver settings.
        fast: As :class:`~pinfollow.mocap.ik.MarkerIK`'s.

    Raises:
        ConfigError: Offsets left out and no static trial; a set that cannot determine
            the joints at ``posture``.
        PinfollowError: A marker the trial lacks (with the labels it has), frames where
            no marker of the set is seen, a static trial that moves.
    """
    positions = trial.select(markers.names)  # refuses missing markers first
    report = None
    if static is not None:
        markers, report = calibrate(model, markers, static, posture, tolerance=static_tolerance)
    elif markers.uncalibrated:
        names = ", ".join(markers.uncalibrated)
        raise ConfigError(
            f"marker(s) {names} have no `at`, and no static trial (--static) to calibrate it from",
            key="markers.set",
        )
    ik = MarkerIK(model, markers, q0=posture, settings=settings, fast=fast)
    missing = ik.undetermined(posture)
    if missing:
        raise ConfigError(
            "the markers cannot determine the joints: at the starting posture, moving "
            f"{', '.join(missing)} moves them by less than "
            f"{ik.settings.min_sensitivity:g} m/rad (the smallest singular value of their "
            f"Jacobian is {ik.sensitivity(posture):.3g}); put markers on the segments these "
            "joints move",
            key="markers.set",
        )
    empty = np.flatnonzero(~seen_markers(positions).any(axis=1))
    if empty.size:
        raise PinfollowError(
            f"{trial.source}: no marker of the set is seen in {empty.size} frame(s): "
            f"{frame_ranges(empty, trial.t)}; trim the trial or fill those gaps first"
        )
    t0 = float(trial.t[0])
    result = ik.solve_trial(positions, trial.t - t0)
    return Conversion(
        markers, trial, result, t0, np.asarray(posture, dtype=float).copy(), report, ik.compiled
    )
