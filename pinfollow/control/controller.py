"""What a real-time loop drives: a follower, behind the safety stage when there is one.

``scenario.controller`` is what :func:`pinfollow.simulate` calls, and what a hardware
loop should call::

    controller = scenario.controller        # guarded when the config's guard is on
    controller.reset()
    qdot_F = controller.step(q, xdot, dt)    # qdot=... too, for a linear synergy
    controller.v_F                           # the follower's intent estimate
    controller.summary()                     # faults and saturation so far ({} unguarded)
    controller.last_record                   # this tick's diagnostics (diagnostic_names)

:class:`Controller` passes the follower's command through (checking its size);
:class:`~pinfollow.control.guard.Guard` is the safety stage around it (measurement checks, joint
limits, conditioning records). Both hold the follower (``controller.follower``) and use
only what :class:`~pinfollow.followers.base.Follower` declares, so they wrap any
follower, a user's included.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import PinfollowError
from ..followers.base import Follower
from ..law.limits import JointLimits

_NO_RECORD = np.zeros(0)
_F64 = np.dtype(np.float64)


class Controller:
    """A follower as a real-time loop drives it (no safety stage).

    Args:
        follower: The follower.

    Attributes:
        follower: The follower it drives.
        diagnostic_names: Names of the per-tick record :attr:`last_record` (none here).
    """

    diagnostic_names: tuple[str, ...] = ()

    def __init__(self, follower: Follower):
        if not isinstance(follower, Follower):
            already = " (it is already a controller)" if isinstance(follower, Controller) else ""
            raise PinfollowError(
                f"a controller drives a pinfollow.Follower, got {type(follower).__name__}{already}"
            )
        self.follower = follower
        self._u_shape = (follower.partition.n_follower,)
        self._uses_qdot = follower.uses_qdot

    @property
    def v_F(self) -> np.ndarray:
        """The follower's intent estimate (m,) [m/s]."""
        return self.follower.v_F

    @property
    def knows_target(self) -> bool:
        """Whether the follower is told the target at every tick (:meth:`set_target`)."""
        return self.follower.knows_target

    @property
    def limits(self) -> JointLimits | None:
        """Limits of the follower's coordinates the command is kept within (none here)."""
        return None

    @property
    def last_record(self) -> np.ndarray:
        """The record of the last tick, in :attr:`diagnostic_names` order (empty here)."""
        return _NO_RECORD

    def set_target(self, x_d: np.ndarray) -> None:
        """Tell the follower the target (m,) [m] (see ``Follower.knows_target``)."""
        self.follower.set_target(x_d)

    def reset(self) -> None:
        """Reset the follower (and the safety stage's counters)."""
        self.follower.reset()

    def step(self, q: Any, xdot: Any, dt: Any, qdot: np.ndarray | None = None) -> np.ndarray:
        """One real-time tick: measurements in, the follower's tangent velocity out.

        Args:
            q: Measured configuration (nq,).
            xdot: Task velocity observed over the last tick (m,) [m/s], ``None`` at the
                first tick (or for a dropped sample).
            dt: Duration of the last tick [s].
            qdot: Measured joint velocity (nv,), for followers that use it.

        Returns:
            The command (n − l,) [rad/s or m/s].

        Raises:
            MeasurementError: A measurement the follower cannot use.
            PinfollowError: The follower returned a command of the wrong size.
        """
        if self._uses_qdot:
            u = self.follower.step(q, xdot, dt, qdot)
        else:
            u = self.follower.step(q, xdot, dt)
        if type(u) is np.ndarray and u.dtype is _F64 and u.shape == self._u_shape:
            return u
        return self.command_of(u)

    def command_of(self, u: Any) -> np.ndarray:
        """A follower's command as a float array of n − l numbers.

        Raises:
            PinfollowError: It is not n − l real numbers.
        """
        try:
            arr = np.asarray(u, dtype=float)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != self._u_shape:
            got = f"shape {arr.shape}" if arr is not None else type(u).__name__
            raise PinfollowError(
                f"{type(self.follower).__name__}.step returned {got}; expected the "
                f"{self._u_shape[0]} follower velocities"
            )
        return arr

    def summary(self) -> dict[str, int]:
        """Ticks with each fault and with saturation so far (none without a safety stage)."""
        return {}

    def run_info(self) -> dict[str, object]:
        """What a recorded run keeps of the controller (its ``Trajectory.info``)."""
        return {}
