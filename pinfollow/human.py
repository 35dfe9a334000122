"""Human-like leaders: a simulated participant and a recorded one.

Both implement the leader interface of :mod:`pinfollow.leaders`::

    leader.reset()
    qdot_L = leader.command(q, x_d, t)

:class:`SimulatedHuman` is a participant of the paper's experiment (section V) in
simulation. It differs from the ideal leader of eq. 6 in what the paper blames for the
experiment's gap to the simulations ("unmodeled/unexpected dynamics", "delayed
observations"):

* its own internal model: its own W and K, which need not be the follower's;
* a reaction delay τ: it sees the hand position and the target as they were at t − τ;
* motor noise on its joint velocities, constant plus signal-dependent;
* a bounded joint speed;
* optionally bell-shaped reaching: a minimum-jerk path toward each new target, tracked
  with feedback, instead of the first-order ``v_L = −γ (x − x_d)`` of eq. 2.

It plans with the inverse kinematics of eq. 4 over the joints it believes take part:
all of them (``mode="paper"``: eq. 6 line 1, it keeps its rows), or only its own with the
Jacobian it sees when the follower is a known linear map ``q̇_F = S q̇_L`` (``"aware"``:
``J_seen = J_L + J_F S``; the paper trained participants on FE and SS), or all joints as
its own (``"all"``: condition HC, read back by :class:`ParticipantJoints`).

:class:`RecordedLeader` replays leader joint angles over time (e.g. motion capture) in
open loop: ``q̇_L,k = (q_rec(t_k + dt) − q_rec(t_k)) / dt``, so under the forward-Euler
loop ``q_L(t_k) = q_rec(t_k)`` exactly.
"""

from __future__ import annotations

import bisect
import csv
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import PinfollowError
from .followers import Follower
from .inverse import DEFAULT_DAMPING, Damping, WeightedInverse
from .kinematics import TaskKinematics
from .partition import JointPartition
from .posture import Posture
from .task import FrameTask

REACHING_MODES = ("minimum-jerk", "proportional")
PLANNING_MODES = ("paper", "aware", "all")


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


class _DelayLine:
    """Samples of (t, value); ``at(t)`` is the latest sample taken at or before ``t``.

    Queries come in non-decreasing ``t`` (the loop's time minus a fixed delay), so the
    samples before the one last returned are never needed again: they are dropped, in
    blocks, and a run of any length keeps only about a delay's worth of samples.
    """

    #: Dropped samples are removed once this many have accumulated (amortised cost).
    PRUNE = 1024

    def __init__(self) -> None:
        self.times: list[float] = []
        self.values: list[np.ndarray] = []

    def clear(self) -> None:
        self.times.clear()
        self.values.clear()

    def push(self, t: float, value: np.ndarray) -> None:
        self.times.append(t)
        self.values.append(np.array(value, dtype=float))

    def at(self, t: float) -> np.ndarray:
        i = bisect.bisect_right(self.times, t + 1e-9) - 1
        if i >= self.PRUNE:  # later queries are at t or after: nothing before i is asked
            del self.times[:i]
            del self.values[:i]
            i = 0
        return self.values[max(i, 0)]


