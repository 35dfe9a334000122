"""Joint position and velocity limits, and the velocity bounds they give over one tick.

Limits come from the URDF (``<limit lower upper velocity>``, as Pinocchio stores them in
``model.lowerPositionLimit``, ``upperPositionLimit`` and ``velocityLimit``) and can be
overridden by joint name (the config's ``limits:`` section).

Over a tick of length ``h`` [s] a tangent coordinate ``i`` with configuration value
``q_i`` may move at

    ``lo_i = max(−v̄_i, min(0, (q_min,i + μ − q_i)/h))``
    ``hi_i = min(+v̄_i, max(0, (q_max,i − μ − q_i)/h))``

with ``v̄`` the velocity limit and ``μ`` the margin kept from each position limit. Zero
is always allowed, so the interval is never empty: a joint already past a limit may stop
or move back, never further out. Position limits apply to one-coordinate joints
(revolute, prismatic); joints whose configuration is not a plain coordinate (continuous,
spherical, free-flyer) get velocity limits only.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError, PinfollowWarning, UnknownJointError

#: Velocity limit [rad/s] taken for a rotating joint whose URDF says ``velocity="0"``
#: (a URDF exporter's way of writing "not given"): one turn a second.
ZERO_VELOCITY_FALLBACK_ROTATION = 2 * math.pi
#: Velocity limit [m/s] taken for a prismatic joint whose URDF says ``velocity="0"``.
ZERO_VELOCITY_FALLBACK_TRANSLATION = 1.0


@dataclass(frozen=True)
class JointLimits:
    """Limits of some tangent coordinates of a model.

    Attributes:
        names: Column names, one per coordinate (the joint name, ``name.i`` for a joint
            with several coordinates).
        q_index: Configuration index of each coordinate with a position limit, −1 when
            it has none.
        lower: Lower position limit per coordinate [rad or m] (``-inf``: none).
        upper: Upper position limit per coordinate [rad or m] (``+inf``: none).
        velocity: Velocity limit per coordinate [rad/s or m/s], > 0 (``inf``: none).
        margin: Distance kept from each position limit [rad or m], ≥ 0.
    """

    names: tuple[str, ...]
    q_index: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    margin: float = 0.0
    # take, lower_in, upper_in (bound_arrays), set by __post_init__
    _cache: tuple[np.ndarray, np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.names)
        for arr in (self.q_index, self.lower, self.upper, self.velocity):
            if arr.shape != (n,):
                raise PinfollowError(f"joint limits: expected {n} entries, got shape {arr.shape}")
            arr.setflags(write=False)
        if np.any(np.isnan(self.lower)) or np.any(np.isnan(self.upper)):
            raise PinfollowError("joint limits: position limits must be numbers")
        bad = [self.names[i] for i in np.flatnonzero(~(self.lower <= self.upper))]
        if bad:
            raise PinfollowError(
                f"joint limits: lower > upper for {', '.join(bad)} "
                "(expected a lower position limit at or below the upper one)"
            )
        if np.any(np.isnan(self.velocity)) or np.any(self.velocity <= 0):
            bad = [self.names[i] for i in np.flatnonzero(~(self.velocity > 0))]
            raise PinfollowError(
                f"joint limits: velocity limit of {', '.join(bad)} must be a positive number"
            )
        if not (self.margin >= 0 and np.isfinite(self.margin)):
            raise PinfollowError(f"joint limits: margin must be >= 0, got {self.margin!r}")
        tight = self.upper - self.lower < 2 * self.margin
        if np.any(tight):
            bad = [self.names[i] for i in np.flatnonzero(tight)]
            raise PinfollowError(
                f"joint limits: margin {self.margin:g} leaves no room between the position "
                f"limits of {', '.join(bad)}"
            )
        # index arrays and limits moved in by the margin, for the per-tick bounds
        take = np.where(self.q_index >= 0, self.q_index, 0).astype(np.intp)
        lower_in = np.where(self.q_index >= 0, self.lower + self.margin, -np.inf)
        upper_in = np.where(self.q_index >= 0, self.upper - self.margin, np.inf)
        object.__setattr__(self, "_cache", (take, lower_in, upper_in))

    @property
    def size(self) -> int:
        """Number of coordinates."""
        return len(self.names)

    def velocity_bounds(self, q: np.ndarray, horizon: float) -> tuple[np.ndarray, np.ndarray]:
        """Allowed velocity interval ``[lo, hi]`` per coordinate over the next ``horizon`` [s].

        Args:
            q: Configuration of the model (nq,).
            horizon: Length of the coming tick [s], > 0.

        Returns:
            ``lo ≤ 0 ≤ hi`` (see the module docstring), each of shape (size,).
        """
        qi = q[self._q_take]  # coordinates without a position limit read q[0]: room is ±inf
        lo = np.clip((self._lower_in - qi) / horizon, -self.velocity, 0.0)
        hi = np.clip((self._upper_in - qi) / horizon, 0.0, self.velocity)
        return lo, hi

    def violations(self, q: np.ndarray, tolerance: float = 0.0) -> list[str]:
        """Names of the coordinates of ``q`` outside their position limits by more than ``tolerance``."""
        qi = q[self._q_take]
        out = (qi < self.lower - tolerance) | (qi > self.upper + tolerance)
        if not out.any():
            return []
        return [self.names[i] for i in np.flatnonzero(out)]

    def bound_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What :meth:`velocity_bounds` computes from, for a compiled copy of it.

        Returns:
            The configuration index read per coordinate (0 for one without a position
            limit), and the lower and upper limits moved in by the margin (``∓inf``
            without a limit).
        """
        return self._cache

    @property
    def _q_take(self) -> np.ndarray:
        return self._cache[0]

    @property
    def _lower_in(self) -> np.ndarray:
        return self._cache[1]

    @property
    def _upper_in(self) -> np.ndarray:
        return self._cache[2]


