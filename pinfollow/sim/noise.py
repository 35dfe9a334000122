"""Models of the follower's task-velocity sensor for simulation: noise, bias, delay, dropouts.

In :func:`pinfollow.simulate` the follower observes ``ẋ`` through a
:class:`MeasurementModel` (config ``simulation.measurement``)::

    ẋ_meas,k = ẋ_{k−d} + b + n_k,      n_k ~ N(0, diag(σ²)),   d = round(delay / dt)

where ``ẋ_j`` for ``j < 0`` is zero (the chain at rest before the start), ``b`` the
bias [m/s] and ``σ`` the noise standard deviation [m/s]; with probability ``dropout`` a
tick delivers nothing (``None``, a dropped sample). The recorded ``xdot`` column stays the
true ``J q̇``; the measured value goes to the ``xdot_meas.<axis>`` columns.

The intent filter of eq. 6 line 3 is a first-order low-pass of the measurement: with
``a = α·dt`` (explicit Euler) and white noise of standard deviation σ, the stationary
standard deviation of the estimate's noise is ``σ·sqrt(a / (2 − a))`` (see
:func:`estimate_noise_gain`), while the estimate lags the true velocity by ``1/α``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

from ..errors import PinfollowError


def estimate_noise_gain(alpha: float, dt: float) -> float:
    """std(v_F noise) / std(ẋ noise) of the Euler filter ``v ← v − α dt (v − y)``.

    The filter ``v_{k+1} = (1 − a) v_k + a y_k`` with ``a = α dt`` and white ``y`` has the
    stationary variance ``a² σ² / (1 − (1 − a)²) = σ² a / (2 − a)``.
    """
    a = alpha * dt
    if not 0 < a < 2:
        raise PinfollowError(f"alpha * dt must be in (0, 2) for a stable filter, got {a:g}")
    return math.sqrt(a / (2.0 - a))


#: Longest delay, in steps, a sensor model keeps in its buffer.
MAX_DELAY_STEPS = 1e6


class MeasurementModel:
    """A task-velocity sensor with white noise, a constant bias, a delay and dropouts.

    Args:
        dim: Task dimension m.
        dt: Simulation step [s].
        noise: Standard deviation of the noise per axis [m/s] (a number or m numbers), ≥ 0.
        bias: Constant bias per axis [m/s] (a number or m numbers).
        delay: Delay [s], ≥ 0, rounded to whole steps.
        dropout: Probability in [0, 1) that a tick delivers no sample.
        seed: Seed of the random generator (runs are reproducible).
    """

    def __init__(
        self,
        dim: int,
        dt: float,
        noise: float | Sequence[float] = 0.0,
        bias: float | Sequence[float] = 0.0,
        delay: float = 0.0,
        dropout: float = 0.0,
        seed: int = 0,
    ):
        self.dim = int(dim)
        self.noise = self._per_axis(noise, "noise")
        self.bias = self._per_axis(bias, "bias")
        if np.any(self.noise < 0):
            raise PinfollowError(f"measurement noise must be >= 0, got {self.noise.tolist()}")
        if not (delay >= 0 and math.isfinite(delay)):
            raise PinfollowError(f"measurement delay must be >= 0 s, got {delay!r}")
        if delay / dt > MAX_DELAY_STEPS:
            raise PinfollowError(
                f"measurement delay must be at most {MAX_DELAY_STEPS:g} steps of dt = {dt:g} s, "
                f"got {delay!r} s"
            )
        if not 0 <= dropout < 1:
            raise PinfollowError(f"measurement dropout must be in [0, 1), got {dropout!r}")
        self.delay_steps = int(round(delay / dt))
        self.delay = self.delay_steps * dt
        self.dropout = float(dropout)
        self.seed = int(seed)
        self.reset()

    def _per_axis(self, value: float | Sequence[float], name: str) -> np.ndarray:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        if arr.size == 1:
            arr = np.full(self.dim, float(arr[0]))
        if arr.shape != (self.dim,) or not np.all(np.isfinite(arr)):
            raise PinfollowError(
                f"measurement {name}: expected a number or {self.dim} finite numbers, "
                f"got {arr.tolist()}"
            )
        return arr

    @property
    def is_identity(self) -> bool:
        """True when the sensor returns the true value (no noise, bias, delay or dropout)."""
        return (
            not np.any(self.noise)
            and not np.any(self.bias)
            and self.delay_steps == 0
            and self.dropout == 0
        )

    def reset(self) -> None:
        """Restart the random generator and empty the delay line."""
        self._rng = np.random.default_rng(self.seed)
        self._line: deque[np.ndarray] = deque(
            [np.zeros(self.dim)] * self.delay_steps, maxlen=self.delay_steps + 1
        )

    def observe(self, xdot: np.ndarray | None) -> np.ndarray | None:
        """The measurement of the true ``xdot`` (m,) [m/s]; ``None`` in, ``None`` out."""
        if xdot is None:
            return None
        self._line.append(np.array(xdot, dtype=float))
        sample = self._line.popleft()
        # draw every tick, so a dropout does not shift the noise sequence of later ticks
        n = self._rng.standard_normal(self.dim) * self.noise
        drop = self.dropout > 0 and self._rng.random() < self.dropout
        if drop:
            return None
        return sample + self.bias + n