class SimulatedHuman:
    """A simulated participant leading the chain (see the module docstring).

    Per call at time t, with τ the delay and ``x̃ = x(t − τ)``, ``x̃_d = x_d(t − τ)``:

    * proportional reaching: ``v = −γ (x̃ − x̃_d)`` (eq. 2 on delayed observations);
    * minimum-jerk reaching: when a new target is perceived at ``t₀`` a path
      ``x_r(t) = x̃(t₀) + (x̃_d − x̃(t₀)) s(t)`` of duration D is planned and
      ``v = ẋ_r(t) − γ (x̃ − x_r(t − τ))`` (feedforward plus delayed feedback);
    * ``q̇ = J#_h v + N_h q̂̇_h`` (eq. 4) with the participant's W and K, over the joints of
      its planning mode; then each speed is bounded by ``max_speed`` (the vector is
      scaled) and Gaussian noise of std ``noise + signal_noise·|q̇ᵢ|`` is added;
    * with ``joint_limits`` (the human's range of motion): a joint that would pass its
      position limit over the next step is held still and eq. 4 is solved again without
      it (the others take over), and each speed is finally cut to
      ``[(q_lo − q)/dt, (q_hi − q)/dt]``.

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task frame and axes.
        posture: The participant's posture (``q̂`` and its own K).
        weights: The participant's W over the active joints (n,).
        gain: γ [1/s].
        participant: Delay, noise, speed bound and reaching of this participant.
        mode: ``"paper"``, ``"aware"`` (with ``synergy``) or ``"all"`` (condition HC).
        synergy: ``S`` of ``q̇_F = S q̇_L`` for ``mode="aware"`` (FE: zeros).
        dt: The loop's time step [s], for the range of motion (``None``: a joint at its
            limit only stops; it may pass it by one step).
    """

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        weights: np.ndarray,
        gain: float,
        participant: Participant,
        *,
        mode: str = "paper",
        synergy: np.ndarray | None = None,
        damping: Damping = DEFAULT_DAMPING,
        dt: float | None = None,
    ):
        if mode not in PLANNING_MODES:
            raise PinfollowError(f"planning mode must be one of {PLANNING_MODES}; got {mode!r}")
        if mode == "aware" and synergy is None:
            raise PinfollowError("an aware participant needs the follower's synergy S")
        if not (gain > 0 and math.isfinite(gain)):
            raise PinfollowError(f"the task gain must be a positive number; got {gain!r}")
        self.partition = partition
        self.posture = posture
        self.gain = float(gain)
        self.participant = participant
        self.mode = mode
        self.kinematics = TaskKinematics(model, partition, task)
        self._active = partition.active_idx
        weights = np.asarray(weights, dtype=float)
        self.synergy = None if synergy is None else np.asarray(synergy, dtype=float)
        w = weights[partition.leader_slice] if mode == "aware" else weights
        self.inverse = WeightedInverse(w, damping)
        self._x = _DelayLine()
        self._xd = _DelayLine()
        joints = partition.active_idx if mode == "all" else partition.leader_idx
        self._range = _range_of_motion(model, joints) if participant.joint_limits else None
        self._frozen: dict[tuple[int, ...], WeightedInverse] = {}
        self.dt = dt
        self.reset()

    def reset(self) -> None:
        """Forget observations and plans; restart the noise from the participant's seed."""
        self._x.clear()
        self._xd.clear()
        self._rng = np.random.default_rng(self.participant.seed)
        self._goal: np.ndarray | None = None
        self._start = np.zeros(0)
        self._t0 = 0.0
        #: The last full plan over the active joints (mode "all": the follower's share).
        self.last_plan = np.zeros(self.partition.n_active)

    def _reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Minimum-jerk path position and velocity at ``t`` [m, m/s]."""
        D = self.participant.movement_time
        p, dp = minimum_jerk((t - self._t0) / D)
        span = self._goal - self._start
        return self._start + span * p, span * (dp / D)

    def intended_velocity(self, x_seen: np.ndarray, xd_seen: np.ndarray, t: float) -> np.ndarray:
        """The task velocity the participant intends [m/s] from what it saw."""
        if self.participant.reaching == "proportional":
            return -self.gain * (x_seen - xd_seen)
        if self._goal is None or np.any(xd_seen != self._goal):
            self._goal, self._start, self._t0 = xd_seen.copy(), x_seen.copy(), t
        _, vel = self._reference(t)
        pos_then, _ = self._reference(t - self.participant.delay)
        return vel - self.gain * (x_seen - pos_then)

    def command(self, q: np.ndarray, x_d: np.ndarray, t: float) -> np.ndarray:
        """The participant's leader joint velocities (l,) [rad/s]."""
        x, J = self.kinematics.evaluate(q)
        self._x.push(t, x)
        self._xd.push(t, x_d)
        seen = t - self.participant.delay
        v = self.intended_velocity(self._x.at(seen), self._xd.at(seen), t)
        hat = self.posture.velocity(q)[self._active]
        qdot = self._plan(J, v, hat, ())
        if self._range is not None:
            qdot = self._redistribute(q, J, v, hat, qdot)
        qdot = self._motor(qdot)
        if self._range is not None:
            qdot = self._within_range(q, qdot)
        if self.mode == "all":
            self.last_plan = qdot
            return qdot[self.partition.leader_slice]
        return qdot

    def _plan(
        self, J: np.ndarray, v: np.ndarray, hat: np.ndarray, frozen: tuple[int, ...]
    ) -> np.ndarray:
        """Eq. 4 over the joints of the planning mode, with the ``frozen`` ones held still."""
        inverse = self.inverse if not frozen else self._frozen_inverse(frozen)
        ls, fs = self.partition.leader_slice, self.partition.follower_slice
        if self.mode == "aware":
            return inverse.solve(J[:, ls] + J[:, fs] @ self.synergy, v, hat[ls])
        qdot = inverse.solve(J, v, hat)
        return qdot[ls] if self.mode == "paper" else qdot

    def _frozen_inverse(self, frozen: tuple[int, ...]) -> WeightedInverse:
        inverse = self._frozen.get(frozen)
        if inverse is None:
            w = self.inverse.weights.copy()
            w[list(frozen)] = np.inf
            inverse = self._frozen[frozen] = WeightedInverse(w, self.inverse.damping)
        return inverse

    def _redistribute(
        self, q: np.ndarray, J: np.ndarray, v: np.ndarray, hat: np.ndarray, qdot: np.ndarray
    ) -> np.ndarray:
        """A joint that would leave its range is held still and the plan made again without it.

        As a person at the end of a joint's range moves the others: the joints it plans
        with come first in the inverse's weights, so a held joint gets an infinite weight.
        """
        lo, hi = self._range_bounds(q)
        frozen: tuple[int, ...] = ()
        for _ in range(qdot.size):
            over = [i for i in np.flatnonzero((qdot < lo) | (qdot > hi)) if i not in frozen]
            if not over:
                break
            frozen = tuple(sorted({*frozen, *(int(i) for i in over)}))
            qdot = self._plan(J, v, hat, frozen)
        return qdot

    def _range_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint speeds that keep each commanded joint inside its range over the next step."""
        q_index, lower, upper = self._range
        pos = q[q_index]
        if self.dt is None:  # no step length: only stop at the limit
            return np.where(pos <= lower, 0.0, -np.inf), np.where(pos >= upper, 0.0, np.inf)
        return (lower - pos) / self.dt, (upper - pos) / self.dt

    def _within_range(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Cut each speed so that no joint passes its position limit over the next step."""
        lo, hi = self._range_bounds(q)
        bound = self.participant.max_speed
        return np.clip(qdot, np.maximum(lo, -bound), np.minimum(hi, bound))

    def _motor(self, qdot: np.ndarray) -> np.ndarray:
        """Bound the joint speeds (scaling the vector), then add motor noise."""
        p = self.participant
        peak = float(np.max(np.abs(qdot))) if qdot.size else 0.0
        if peak > p.max_speed:
            qdot = qdot * (p.max_speed / peak)
        sd = p.noise + p.signal_noise * np.abs(qdot)
        return qdot + sd * self._rng.standard_normal(qdot.size)


