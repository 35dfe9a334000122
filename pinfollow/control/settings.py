"""What the safety stage is told: its settings, its fault bits and the names of its backends.

Nothing here computes: :class:`GuardSettings` is validated once, the constants name what
the per-tick record (``fault``) and the run's summary count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import PinfollowError

#: Default length of the end of each target's hold judged by the stall detection [s]
#: (:func:`pinfollow.sim.conditioning.conditioning_metrics`).
DEFAULT_STALL_WINDOW = 2.0

#: Fault bits of the ``fault`` column.
FAULT_Q = 1  #: ``q`` not finite, or a follower joint outside its limits by more than the tolerance.
FAULT_XDOT = 2  #: ``ẋ`` not finite or faster than the chain can move.
FAULT_DT = 4  #: ``dt`` not a positive finite number, or much longer than nominal.
FAULT_DROPPED = 8  #: ``ẋ`` missing after the first tick.
FAULT_COMMAND = 16  #: The follower's command is not finite, or the follower refused the tick.

FAULT_NAMES = {
    FAULT_Q: "q",
    FAULT_XDOT: "xdot",
    FAULT_DT: "dt",
    FAULT_DROPPED: "dropped xdot",
    FAULT_COMMAND: "command",
}
SATURATION_STRATEGIES = ("redistribute", "scale", "clamp")
#: Default of ``max_consecutive_faults``: the first faulty measurement raises, as a bare
#: follower's own check does; hardware loops that should ride out a dropped sample set it
#: to a few ticks.
DEFAULT_MAX_FAULTS = 0

#: The backends of the stage's common tick, chosen once when the stage is built:
#: ``compiled`` (numba kernels, :mod:`pinfollow.fast.kernels`), ``floats`` (Python floats,
#: :mod:`pinfollow.fast.smallmath`) and ``reference`` (NumPy, every tick). The first two
#: hand any tick they do not finish (a fault, a saturated command, an unusual input) to
#: the reference, which they are tested against.
BACKENDS = ("compiled", "floats", "reference")


@dataclass(frozen=True)
class GuardSettings:
    """How the guard judges measurements and handles saturation.

    Attributes:
        nominal_dt: dt₀, the loop's nominal tick [s], > 0.
        max_dt_factor: A ``dt`` above ``max_dt_factor · dt₀`` is a fault (a stalled loop).
        max_consecutive_faults: Faulty ticks in a row that are handled; one more raises
            :class:`~pinfollow.errors.MeasurementError` (0, the default: the first fault
            raises, as the bare followers' own check does).
        range_tolerance: How far a follower joint's ``q`` may lie outside its position
            limits before it is a fault [rad or m]; ``inf`` (the default): never, the
            limits then only keep the command from pushing further out. 0.1 rad suits
            an encoder on a prosthetic joint.
        max_task_speed: ‖ẋ‖ above this is a fault [m/s]; ``None``: ``task_speed_factor ·
            Σᵢ ‖Jᵢ(q)‖ v̄ᵢ`` over the active joints (what the chain can produce at its
            velocity limits), no check when a limit is infinite.
        task_speed_factor: Slack on the derived bound (noise, leaders faster than the
            model's limits).
        singular_threshold: σ below which the leader or the task counts as near-singular
            (reported, and used by the stall detection of :mod:`pinfollow.sim.conditioning`).
        saturation: ``"redistribute"``, ``"scale"`` or ``"clamp"`` (see
            :mod:`pinfollow.control.guard`).
        stall_window: Length of the end of each target's hold judged by the stall
            detection [s] (:func:`pinfollow.sim.conditioning.conditioning_metrics`).
    """

    nominal_dt: float
    max_dt_factor: float = 5.0
    max_consecutive_faults: int = DEFAULT_MAX_FAULTS
    range_tolerance: float = math.inf
    max_task_speed: float | None = None
    task_speed_factor: float = 2.0
    singular_threshold: float = 1e-3
    saturation: str = "redistribute"
    stall_window: float = DEFAULT_STALL_WINDOW

    def __post_init__(self) -> None:
        if not (self.nominal_dt > 0 and math.isfinite(self.nominal_dt)):
            raise PinfollowError(f"guard: nominal_dt must be > 0 s, got {self.nominal_dt!r}")
        if not self.max_dt_factor >= 1:
            raise PinfollowError(f"guard: max_dt_factor must be >= 1, got {self.max_dt_factor!r}")
        if isinstance(self.max_consecutive_faults, bool) or not (
            isinstance(self.max_consecutive_faults, int) and self.max_consecutive_faults >= 0
        ):
            raise PinfollowError(
                "guard: max_consecutive_faults must be an integer >= 0, "
                f"got {self.max_consecutive_faults!r}"
            )
        if not self.range_tolerance >= 0:
            raise PinfollowError(
                f"guard: range_tolerance must be >= 0, got {self.range_tolerance!r}"
            )
        if self.max_task_speed is not None and not self.max_task_speed > 0:
            raise PinfollowError(
                f"guard: max_task_speed must be > 0 m/s, got {self.max_task_speed!r}"
            )
        if not self.task_speed_factor >= 1:
            raise PinfollowError(
                f"guard: task_speed_factor must be >= 1, got {self.task_speed_factor!r}"
            )
        if not (self.singular_threshold >= 0 and math.isfinite(self.singular_threshold)):
            raise PinfollowError(
                f"guard: singular_threshold must be >= 0, got {self.singular_threshold!r}"
            )
        if not self.stall_window > 0:
            raise PinfollowError(f"guard: stall_window must be > 0 s, got {self.stall_window!r}")
        if self.saturation not in SATURATION_STRATEGIES:
            raise PinfollowError(
                f"guard: saturation must be one of {', '.join(SATURATION_STRATEGIES)}, "
                f"got {self.saturation!r}"
            )

    @property
    def limit_dt(self) -> float:
        """``k · dt₀``: the longest ``dt`` that is not a fault [s]."""
        return self.max_dt_factor * self.nominal_dt


def conditioning_weights(weights: np.ndarray) -> np.ndarray:
    """W⁻¹ for the conditioning figures: 1/w, 0 for w = inf, and 1 for w = 0 (rank only)."""
    w = np.asarray(weights, dtype=float)
    out = np.ones_like(w)
    finite_pos = np.isfinite(w) & (w > 0)
    out[finite_pos] = 1.0 / w[finite_pos]
    out[np.isinf(w)] = 0.0
    return out
