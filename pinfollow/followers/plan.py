"""A follower's step declared as the intent filter's tick, so that the safety stage can run it.

The intent filter's step (eq. 6 lines 2–3) needs nothing the safety stage does not compute
for its own checks: the task Jacobian ``J``, ``A = J W⁻¹ Jᵀ`` and its smallest eigenvalue
σ. A follower whose step is exactly that tick offers an :class:`IntentPlan` through the one
plan hook, :meth:`pinfollow.followers.base.Follower.intent_plan`, and the stage runs the
tick itself on the backend it was built with (:data:`pinfollow.control.settings.BACKENDS`):
in one compiled kernel with its checks (``compiled``, the follower's packed buffers
:attr:`IntentPlan.kernel`), or on the Python floats of its checks (``floats``,
:meth:`IntentPlan.tick_floats`). The ``reference`` backend, and every tick the other two
hand it, calls the follower's own step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fast import kernels
from ..law.inverse import WeightedInverse
from ..law.posture import Posture


def estimate_step(alpha: float, dt: float) -> float:
    """The Euler step ``a`` of ``v_F ← v_F − a (v_F − ẋ)``: ``a = min(α·dt, 1)``.

    Explicit Euler of eq. 6 line 3 is ``a = α·dt``, unstable for α·dt > 2 (a late tick, a
    coarse loop); capped at 1, ``v_F`` stays between its last value and ``ẋ``, so the
    estimate stays bounded for any ``dt``. The compiled tick
    (:func:`pinfollow.fast.kernels.intent_filter_step`) applies the same rule.
    """
    a = dt * alpha
    return 1.0 if a > 1.0 else a


@dataclass(frozen=True)
class IntentPlan:
    """The intent filter's tick of one follower (eq. 6 lines 2–3), for the safety stage.

    Attributes:
        alpha: α, the rate of the estimate [1/s].
        synergy: Whether the estimate follows ``ẋ`` (``False``: PC-N, ``v_F`` held).
        inverse: The follower's weighted inverse (its W and damping, eq. 4–5).
        posture: q̂ and K of the null-space term, ``None`` without it (PC-S).
        active: Tangent indices of the active joints (n,): the columns of ``J``.
        rows: The follower's entries among the active joints' velocities.
        kernel: The follower's compiled tick (packed buffers, posture velocity computed
            in the kernel) when its step runs in the kernels; ``None`` otherwise.
    """

    alpha: float
    synergy: bool
    inverse: WeightedInverse
    posture: Posture | None
    active: np.ndarray
    rows: slice
    kernel: kernels.TickPlan | None

    @property
    def floats_apply(self) -> bool:
        """:meth:`tick_floats` applies: every weight positive and finite."""
        return self.inverse.floats_apply

    def tick_floats(
        self,
        v_F: np.ndarray,
        q: np.ndarray,
        xdot: list[float],
        dt: float,
        rows: list[list[float]],
        A: list[list[float]],
        sigma: float,
    ) -> np.ndarray | None:
        """The tick on Python floats, from the stage's ``J``, ``A`` and σ.

        Eq. 6 line 3 on floats (the arithmetic of the follower's NumPy step), then eq. 6
        line 2 by :meth:`pinfollow.law.inverse.WeightedInverse.solve_floats` (which records
        σ and λ² in :attr:`inverse`). Equal to the follower's NumPy step to rounding
        (``tests/control/test_guard_fast.py``).

        Args:
            v_F: The follower's estimate (m,) [m/s], updated in place when the tick is done.
            q: The measured configuration (nq,), already checked.
            xdot: The measured task velocity (m,) [m/s], already checked.
            dt: The tick [s], already checked.
            rows: ``J`` over the active joints, as lists (m × n).
            A: ``J W⁻¹ Jᵀ`` with the follower's W (m × m).
            sigma: Its smallest eigenvalue.

        Returns:
            The follower's command (n − l,), or ``None`` with ``v_F`` unchanged where this
            does not apply: an exactly singular undamped task (its pseudo-inverse is the
            NumPy step's), or a command that is not finite (the follower's step refuses
            that tick).
        """
        v = v_F.tolist()
        if self.synergy:
            a = estimate_step(self.alpha, dt)
            v = [vi - a * (vi - xi) for vi, xi in zip(v, xdot, strict=True)]
        hat = None
        if self.posture is not None:
            hat = self.posture.velocity(q)[self.active].tolist()
        out = self.inverse.solve_floats(rows, v, hat, A, sigma, self.rows)
        if out is None or not math.isfinite(sum(out)):
            return None
        if self.synergy:
            v_F[:] = v
        return np.array(out)
