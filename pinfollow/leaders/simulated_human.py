"""A simulated participant of the paper's experiment (section V), leading the chain.

It differs from the ideal leader of eq. 6 in what the paper blames for the experiment's
gap to the simulations ("unmodeled/unexpected dynamics", "delayed observations"):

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
its own (``"all"``: condition HC, read back by
:class:`~pinfollow.leaders.simulated_human.ParticipantJoints`).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..agents.base import AgentContext
from ..agents.human import Participant, minimum_jerk
from ..agents.parameters import Parameter
from ..errors import PinfollowError, suggest
from ..followers.base import Follower
from ..law.inverse import DEFAULT_DAMPING, Damping, WeightedInverse
from ..law.limits import redistribute
from ..law.partition import JointPartition, tangent_vector
from ..law.posture import Posture, posture_from_names
from ..law.task import FrameTask, task_velocity
from .base import ASSUMES, Leader

if TYPE_CHECKING:
    from typing_extensions import Self

PLANNING_MODES = ("paper", "aware", "all")


def _participant_mapping(value: Mapping[str, Any]) -> dict[str, Any]:
    """``leader.participant`` with every default filled in (null: the default)."""
    return Participant.from_mapping({k: v for k, v in value.items() if v is not None}).to_mapping()


PARTICIPANT = Parameter(
    "participant",
    "mapping",
    "The participant model (below).",
    default={},
    default_doc="all defaults",
    resolve=_participant_mapping,
)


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


class SimulatedHuman(Leader):
    """A simulated participant: delayed observations, motor noise, a speed bound, a reach model.

    See the module docstring.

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

    type_name = "simulated-human"
    keeps_speed_limits = True
    parameters = (ASSUMES, PARTICIPANT)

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
        super().__init__(model, partition, task, posture)
        self.gain = float(gain)
        self.participant = participant
        self.mode = mode
        self._active = partition.active_idx
        weights = np.asarray(weights, dtype=float)
        self.synergy = None if synergy is None else np.asarray(synergy, dtype=float)
        w = weights[partition.leader_slice] if mode == "aware" else weights
        self.inverse = WeightedInverse(w, damping)
        self._x = _DelayLine()
        self._xd = _DelayLine()
        joints = partition.active_idx if mode == "all" else partition.leader_idx
        self._range = _range_of_motion(model, joints) if participant.joint_limits else None
        self.dt = dt
        self.reset()

    @classmethod
    def from_config(cls, ctx: AgentContext, params: Mapping[str, Any]) -> Self:
        """The participant of ``leader.participant`` over the config's weights and posture.

        Its W is ``weights``, then ``leader.weights``, then the participant's own; its K is
        ``posture.gains`` then the participant's. With a centralized follower (condition
        HC) it plans all joints itself; with ``assumes: aware`` and a follower that is a
        linear map of the leader it plans with that map.
        """
        participant = Participant.from_mapping(params["participant"])
        active = ctx.partition.leader_names + ctx.partition.follower_names
        for name in participant.weights:
            if name not in active:
                raise ctx.error(
                    f"participant.weights.{name}",
                    "weights are for the leader and follower joints only; "
                    f"{name!r} is neither.{suggest(name, active)} "
                    f"Active joints: {', '.join(active)}",
                )
        follower = ctx.follower
        synergy = None
        if params["assumes"] == "aware" and isinstance(follower, Follower):
            synergy = follower.linear_map()
        hc = isinstance(follower, Follower) and type(follower).condition == "HC"
        mode = "all" if hc else ("aware" if synergy is not None else "paper")
        with ctx.located("participant"):
            weights = tangent_vector(
                ctx.model, {**ctx.weights_by_name, **participant.weights}, active, default=1.0
            )
            posture = posture_from_names(
                ctx.model, dict(ctx.reference), {**ctx.posture_gains, **participant.posture_gains}
            )
            return cls(
                ctx.model, ctx.partition, ctx.task, posture, weights,
                participant.gain or ctx.gain, participant, mode=mode, synergy=synergy,
                damping=ctx.damping, dt=ctx.dt,
            )  # fmt: skip

    def follower_for(self, follower: Follower) -> Follower:
        """In mode ``"all"`` (HC) the participant moves the follower joints itself."""
        if self.mode != "all":
            return follower
        return ParticipantJoints(self.model, self.partition, self.task, self.posture, self)

    def reset(self) -> None:
        """Forget observations and plans; restart the noise from the participant's seed."""
        self._x.clear()
        self._xd.clear()
        self._rng = np.random.default_rng(self.participant.seed)
        self._goal: np.ndarray | None = None
        self._start = np.zeros(0)
        self._span = np.zeros(0)
        self._t0 = 0.0
        #: The last full plan over the active joints (mode "all": the follower's share).
        self.last_plan = np.zeros(self.partition.n_active)

    def _reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Minimum-jerk path position and velocity at ``t`` [m, m/s]."""
        D = self.participant.movement_time
        p, dp = minimum_jerk((t - self._t0) / D)
        span = self._span  # goal − start, set with the goal by intended_velocity
        return self._start + span * p, span * (dp / D)

    def intended_velocity(self, x_seen: np.ndarray, xd_seen: np.ndarray, t: float) -> np.ndarray:
        """The task velocity the participant intends [m/s] from what it saw."""
        if self.participant.reaching == "proportional":
            return task_velocity(x_seen, xd_seen, self.gain)
        if self._goal is None or np.any(xd_seen != self._goal):
            self._goal, self._start, self._t0 = xd_seen.copy(), x_seen.copy(), t
            self._span = self._goal - self._start
        _, vel = self._reference(t)
        pos_then, _ = self._reference(t - self.participant.delay)
        return vel + task_velocity(x_seen, pos_then, self.gain)

    def command(self, q: np.ndarray, x_d: np.ndarray, t: float) -> np.ndarray:
        """The participant's leader joint velocities (l,) [rad/s]."""
        x, J = self.kinematics.evaluate(q)
        self._x.push(t, x)
        self._xd.push(t, x_d)
        seen = t - self.participant.delay
        v = self.intended_velocity(self._x.at(seen), self._xd.at(seen), t)
        hat = self.posture.velocity(q)[self._active]
        qdot = self._plan(J, v, hat)
        bounds = self._range_bounds(q) if self._range is not None else None
        if bounds is not None:
            qdot = self._redistribute(bounds, J, v, hat, qdot)
        qdot = self._motor(qdot)
        if bounds is not None:
            qdot = self._within_range(bounds, qdot)
        if self.mode == "all":
            self.last_plan = qdot
            return qdot[self.partition.leader_slice]
        return qdot

    def _plan(
        self, J: np.ndarray, v: np.ndarray, hat: np.ndarray, frozen: np.ndarray | None = None
    ) -> np.ndarray:
        """Eq. 4 over the joints of the planning mode, with the ``frozen`` ones held still."""
        ls, fs = self.partition.leader_slice, self.partition.follower_slice
        if self.mode == "aware":
            J, hat = J[:, ls] + J[:, fs] @ self.synergy, hat[ls]
        if frozen is None:
            qdot = self.inverse.solve(J, v, hat)
        else:
            qdot = self.inverse.solve_holding(J, v, hat, frozen, np.zeros(frozen.size))
        return qdot[ls] if self.mode == "paper" else qdot

    def _redistribute(
        self,
        bounds: tuple[np.ndarray, np.ndarray],
        J: np.ndarray,
        v: np.ndarray,
        hat: np.ndarray,
        qdot: np.ndarray,
    ) -> np.ndarray:
        """A joint that would leave its range is held still and the plan made again without it.

        As a person at the end of a joint's range moves the others: the joints it plans
        with come first in the inverse's weights, so a held joint gets an infinite weight
        (:func:`pinfollow.law.limits.redistribute`, holding at zero).
        """
        lo, hi = bounds  # from _range_bounds
        out, _ = redistribute(
            qdot, lo, hi, lambda held, _values: self._plan(J, v, hat, held), at_bound=False
        )
        return out

    def _range_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint speeds that keep each commanded joint inside its range over the next step."""
        assert self._range is not None  # only called with the range of motion on
        q_index, lower, upper = self._range
        pos = q[q_index]
        if self.dt is None:  # no step length: only stop at the limit
            return np.where(pos <= lower, 0.0, -np.inf), np.where(pos >= upper, 0.0, np.inf)
        return (lower - pos) / self.dt, (upper - pos) / self.dt

    def _within_range(self, bounds: tuple[np.ndarray, np.ndarray], qdot: np.ndarray) -> np.ndarray:
        """Cut each speed so that no joint passes its position limit over the next step."""
        lo, hi = bounds  # from _range_bounds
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
    (:class:`~pinfollow.leaders.SimulatedHuman` in mode ``"all"``); the loop asks the
    leader first. Not a config type: a simulated participant puts it in place of a
    centralized follower.
    """

    #: It carries out the participant's plan, made with the target (a device's follower
    #: could not: :mod:`pinfollow.bridge` refuses such a follower).
    knows_target = True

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