def joint_limits(
    model: pin.Model,
    joints: Sequence[str],
    position: Mapping[str, Sequence[float]] | None = None,
    velocity: Mapping[str, float] | None = None,
    margin: float = 0.0,
) -> JointLimits:
    """The limits of ``joints`` from the model, with overrides by joint name.

    A URDF without a ``<limit>`` (or Pinocchio's "no limit" default of ±max float) gives
    an infinite limit. A URDF's ``velocity="0"`` (exporters write it for "not given"; read
    literally the joint could not move, and as "no limit" it would switch off the guard's
    bound on ``ẋ``) gives a :class:`~pinfollow.errors.PinfollowWarning` naming the joint
    and the finite :func:`zero_velocity_fallback`. An override replaces the model's value.

    Args:
        model: The Pinocchio model.
        joints: Joint names, in the order of the coordinates wanted (e.g. the follower's).
        position: Joint name → ``[lower, upper]`` [rad or m], one-coordinate joints only.
        velocity: Joint name → velocity limit [rad/s or m/s] (every coordinate of the joint).
        margin: Distance kept from each position limit [rad or m].

    Raises:
        UnknownJointError: An override names a joint that is not in ``joints``.
        PinfollowError: An override does not fit its joint, or the limits are inconsistent.
    """
    position = dict(position or {})
    velocity = dict(velocity or {})
    for name in (*position, *velocity):
        if name not in joints:
            raise UnknownJointError(name, list(joints))
    names: list[str] = []
    q_index: list[int] = []
    lower: list[float] = []
    upper: list[float] = []
    vel: list[float] = []
    big = 0.5 * np.finfo(float).max
    for name in joints:
        if not model.existJointName(name):
            raise UnknownJointError(name, [str(n) for n in model.names[1:]])
        joint = model.joints[model.getJointId(name)]
        plain = joint.nq == joint.nv == 1
        if name in position and not plain:
            raise PinfollowError(
                f"joint {name!r}: position limits need a one-coordinate joint "
                f"(it has nq = {joint.nq}, nv = {joint.nv})"
            )
        for i in range(joint.nv):
            names.append(name if joint.nv == 1 else f"{name}.{i}")
            v = float(model.velocityLimit[joint.idx_v + i])
            if v == 0 and name not in velocity:
                v = zero_velocity_fallback(joint)
                warnings.warn(
                    f'joint {name!r}: the URDF gives velocity="0" (no limit given); its '
                    f"velocity limit is taken as {v:g} {'rad/s' if _rotates(joint) else 'm/s'} "
                    f"for the command and the bound on xdot. Set limits.velocity.{name} to "
                    "its real limit.",
                    PinfollowWarning,
                    stacklevel=2,
                )
            v = velocity.get(name, v if 0 < v < big else np.inf)
            vel.append(float(v))
            if plain:
                lo = float(model.lowerPositionLimit[joint.idx_q])
                hi = float(model.upperPositionLimit[joint.idx_q])
                lo, hi = (-np.inf if lo <= -big else lo), (np.inf if hi >= big else hi)
                if name in position:
                    lo, hi = (float(b) for b in position[name])
                q_index.append(joint.idx_q)
                lower.append(lo)
                upper.append(hi)
            else:
                q_index.append(-1)
                lower.append(-np.inf)
                upper.append(np.inf)
    return JointLimits(
        names=tuple(names),
        q_index=np.array(q_index, dtype=np.intp),
        lower=np.array(lower, dtype=float),
        upper=np.array(upper, dtype=float),
        velocity=np.array(vel, dtype=float),
        margin=float(margin),
    )


