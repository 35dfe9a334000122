"""The parameters a fit searches: dotted config keys, their bounds and their scale.

Bounds come, in this order of precedence, from ``--param KEY=LOW:HIGH`` (step 2), from
the config's ``fit.bounds`` (``{dotted key: [low, high]}``, either step) and from the
defaults below, which are set around the config's own value ``v`` of each key:

=====================================================  ==================  =====
key                                                    default bounds      scale
=====================================================  ==================  =====
``leader.participant.weights.<joint>``                 ``[v/10, 10 v]``    log
``leader.participant.posture_gains.<joint>``           ``[v/10, 10 v]``    log
``leader.participant.gain``                            ``[v/10, 10 v]``    log
``leader.participant.delay``                           ``[0, 0.5]`` s      linear
``leader.participant.movement_time``                   ``[v/5, 5 v]``      log
``leader.participant.noise``                           ``[1e-4, 1]`` rad/s log
``leader.participant.signal_noise``                    ``[1e-4, 1]``       log
``leader.participant.max_speed`` (only if named)       ``[v/3, 3 v]``      log
``follower.alpha``                                     ``[v/4, 4 v]``      log
``follower.weights.<joint>``                           ``[v/10, 10 v]``    log
``posture.gains.<joint>``                              ``[v/10, 10 v]``    log
any other key (``--param``)                            as given            log if low > 0
=====================================================  ==================  =====

A posture gain's upper bound is also kept below ``α_low/1.1`` and α's lower bound above
``1.1·max(γ, K)``, so that every candidate keeps the paper's sufficient conditions
``α > γ`` and ``α > K``. Positive parameters are searched on a log scale (a factor of two
is the same step everywhere), the delay on a linear one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError

#: Default bounds of the delay [s].
DELAY_BOUNDS = (0.0, 0.5)
#: Default bounds of the constant and the signal-dependent motor noise.
NOISE_BOUNDS = (1e-4, 1.0)


@dataclass(frozen=True)
class Parameter:
    """One searched parameter.

    Attributes:
        key: Dotted config key (``leader.participant.delay``).
        low: Lower bound (in the key's unit).
        high: Upper bound.
        start: Where the search starts (the config's value, clipped to the bounds).
        log: Searched on a log scale.
    """

    key: str
    low: float
    high: float
    start: float
    log: bool

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ConfigError(
                f"bounds of {self.key}: expected low < high, both finite; got "
                f"[{self.low!r}, {self.high!r}]"
            )
        if self.log and self.low <= 0:
            raise ConfigError(f"bounds of {self.key}: a log-scale parameter needs low > 0")

    def to_u(self, value: float) -> float:
        """The search coordinate of ``value``."""
        return math.log(value) if self.log else float(value)

    def from_u(self, u: float) -> float:
        """The value at search coordinate ``u``."""
        return math.exp(u) if self.log else float(u)


@dataclass(frozen=True)
class Space:
    """An ordered set of parameters, mapped to and from a search vector ``u``."""

    params: tuple[Parameter, ...]

    @property
    def keys(self) -> list[str]:
        """The dotted keys, in order."""
        return [p.key for p in self.params]

    @property
    def bounds(self) -> list[tuple[float, float]]:
        """Bounds in search coordinates."""
        return [(p.to_u(p.low), p.to_u(p.high)) for p in self.params]

    @property
    def start(self) -> np.ndarray:
        """The start in search coordinates."""
        return np.array([p.to_u(p.start) for p in self.params])

    def values(self, u: Sequence[float] | np.ndarray) -> dict[str, float]:
        """Dotted key → value at ``u``."""
        return {p.key: p.from_u(float(x)) for p, x in zip(self.params, u, strict=True)}

    def to_u(self, values: Mapping[str, float]) -> np.ndarray:
        """Search coordinates of values by key."""
        return np.array([p.to_u(values[p.key]) for p in self.params])

    def index(self, key: str) -> int:
        """Position of ``key``."""
        return self.keys.index(key)


def parse_param(text: str) -> tuple[str, tuple[float, float] | None]:
    """``KEY=LOW:HIGH`` (or ``KEY`` alone: default bounds) → (key, bounds or None).

    Raises:
        ConfigError: Not of that form, or bounds that are not two numbers low < high.
    """
    key, eq, rest = text.partition("=")
    key = key.strip()
    if not key or " " in key or not all(key.split(".")):
        raise ConfigError(f"--param {text!r}: expected KEY=LOW:HIGH with a dotted config key")
    if not eq:
        return key, None
    low, colon, high = rest.partition(":")
    try:
        lo, hi = float(low), float(high)
    except ValueError:
        lo = hi = math.nan
    if not colon or not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ConfigError(f"--param {text!r}: expected KEY=LOW:HIGH with two numbers LOW < HIGH")
    return key, (lo, hi)


def config_bounds(cfg: Mapping[str, Any], file: str | None) -> dict[str, tuple[float, float]]:
    """The config's ``fit.bounds``: ``{dotted key: [low, high]}``.

    Raises:
        ConfigError: Not a mapping of two-number lists with low < high.
    """
    fit = cfg.get("fit") or {}
    bounds = fit.get("bounds") or {}
    if not isinstance(bounds, Mapping):
        raise ConfigError(
            "expected a mapping {dotted key: [low, high]}", key="fit.bounds", file=file
        )
    out = {}
    for key, value in bounds.items():
        ok = (
            isinstance(value, list)
            and len(value) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
            and math.isfinite(value[0])
            and math.isfinite(value[1])
            and value[0] < value[1]
        )
        if not ok:
            raise ConfigError(
                f"expected [low, high], two numbers with low < high; got {value!r}",
                key=f"fit.bounds.{key}",
                file=file,
            )
        out[str(key)] = (float(value[0]), float(value[1]))
    return out


def default_bounds(key: str, value: float) -> tuple[float, float, bool]:
    """Default (low, high, log) of a key around its config value (the table above)."""
    tail = key.split(".")
    if key == "leader.participant.delay":
        return DELAY_BOUNDS[0], DELAY_BOUNDS[1], False
    if key in ("leader.participant.noise", "leader.participant.signal_noise"):
        return NOISE_BOUNDS[0], NOISE_BOUNDS[1], True
    if value <= 0:
        raise ConfigError(
            f"{key} is {value!r} in the config: give its bounds (--param {key}=LOW:HIGH or "
            f"fit.bounds.{key})"
        )
    factor = 10.0
    if key == "leader.participant.movement_time":
        factor = 5.0
    elif key == "follower.alpha":
        factor = 4.0
    elif key == "leader.participant.max_speed":
        factor = 3.0
    elif not (
        tail[-2] in ("weights", "posture_gains", "gains") or key == "leader.participant.gain"
    ):
        factor = 4.0
    return value / factor, value * factor, True


def make_parameter(key: str, value: float, given: tuple[float, float] | None) -> Parameter:
    """A parameter at its config value ``value``, with given or default bounds."""
    if given is None:
        low, high, log = default_bounds(key, value)
    else:
        low, high = given
        log = low > 0 and key != "leader.participant.delay"
    start = min(max(value, low), high)
    return Parameter(key, low, high, start, log)
