"""The follower contract: everything the loop, the safety stage, the CLI and the config use.

Every follower has the same real-time interface, used alike by a hardware loop and by
:func:`pinfollow.simulate`::

    follower.reset()
    qdot_F = follower.step(q, xdot, dt)      # at every tick

``q`` is the measured configuration, ``xdot`` the task velocity observed over the last
tick (``None`` at the first tick, when nothing was observed yet) and ``dt`` the length
of that tick [s]. The result is the follower's tangent velocity (n − l,).

A follower type is one class in one file of :mod:`pinfollow.followers` (or of a user's
own module, named in a config by its import path ``package.module:Class``). The class
declares, once, its config name (:attr:`Follower.type_name`), the paper's condition it is
(:attr:`Follower.condition`), its config parameters (:attr:`Follower.parameters`) and how
it is built from a config (:meth:`Follower.from_config`). Everything else here has a
default that suits a follower that only overrides :meth:`Follower.step`.
"""

from __future__ import annotations

import abc
import math
import numbers
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from ..agents.base import Agent
from ..errors import MeasurementError
from ..law.partition import JointPartition
from ..law.posture import Posture
from ..law.task import FrameTask
from .plan import IntentPlan

_F64 = np.dtype(np.float64)
_BOOLS = (bool, np.bool_)

#: The paper's conditions (section V), in the order of its figures.
CONDITIONS = ("PC", "PC-S", "PC-N", "FE", "SS", "HC")


def real_vector(name: str, value: Any, size: int, what: str = "numbers") -> np.ndarray:
    """A measurement as a float array of ``size`` real numbers (finite or not).

    Accepts any array-like of real numbers (an array, a list, a tuple, ints, floats, numpy
    scalars); a float64 array is returned as it is. Booleans, complex numbers, strings,
    ``None`` and masked arrays (whose mask ``np.asarray`` would drop) are refused.

    Raises:
        MeasurementError: Not ``size`` real numbers (``"{name} must be {size} {what}"``).
    """
    arr: np.ndarray | None
    if type(value) is np.ndarray and value.dtype is _F64:
        arr = value
    elif isinstance(value, np.ma.MaskedArray):
        raise MeasurementError(
            f"{name} must be {size} {what}; got a masked array (its mask would be "
            "ignored: pass the values it holds, or refuse the sample)"
        )
    elif isinstance(value, (list, tuple)) and any(isinstance(v, _BOOLS) for v in value):
        arr = None  # NumPy would read [True, 0.5, 0.0] as [1.0, 0.5, 0.0]
    else:
        try:
            arr = np.asarray(value)
            if arr.dtype.kind in "iuf":
                arr = arr.astype(float, copy=False)
            elif arr.dtype.kind == "O":  # a list mixing ints, floats, numpy scalars
                arr = np.asarray(value, dtype=float)
            else:  # booleans, complex numbers, strings
                arr = None
        except (TypeError, ValueError):
            arr = None
    if arr is None or arr.shape != (size,):
        shown = f"shape {arr.shape}" if arr is not None else f"{type(value).__name__} {value!r}"
        raise MeasurementError(f"{name} must be {size} {what}; got {shown}")
    return arr


def as_vector(name: str, value: Any, size: int) -> np.ndarray:
    """A measurement as a float array of ``size`` finite numbers (:func:`real_vector`, finite).

    Raises:
        MeasurementError: Not ``size`` real numbers, or not all finite.
    """
    arr = real_vector(name, value, size, "finite numbers")
    # a sum of floats is finite only if every one is (a sum of huge ones may overflow: then
    # each is checked); on a few numbers this is several times cheaper than np.isfinite
    if not math.isfinite(sum(arr.tolist())) and not np.isfinite(arr).all():
        raise MeasurementError(f"{name} must be {size} finite numbers; got {arr.tolist()}")
    return arr


def finite_command(u: np.ndarray, xdot: Any) -> np.ndarray:
    """``u`` when every entry is finite; a command beyond the float range is refused.

    A finite but huge input (``ẋ = [1.7e308, 1.7e308]``, a finite difference over a ``dt``
    of 1e-320 s, a target of 1e308) can make a command that no float holds, or whose
    computation overflows; the tick is then refused rather than a NaN or an infinity
    commanded.

    Raises:
        MeasurementError: Some entry of ``u`` is not finite.
    """
    if math.isfinite(sum(u.tolist())) or np.isfinite(u).all():
        return u
    shown = "" if xdot is None else f" (xdot = {np.asarray(xdot).tolist()})"
    raise MeasurementError(
        f"this tick's inputs{shown} give a command beyond the float range: the tick is "
        "refused, the follower's state unchanged"
    )


def as_tick(dt: Any) -> float:
    """A tick length as a float: a real number with ``0 < dt < inf`` [s].

    Raises:
        MeasurementError: ``dt`` is not a real number (a bool, a string, ``None``) or not
            positive and finite.
    """
    if type(dt) is not float and (isinstance(dt, bool) or not isinstance(dt, numbers.Real)):
        raise MeasurementError(
            f"dt must be a positive number of seconds; got {type(dt).__name__} {dt!r}"
        )
    value = float(dt)
    if not (value > 0 and math.isfinite(value)):
        raise MeasurementError(f"dt must be a positive number of seconds; got {dt!r}")
    return value