def _range_of_motion(model: pin.Model, tangent: np.ndarray) -> tuple[np.ndarray, ...]:
    """Configuration index and position limits of each tangent coordinate in ``tangent``.

    Joints with one coordinate (revolute, prismatic) take the model's limits; others
    (continuous, spherical, free-flyer) are unbounded here.
    """
    q_index = np.zeros(tangent.size, dtype=np.intp)
    lower = np.full(tangent.size, -np.inf)
    upper = np.full(tangent.size, np.inf)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nq != 1 or joint.nv != 1:
            continue
        hits = np.flatnonzero(tangent == joint.idx_v)
        if hits.size:
            i = hits[0]
            q_index[i] = joint.idx_q
            lower[i] = model.lowerPositionLimit[joint.idx_q]
            upper[i] = model.upperPositionLimit[joint.idx_q]
    return q_index, lower, upper


class ParticipantJoints(Follower):
    """The follower joints moved by the participant itself (condition HC, centralized).

    Returns the follower rows of the participant's last full plan
    (:class:`SimulatedHuman` in mode ``"all"``); the loop asks the leader first.
    """

    def __init__(
        self,
        model: pin.Model,
        partition: JointPartition,
        task: FrameTask,
        posture: Posture,
        human: SimulatedHuman,
    ):
        super().__init__(model, partition, task, posture)
        if human.mode != "all":
            raise PinfollowError("ParticipantJoints needs a participant planning all joints")
        self.human = human

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102 (documented in Follower)
        self.check_measurement(q, xdot, dt)
        return np.array(self.human.last_plan[self.partition.follower_slice])