#: ``resolve(held, values)``: the command again with the coordinates ``held`` (indices)
#: fixed at ``values``, or ``None`` when it cannot be redistributed.
Resolver = Callable[[np.ndarray, np.ndarray], "np.ndarray | None"]


def redistribute(
    u: np.ndarray, lo: np.ndarray, hi: np.ndarray, resolve: Resolver, *, at_bound: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Hold the coordinates of ``u`` that leave ``[lo, hi]`` and solve again for the others.

    Repeated until none of the free coordinates leaves its interval (at most ``u.size``
    times): each round holds the new offenders (at their bound, or at zero with
    ``at_bound=False``: a joint held still) and asks ``resolve`` for the command with all
    held coordinates fixed (eq. 4 with infinite weights on them, see
    :meth:`pinfollow.law.inverse.WeightedInverse.solve_holding`). When every coordinate is
    held, or ``resolve`` returns ``None`` or a non-finite command, the held coordinates
    take their held values and the others keep the last command.

    Args:
        u: The command (k,).
        lo: Lower bounds (k,).
        hi: Upper bounds (k,).
        resolve: See :data:`Resolver`.
        at_bound: Hold at the bound crossed (``True``) or at zero.

    Returns:
        The command after redistribution (not clipped) and which coordinates were held.
    """
    held = np.zeros(u.size, dtype=bool)
    values = np.zeros(u.size)
    cur = u
    for _ in range(u.size):
        over = ((cur < lo) | (cur > hi)) & ~held
        if not over.any():
            break
        values[over] = np.clip(cur[over], lo[over], hi[over]) if at_bound else 0.0
        held |= over
        if held.all():
            cur = np.where(held, values, cur)
            break
        idx = np.flatnonzero(held)
        new = resolve(idx, values[idx])
        if new is None or not np.all(np.isfinite(new)):
            cur = np.where(held, values, cur)
            break
        cur = new
    return cur, held


def _rotates(joint: pin.JointModel) -> bool:
    """Whether a joint's velocity is an angular one (not a prismatic joint)."""
    name = joint.shortname()
    return not (name.startswith("JointModelP") or "Prismatic" in name)


def zero_velocity_fallback(joint: pin.JointModel) -> float:
    """The velocity limit taken for a URDF ``velocity="0"``: 2π rad/s, or 1 m/s for a prismatic joint."""
    if _rotates(joint):
        return ZERO_VELOCITY_FALLBACK_ROTATION
    return ZERO_VELOCITY_FALLBACK_TRANSLATION