class Follower(Agent, abc.ABC):
    """A follower agent: holds the kinematics, the posture and the intent estimate ``v_F``.

    Subclasses override :meth:`step` (the only abstract method) and, where it applies,
    the hooks below. A class that is a config type sets :attr:`~pinfollow.agents.base.Agent.type_name`;
    its parameters, ``from_config`` and ``description`` come from the common base,
    :class:`~pinfollow.agents.base.Agent`.

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task frame and axes.
        posture: q̂ and K (eq. 3).
        v_F0: The initial intent estimate (m,) [m/s] (default: zero).

    Attributes:
        v_F: The follower's current estimate of the leader's intended task velocity (m,)
            [m/s]. Followers without an estimate keep it at ``v_F0`` (or report what
            they use instead: the centralized follower its ``v_L``).
    """

    #: The paper's condition (section V) this follower is: one of :data:`CONDITIONS`, or
    #: ``None``.
    condition: ClassVar[str | None] = None
    #: Whether it is told the target at every tick (:meth:`set_target`): the follower of
    #: the centralized solution knows the task.
    knows_target: ClassVar[bool] = False
    #: Whether :meth:`step` reads the measured joint velocity ``qdot`` (only then is it
    #: passed; a follower may then define ``step(q, xdot, dt)`` without it).
    uses_qdot: ClassVar[bool] = False

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        v_F0: np.ndarray | None = None,
    ):
        super().__init__(model, partition, task, posture)
        m = task.dim
        self.v_F0 = np.zeros(m) if v_F0 is None else np.array(v_F0, dtype=float).reshape(m)
        self.v_F = self.v_F0.copy()
        self._nq = model.nq

    # -- the real-time interface -----------------------------------------------------------

    def reset(self) -> None:
        """Forget what was observed: ``v_F`` back to its initial value."""
        self.v_F = self.v_F0.copy()

    @abc.abstractmethod
    def step(
        self,
        q: np.ndarray,
        xdot: np.ndarray | None,
        dt: float,
        qdot: np.ndarray | None = None,
    ) -> np.ndarray:
        """One real-time tick: measurements in, follower tangent velocity out.

        Args:
            q: Measured configuration (nq,): an array or any array-like.
            xdot: Task velocity observed over the last tick (m,) [m/s], ``None`` at the
                first tick.
            dt: Duration of the last tick [s].
            qdot: Measured joint velocity (nv,), passed only to followers that declare
                :attr:`uses_qdot` (a linear synergy of the leader's joints).

        Returns:
            The follower's tangent velocity (n − l,).
        """

    def check_measurement(
        self, q: Any, xdot: Any, dt: Any
    ) -> tuple[np.ndarray, np.ndarray | None, float]:
        """The measurements as float arrays, refusing what cannot be used.

        Returns:
            ``q`` (nq,), ``xdot`` (m,) or ``None``, and ``dt`` as a float.

        Raises:
            MeasurementError: ``q`` or ``xdot`` not of their size, not real numbers or
                not finite; ``dt`` not a positive finite real number (also at the first
                tick).
        """
        q = as_vector("q", q, self._nq)
        if xdot is not None:
            xdot = as_vector("xdot", xdot, self.v_F.size)
        return q, xdot, as_tick(dt)

    def set_target(self, x_d: np.ndarray) -> None:  # noqa: B027 (a hook: most ignore it)
        """Tell the follower the target (m,) [m]; only those that :attr:`knows_target` use it."""

    # -- hooks of the safety stage and the leader ------------------------------------------

    @property
    def weights(self) -> np.ndarray:
        """The follower's assumption of W over the active joints (n,).

        The safety stage's ``sigma_task`` = σ_min(J W⁻¹ Jᵀ) uses it. A follower that solves
        no weighted inverse has none: ones (only the rank of J matters then).
        """
        return np.ones(self.partition.n_active)

    @property
    def last_damping(self) -> float:
        """λ² its inverse added at the last tick near a singular task (0: none)."""
        return 0.0

    def command_holding(
        self, q: np.ndarray, J: np.ndarray, held: np.ndarray, held_velocity: np.ndarray
    ) -> np.ndarray | None:
        """This tick's command with some follower coordinates held (for joint limits).

        Called after :meth:`step` at the same ``q``. Followers that solve eq. 4 re-solve
        it with the held coordinates frozen (infinite weight) at ``held_velocity``, so the
        other coordinates take over what they can; the others return ``None`` (they cannot
        redistribute, and the caller clamps or scales instead).

        Args:
            q: The configuration of the last :meth:`step` (nq,).
            J: Task Jacobian over the active joints at ``q`` (m × n).
            held: Indices among the follower's coordinates (0 … n − l − 1) to hold.
            held_velocity: The velocities they are held at (len(held),).

        Returns:
            The follower's tangent velocity (n − l,), or ``None``.
        """
        return None

    def linear_map(self) -> np.ndarray | None:
        """``S`` with ``q̇_F = S q̇_L`` when the follower is a fixed linear map of the leader.

        What a leader that ``assumes: aware`` plans with; ``None`` for other followers.
        """
        return None

    def intent_plan(self) -> IntentPlan | None:
        """This follower's :meth:`step` as the intent filter's tick, for the safety stage.

        The one plan hook. A follower whose step is exactly the intent filter's tick (eq. 6
        lines 2–3 on its weighted inverse, :class:`~pinfollow.followers.plan.IntentPlan`)
        returns its plan, and the safety stage then runs the tick itself on the backend it
        was built with: in one compiled kernel with its checks, or on the Python floats of
        its checks. ``None`` (the default): the stage calls :meth:`step`. Read once, when
        the stage is built.
        """
        return None

    def assumption_warnings(self, gain: float, posture_gains: np.ndarray) -> list[str]:
        """Where this follower breaks an assumption of the paper's analysis (warnings).

        Args:
            gain: γ of the task [1/s].
            posture_gains: K of the active joints [1/s].
        """
        return []