def read_recording(
    path: str | os.PathLike[str], joints: Sequence[str]
) -> tuple[np.ndarray, np.ndarray]:
    """Read a recording: a CSV with a ``t`` column [s] and one column per leader joint.

    A joint's column is ``q.<joint>`` (the trajectory.csv layout) or ``<joint>``; other
    columns are ignored, so a run's ``trajectory.csv`` is a valid recording.

    Returns:
        Times (K,) increasing, and angles (K × len(joints)) [rad or m].

    Raises:
        PinfollowError: Missing file or column, non-numeric values, times not increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise PinfollowError(f"{path}: recording not found")
    with path.open(newline="") as fh:
        rows = [r for r in csv.reader(fh) if r]
    if len(rows) < 3:
        raise PinfollowError(f"{path}: a recording needs a header and at least two samples")
    header = [h.strip() for h in rows[0]]
    col = {h: i for i, h in enumerate(header)}
    if "t" not in col:
        raise PinfollowError(f"{path}: no 't' column; columns: {', '.join(header)}")
    idx = []
    for name in joints:
        key = f"q.{name}" if f"q.{name}" in col else name
        if key not in col:
            raise PinfollowError(
                f"{path}: no column for leader joint {name!r} (expected 'q.{name}' or "
                f"'{name}'); columns: {', '.join(header)}"
            )
        idx.append(col[key])
    try:
        data = np.array([[float(r[col["t"]])] + [float(r[i]) for i in idx] for r in rows[1:]])
    except (ValueError, IndexError) as exc:
        raise PinfollowError(f"{path}: not a numeric table ({exc})") from None
    t = data[:, 0]
    if not np.all(np.isfinite(data)) or np.any(np.diff(t) <= 0):
        raise PinfollowError(f"{path}: times must be finite and strictly increasing")
    return t, data[:, 1:]


class RecordedLeader:
    """Replays recorded leader joint angles in open loop (no task feedback).

    ``q̇_L,k = (q_rec(t_k + dt) − q_rec(t_k)) / dt`` with ``q_rec`` the linear
    interpolation of the samples (held at the ends), so a run started at
    ``q_L(0) = q_rec(0)`` passes through ``q_rec(t_k)`` at every step.

    Args:
        partition: Leader and follower joints (one-coordinate leader joints).
        times: Sample times (K,) [s], increasing.
        angles: Samples (K × l) [rad or m].
        dt: The loop's time step [s].
    """

    def __init__(self, partition: JointPartition, times: np.ndarray, angles: np.ndarray, dt: float):
        times = np.asarray(times, dtype=float)
        angles = np.asarray(angles, dtype=float).reshape(times.size, -1)
        if angles.shape[1] != partition.n_leader:
            raise PinfollowError(
                f"a recording of {angles.shape[1]} joints for {partition.n_leader} leader coordinates"
            )
        if not dt > 0:
            raise PinfollowError(f"dt must be positive; got {dt!r}")
        self.times, self.angles, self.dt = times, angles, float(dt)

    def position(self, t: float) -> np.ndarray:
        """The recorded leader angles at ``t`` (linear interpolation) (l,)."""
        return np.array([np.interp(t, self.times, a) for a in self.angles.T])

    def reset(self) -> None:
        """A recording has no state."""

    def command(self, q: np.ndarray, x_d: np.ndarray, t: float) -> np.ndarray:
        """Forward difference of the recording over the coming step (l,) [rad/s]."""
        return (self.position(t + self.dt) - self.position(t)) / self.dt
