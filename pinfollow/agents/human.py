"""Models of people: a simulated participant's parameters, and recordings of real ones.

:class:`Participant` holds what makes a simulated participant of the paper's experiment
(section V) differ from the ideal leader of eq. 6 (its own W and K, a reaction delay,
motor noise, a speed bound, the way it reaches); :func:`draw_participants` draws a
reproducible group of them. The leader that moves like one is
:class:`pinfollow.leaders.SimulatedHuman`. :func:`read_recording` reads recorded leader
joint angles (a motion-capture CSV, or a run's ``trajectory.csv``), which
:class:`pinfollow.leaders.RecordedLeader` replays.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PinfollowError
from ..files.csvtable import read_numeric_csv

REACHING_MODES = ("minimum-jerk", "proportional")


@dataclass(frozen=True)
class Participant:
    """One simulated participant: what differs from the ideal model-based leader.

    Attributes:
        weights: The participant's own W by joint name (missing joints: the config's W).
        posture_gains: The participant's own K by joint name [1/s] (missing: the config's K).
        gain: γ of the participant's task feedback [1/s] (``None``: ``task.gain``).
        delay: Reaction delay τ of its observations of x and of the target [s], ≥ 0.
        noise: Constant motor noise, standard deviation of each joint velocity [rad/s].
        signal_noise: Signal-dependent motor noise, standard deviation per unit of
            commanded joint speed (dimensionless).
        max_speed: Bound on each joint speed [rad/s] (the command is scaled down).
        reaching: ``"minimum-jerk"`` (bell-shaped speed profile) or ``"proportional"``
            (eq. 2 on the delayed error).
        movement_time: Duration of a minimum-jerk reach [s].
        seed: Seed of the motor noise (same seed, same run).
        joint_limits: Keep the joints it moves inside the model's position limits (the
            URDF's, taken as the human's range of motion): each speed is cut so that no
            joint passes its limit over the next step.
    """

    weights: dict[str, float] = field(default_factory=dict)
    posture_gains: dict[str, float] = field(default_factory=dict)
    gain: float | None = None
    delay: float = 0.15
    noise: float = 0.01
    signal_noise: float = 0.05
    max_speed: float = 3.0
    reaching: str = "minimum-jerk"
    movement_time: float = 1.0
    seed: int = 0
    joint_limits: bool = True

    def __post_init__(self) -> None:
        def check(key: str, value: float, positive: bool = False) -> None:
            ok = value > 0 if positive else value >= 0
            if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
                need = "a positive" if positive else "a non-negative"
                raise PinfollowError(f"participant {key}: expected {need} number, got {value!r}")

        for key in ("delay", "noise", "signal_noise"):
            check(key, getattr(self, key))
        check("movement_time", self.movement_time, positive=True)
        if not (isinstance(self.max_speed, (int, float)) and self.max_speed > 0):
            raise PinfollowError(
                f"participant max_speed: expected a positive number, got {self.max_speed!r}"
            )
        if self.gain is not None:
            check("gain", self.gain, positive=True)
        if self.reaching not in REACHING_MODES:
            raise PinfollowError(
                f"participant reaching: expected one of {', '.join(REACHING_MODES)}, "
                f"got {self.reaching!r}"
            )
        for key in ("weights", "posture_gains"):
            for name, v in getattr(self, key).items():
                if not (isinstance(v, (int, float)) and v >= 0 and not math.isnan(v)):
                    raise PinfollowError(
                        f"participant {key}.{name}: expected a number >= 0, got {v!r}"
                    )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Participant:
        """A participant from the mapping of ``leader.participant``.

        Raises:
            PinfollowError: An unknown key or an invalid value (the message names it).
        """
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(values) - known)
        if unknown:
            raise PinfollowError(
                f"participant: unknown key(s) {', '.join(unknown)}; keys: {', '.join(sorted(known))}"
            )
        kwargs = dict(values)
        for key in ("weights", "posture_gains"):
            if key in kwargs:
                if not isinstance(kwargs[key], Mapping):
                    raise PinfollowError(f"participant {key}: expected a mapping by joint name")
                kwargs[key] = {str(k): float(v) for k, v in kwargs[key].items()}
        for key in ("delay", "noise", "signal_noise", "max_speed", "movement_time", "gain"):
            if key in kwargs and kwargs[key] is not None:
                v = kwargs[key]
                if isinstance(v, str) and v.strip().lower() in ("inf", ".inf"):
                    v = math.inf
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise PinfollowError(f"participant {key}: expected a number, got {v!r}")
                kwargs[key] = float(v)
        if "seed" in kwargs and not isinstance(kwargs["seed"], int):
            raise PinfollowError(f"participant seed: expected an integer, got {kwargs['seed']!r}")
        if "joint_limits" in kwargs and not isinstance(kwargs["joint_limits"], bool):
            raise PinfollowError(
                f"participant joint_limits: expected true or false, got {kwargs['joint_limits']!r}"
            )
        return cls(**kwargs)

    def to_mapping(self) -> dict[str, Any]:
        """Plain values for a config (the inverse of :meth:`from_mapping`)."""
        return asdict(self)


def draw_participants(
    n: int, seed: int, base: Participant | None = None, spread: float = 0.3
) -> list[Participant]:
    """Draw ``n`` participants around ``base``, reproducibly from ``seed``.

    Every positive parameter is multiplied by a log-normal factor ``exp(spread·z)``,
    ``z ~ N(0, 1)`` (so the median participant is ``base``); the hip weight stays the unit
    of W. Each participant gets its own noise seed, spawned from ``seed``. The same
    ``(n, seed, base, spread)`` always gives the same participants, and participant ``i``
    does not depend on ``n``.

    Args:
        n: Number of participants, ≥ 1.
        seed: Seed of the draw.
        base: The median participant (default: :class:`Participant` ()).
        spread: σ of the log of each factor.
    """
    if not isinstance(n, int) or n < 1:
        raise PinfollowError(f"the number of participants must be a positive integer; got {n!r}")
    base = base or Participant()
    out = []
    for child in np.random.SeedSequence(seed).spawn(n):
        rng = np.random.default_rng(child)

        def factor(s: float = spread, rng: np.random.Generator = rng) -> float:
            return float(np.exp(s * rng.standard_normal()))

        weights = {k: v * factor() for k, v in base.weights.items()}
        if "hip" in weights:  # W is defined up to scale: keep the hip as its unit
            weights["hip"] = base.weights["hip"]
        out.append(
            replace(
                base,
                weights=weights,
                posture_gains={k: v * factor() for k, v in base.posture_gains.items()},
                gain=None if base.gain is None else base.gain * factor(),
                delay=base.delay * factor(),
                noise=base.noise * factor(),
                signal_noise=base.signal_noise * factor(),
                max_speed=base.max_speed * factor(spread / 2),
                movement_time=base.movement_time * factor(),
                seed=int(child.generate_state(1)[0]),
            )
        )
    return out


def minimum_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk profile: position ``10s³ − 15s⁴ + 6s⁵`` and its derivative in s ∈ [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) ** 2


def read_recording(
    path: str | os.PathLike[str], joints: Sequence[str], *, until: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Read a recording: a CSV with a ``t`` column [s] and one column per leader joint.

    A joint's column is ``q.<joint>`` (the trajectory.csv layout) or ``<joint>``; other
    columns are ignored, so a run's ``trajectory.csv`` is a valid recording. The file is
    read with :func:`pinfollow.files.csvtable.read_numeric_csv`: errors name the missing
    columns, lines and column numbers, never the file's content.

    Args:
        path: The CSV file.
        joints: The leader joints.
        until: Stop reading after the first sample at or after this time [s] (a run
            needs the samples up to its end only).

    Returns:
        Times (K,) increasing, and angles (K × len(joints)) [rad or m].

    Raises:
        PinfollowError: Missing or unreadable file, missing columns, non-numeric values,
            times not finite and increasing.
    """
    path = Path(path)

    def columns(header: list[str]) -> list[int]:
        col = {h: i for i, h in enumerate(header)}
        missing = [] if "t" in col else ["t"]
        for name in joints:
            if f"q.{name}" not in col and name not in col:
                missing.append(f"q.{name} (or {name})")
        if missing:
            raise PinfollowError(
                f"{path}: a recording needs the columns t and one per leader joint; missing "
                f"{', '.join(missing)}"
            )
        return [col["t"]] + [col[f"q.{n}"] if f"q.{n}" in col else col[n] for n in joints]

    header, data = read_numeric_csv(
        path, what="recording", stop_column="t", stop_at=until, check_header=columns
    )
    idx = columns(header)
    if len(data) < 2:
        raise PinfollowError(f"{path}: a recording needs a header and at least two samples")
    t = data[:, idx[0]]
    angles = data[:, idx[1:]]
    bad = np.flatnonzero(~np.isfinite(t) | ~np.isfinite(angles).all(axis=1))
    if bad.size:
        raise PinfollowError(
            f"{path}: sample {bad[0] + 1} is not finite (times and angles must be)"
        )
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        raise PinfollowError(
            f"{path}: times must be strictly increasing; sample {back[0] + 2} is not after "
            "the one before"
        )
    return t.copy(), angles.copy()
