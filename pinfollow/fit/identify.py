"""Step 1: identify the simulated participant's parameters from a person's recordings.

The loss is the exact negative log-likelihood of the recorded joint velocities under the
participant model (:mod:`pinfollow.fit.objective`): the recording observes the state
(``q`` at every row), so the model's only randomness, its motor noise, is the difference
between the recorded velocity and the participant's command predicted from what it had
seen (:mod:`pinfollow.fit.policy`). That makes the loss smooth in every parameter but the
delay, deterministic (no simulation noise: no common random numbers needed) and cheap
(one array pass per recording), and it identifies the noise level with the rest, from the
residuals' spread.

The delay ``τ`` enters in two ways: which row the participant sees (``⌈τ/dt⌉`` rows
back, a step function) and where on its planned path it compares the hand
(continuous). So the search is a profile over the lag: for each lag a bounded
quasi-Newton search (L-BFGS-B) over the other parameters and the delay within the lag's
interval ``((lag−1)·dt, lag·dt]``. From a far start that profile has local optima (a
longer delay and a shorter movement time make a similar bell), so the search starts
from *stage 0*: in HC the participant's plan meets its task exactly (``J q̇ = v``), and a
least-squares fit of the intended velocity ``v(τ, D, γ)`` to the recorded hand velocity
``J y``, lag by lag, finds the timing whatever W and K are. The full search starts at the
best lag of stage 0 and walks the profile outwards, lag by lag, until it is well above
its best on both sides; then restarts from seeded random starts at the best lag. Every
search is a task on the executor.

Uncertainty: the profile over the lag (a 95 % interval of the delay where the
log-likelihood is within 1.92 of its best), the spread of the restarts, and standard
errors from the Hessian of the loss at the optimum (the observed information, in log
units: 0.1 is ±10 %); its eigenvectors with the largest standard errors are the
directions the recordings cannot tell apart.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from ..agents.human import Participant
from ..errors import ConfigError, PinfollowError
from ..leaders.simulated_human import SimulatedHuman
from ..sim.scenario import Scenario
from .objective import negative_log_likelihood
from .policy import PolicyData, PolicyParams, lag_of
from .recording import Recording
from .space import Parameter, Space, make_parameter

#: Prefix of the participant's keys.
PARTICIPANT = "leader.participant."
#: Scalar participant keys the fit can identify.
SCALAR_KEYS = ("gain", "delay", "movement_time", "noise", "signal_noise", "max_speed")
#: Scalar keys identified by default (max_speed only if named in fit.bounds: see the docs).
DEFAULT_SCALARS = ("gain", "delay", "movement_time", "noise", "signal_noise")
#: Log-likelihood drop of a 95 % profile interval (χ²₁(0.95)/2).
PROFILE_95 = 1.92
#: The profile over the lag is extended while it is within this of the best.
PROFILE_EXTEND = 2 * PROFILE_95 + 1
#: L-BFGS-B iterations of a full search.
FULL_ITER = 150


@dataclass(frozen=True)
class Base:
    """The config's participant: where the search starts and what it does not change.

    Attributes:
        participant: The config's ``leader.participant`` (defaults without one).
        params: Its values as the prediction uses them (W and K over the active joints).
        active: Names of the active joints (leader first).
        n_leader: Number of leader joints.
    """

    participant: Participant
    params: PolicyParams
    active: list[str]
    n_leader: int


def base_participant(config: dict[str, Any], base_dir: str) -> Base:
    """The config's participant, read through the scenario builder.

    The builder merges the participant's own W and K over the config's, so this does not.

    Raises:
        ConfigError: The config does not build with a simulated participant.
    """
    from ..config import apply_overrides, build_scenario

    lead = dict(config.get("leader") or {})
    values = lead.get("participant") if lead.get("type") == "simulated-human" else None
    cfg = apply_overrides(
        config,
        {
            "leader.type": "simulated-human",
            "leader.assumes": "paper",
            "leader.participant": dict(values or {}),
            "leader.recording": None,
            "follower.type": "intent-filter",
        },
    )
    try:
        scenario = build_scenario(cfg, base_dir=base_dir)
    except PinfollowError as exc:
        raise ConfigError(
            f"the config does not build with a simulated participant: {exc}"
        ) from None
    human = simulated_human(scenario)
    part = scenario.partition
    p = human.participant
    params = PolicyParams(
        weights=np.array(human.inverse.weights, dtype=float),
        gains=np.array(human.posture.gains[part.active_idx], dtype=float),
        gain=float(human.gain),
        delay=p.delay,
        movement_time=p.movement_time,
        noise=p.noise,
        signal_noise=p.signal_noise,
        max_speed=p.max_speed,
    )
    return Base(p, params, [*part.leader_names, *part.follower_names], part.n_leader)


def identification_space(base: Base, bounds: Mapping[str, tuple[float, float]]) -> Space:
    """The participant parameters step 1 searches, with their bounds.

    By default: the participant's W on every active joint but the first (W is defined up
    to scale: the first joint is its unit), its K on every joint where it is not zero, γ,
    τ, D (minimum-jerk reaching only), σ₀ and σ₁. ``leader.participant.*`` keys in
    ``fit.bounds`` change the bounds, or add a parameter (e.g. ``max_speed``).

    Raises:
        ConfigError: A ``fit.bounds`` key that is not a participant parameter.
    """
    p = base.params
    values: dict[str, float] = {}
    for i, name in enumerate(base.active[1:], start=1):
        values[f"{PARTICIPANT}weights.{name}"] = float(p.weights[i])
    for i, name in enumerate(base.active):
        if p.gains[i] > 0:
            values[f"{PARTICIPANT}posture_gains.{name}"] = float(p.gains[i])
    scalars = {k: float(getattr(p, k)) for k in SCALAR_KEYS}
    for k in DEFAULT_SCALARS:
        if k == "movement_time" and base.participant.reaching != "minimum-jerk":
            continue
        values[PARTICIPANT + k] = scalars[k]
    known = {
        **{f"{PARTICIPANT}weights.{n}": float(p.weights[i]) for i, n in enumerate(base.active)},
        **{f"{PARTICIPANT}posture_gains.{n}": float(p.gains[i]) for i, n in enumerate(base.active)},
        **{PARTICIPANT + k: v for k, v in scalars.items()},
    }
    for key in bounds:
        if not key.startswith(PARTICIPANT):
            continue
        if key not in known:
            from ..errors import suggest

            raise ConfigError(
                f"not a participant parameter the fit can identify.{suggest(key, known)} "
                f"Parameters: {', '.join(known)}",
                key=f"fit.bounds.{key}",
            )
        if key == f"{PARTICIPANT}weights.{base.active[0]}":
            raise ConfigError(
                "the first active joint's weight is the unit of W (W is defined up to scale); "
                "it is not identified",
                key=f"fit.bounds.{key}",
            )
        values.setdefault(key, known[key])
    params = [make_parameter(k, v, bounds.get(k)) for k, v in values.items()]
    return Space(tuple(params))


def policy_params(
    base: PolicyParams, active: Sequence[str], values: Mapping[str, float]
) -> PolicyParams:
    """The base parameters with identified values by dotted key put in."""
    weights, gains = base.weights.copy(), base.gains.copy()
    scalars: dict[str, float] = {}
    for key, v in values.items():
        tail = key[len(PARTICIPANT) :]
        if tail.startswith("weights."):
            weights[list(active).index(tail[8:])] = v
        elif tail.startswith("posture_gains."):
            gains[list(active).index(tail[14:])] = v
        else:
            scalars[tail] = v
    return replace(base, weights=weights, gains=gains, **scalars)


def participant_mapping(base: Base, values: Mapping[str, float], seed: int) -> dict[str, Any]:
    """The identified participant as a complete ``leader.participant`` mapping.

    W and K are written for every active joint, so that the participant no longer
    depends on the config's ``weights`` and ``posture.gains`` (which step 2 may tune for
    the follower).
    """
    p = policy_params(base.params, base.active, values)
    out = base.participant.to_mapping()
    out.update(
        weights={n: float(w) for n, w in zip(base.active, p.weights, strict=True)},
        posture_gains={n: float(k) for n, k in zip(base.active, p.gains, strict=True)},
        gain=float(p.gain),
        delay=float(p.delay),
        movement_time=float(p.movement_time),
        noise=float(p.noise),
        signal_noise=float(p.signal_noise),
        max_speed=float(p.max_speed),
        seed=int(seed),
    )
    return out


def simulated_human(scenario: Scenario) -> SimulatedHuman:
    """The scenario's leader, which the fit needs to be a simulated participant.

    Raises:
        ConfigError: The config's leader is of another type.
    """
    human = scenario.leader
    if not isinstance(human, SimulatedHuman):
        raise ConfigError(
            f"the fit needs leader.type: simulated-human, got {type(human).__name__}",
            key="leader.type",
        )
    return human


def policy_data(rec: Recording, base_dir: str) -> PolicyData:
    """Everything the prediction needs from one recording (kinematics at every row)."""
    from ..config import build_scenario
    from ..law.kinematics import TaskKinematics

    scenario = build_scenario(rec.config, base_dir=base_dir)
    human = simulated_human(scenario)
    model, part = scenario.robot.model, scenario.partition
    kin = TaskKinematics(model, part, scenario.task)
    K = rec.q.shape[0]
    m, n = scenario.task.dim, part.n_active
    x, J = np.empty((K, m)), np.empty((K, m, n))
    offset = np.empty((K, n))
    ref = human.posture.reference
    for k in range(K):
        x[k], J[k] = kin.evaluate(rec.q[k])
        offset[k] = pin.difference(model, ref, rec.q[k])[part.active_idx]
    commanded = part.active_idx if human.mode == "all" else part.leader_idx
    q_index = np.array([model.joints[_joint_of(model, v)].idx_q for v in commanded])
    qc = rec.q[:, q_index]
    y = np.diff(qc, axis=0) / rec.dt
    lower = upper = None
    if human.participant.joint_limits:
        lo = model.lowerPositionLimit[q_index]
        hi = model.upperPositionLimit[q_index]
        lower, upper = (lo - qc) / rec.dt, (hi - qc) / rec.dt
    if human.mode == "aware":
        ll = part.n_leader
        J = J[:, :, :ll] + J[:, :, ll:] @ np.asarray(human.synergy, dtype=float)
        offset = offset[:, :ll]
    JJ = (J[:, :, None, :] * J[:, None, :, :]).reshape(K, m * m, J.shape[2])
    JO = J * offset[:, None, :]
    return PolicyData(
        condition=rec.condition,
        mode=human.mode,
        reaching=human.participant.reaching,
        t=rec.t,
        x=x,
        x_d=rec.x_d,
        J=J,
        offset=offset,
        JJ=JJ,
        JO=JO,
        n_leader=part.n_leader,
        y=y,
        lower=lower,
        upper=upper,
        damping=human.inverse.damping,
    )


def _joint_of(model: pin.Model, v_index: int) -> int:
    for jid in range(1, model.njoints):
        if model.joints[jid].idx_v == v_index:
            return jid
    raise PinfollowError(f"no joint at velocity index {v_index}")


# --- the searches (executor tasks) -------------------------------------------------------


@dataclass(frozen=True)
class SearchTask:
    """One bounded search at one lag (picklable; runs anywhere).

    Attributes:
        data: The recordings' prediction data.
        base: The parameters not searched.
        active: Active joint names (for keys by joint).
        space: The searched parameters (the delay among them, bounds of this lag).
        start: Start in search coordinates.
        maxiter: Iterations of L-BFGS-B.
        label: What the task is (for the record).
        staged: Hold the noise parameters first (see :func:`run_search`).
    """

    data: tuple[PolicyData, ...]
    base: PolicyParams
    active: tuple[str, ...]
    space: Space
    start: np.ndarray
    maxiter: int
    label: str = ""
    staged: bool = False


@dataclass(frozen=True)
class SearchResult:
    """What a search found: its end point, loss and effort."""

    label: str
    lag: int
    u: np.ndarray
    values: dict[str, float]
    nll: float
    nfev: int
    converged: bool


def total_nll(task: SearchTask, u: np.ndarray) -> float:
    """The loss at ``u``: the summed negative log-likelihood of all recordings."""
    params = policy_params(task.base, task.active, task.space.values(u))
    return sum(negative_log_likelihood(d, params) for d in task.data)


class CachedLoss:
    """:func:`total_nll` keeping the last intended velocity and the last mean command.

    A finite-difference gradient moves one parameter at a time: moving W or K leaves the
    intended velocity (γ, τ, D) as it was, moving the noise leaves the mean command as it
    was, and neither is computed again. Same values as :func:`total_nll`.
    """

    def __init__(self, task: SearchTask):
        self.task = task
        self._v_key: tuple | None = None
        self._v: list[np.ndarray] = []
        self._mu_key: tuple | None = None
        self._mu: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def __call__(self, u: np.ndarray) -> float:
        """The loss at ``u``."""
        from .policy import intended_velocity, log_likelihood, noise_sd, predict

        task = self.task
        p = policy_params(task.base, task.active, task.space.values(u))
        v_key = (p.gain, p.delay, p.movement_time)
        if v_key != self._v_key:
            self._v = [intended_velocity(d, p) for d in task.data]
            self._v_key, self._mu_key = v_key, None
        mu_key = (v_key, p.weights.tobytes(), p.gains.tobytes(), p.max_speed)
        if mu_key != self._mu_key:
            self._mu = []
            for d, v in zip(task.data, self._v, strict=True):
                mu, _, lo, hi = predict(d, p, v)
                self._mu.append((mu, lo, hi))
            self._mu_key = mu_key
        return float(
            -sum(
                np.sum(log_likelihood(d.y, mu, noise_sd(p, mu), lo, hi))
                for d, (mu, lo, hi) in zip(task.data, self._mu, strict=True)
            )
        )


def run_search(task: SearchTask) -> SearchResult:
    """Minimise the loss from ``task.start`` with L-BFGS-B within the bounds.

    A staged task first holds the noise parameters at their start (the loss is then a
    weighted least squares of the participant's command, which a poor start cannot
    escape by calling everything noise), then searches all parameters from there.
    """
    from scipy.optimize import minimize

    n_samples = sum(d.y.size for d in task.data)
    loss = CachedLoss(task)
    bounds = np.array(task.space.bounds)
    u = np.clip(task.start, bounds[:, 0], bounds[:, 1])
    noise = [i for i, k in enumerate(task.space.keys) if k.endswith(("noise", "signal_noise"))]
    free_sets = [np.arange(u.size)]
    if task.staged and noise and len(noise) < u.size:
        free_sets.insert(0, np.array([i for i in range(u.size) if i not in noise]))
    nfev, fun, success = 0, math.inf, False
    for free in free_sets:
        held = u.copy()

        def f(sub: np.ndarray, free: np.ndarray = free, held: np.ndarray = held) -> float:
            full = held.copy()
            full[free] = sub
            value = loss(full) / n_samples
            return value if math.isfinite(value) else 1e6

        res = minimize(
            f,
            u[free],
            method="L-BFGS-B",
            bounds=[tuple(b) for b in bounds[free]],
            options={"maxiter": task.maxiter, "ftol": 1e-9, "gtol": 1e-5},
        )
        u = held.copy()
        u[free] = res.x
        nfev += int(res.nfev)
        fun, success = float(res.fun), bool(res.success)
    values = task.space.values(u)
    delay = values.get(PARTICIPANT + "delay", task.base.delay)
    return SearchResult(
        task.label,
        lag_of(delay, float(task.data[0].t[1] - task.data[0].t[0])),
        u,
        values,
        fun * n_samples,
        nfev,
        success,
    )


def lag_space(space: Space, lag: int, dt: float) -> Space:
    """The space with the delay's bounds narrowed to the interval of ``lag``."""
    key = PARTICIPANT + "delay"
    if key not in space.keys:
        return space
    p = space.params[space.index(key)]
    low = 0.0 if lag == 0 else (lag - 1) * dt + 1e-6
    high = 0.0 if lag == 0 else lag * dt
    low, high = max(low, p.low), min(high, p.high)
    if lag == 0:
        high = low + 1e-12
    start = min(max(p.start, low), high)
    params = list(space.params)
    params[space.index(key)] = Parameter(key, low, high, start, False)
    return Space(tuple(params))


@dataclass(frozen=True)
class TimingTask:
    """Stage 0 at one lag: the participant's timing from the task-space velocity (picklable).

    In HC the participant's plan meets its task exactly (``J q̇ = v``, eq. 4), so the
    recorded hand velocity ``J y`` is the intended velocity ``v(τ, D, γ)`` plus the
    motor noise through ``J``, whatever W and K are. A least-squares fit of ``v`` to it
    finds τ, D and γ without the other parameters.

    Attributes:
        data: Recordings of participants commanding every joint (HC).
        base: The other parameters (unused by ``v``).
        space: The timing parameters searched (delay bounds of this lag).
        lag: The lag.
    """

    data: tuple[PolicyData, ...]
    base: PolicyParams
    space: Space
    lag: int


def run_timing(task: TimingTask) -> tuple[int, dict[str, float], float]:
    """Minimise ``Σ‖J y − v‖²`` over the timing parameters: (lag, values, the sum)."""
    from scipy.optimize import minimize

    from .policy import intended_velocity

    hand = [np.einsum("kij,kj->ki", d.J[: d.rows], d.y) for d in task.data]

    def f(u: np.ndarray) -> float:
        p = policy_params(task.base, (), task.space.values(u))
        return float(
            sum(
                np.sum((h - intended_velocity(d, p)[: d.rows]) ** 2)
                for d, h in zip(task.data, hand, strict=True)
            )
        )

    res = minimize(f, task.space.start, method="L-BFGS-B", bounds=task.space.bounds)
    return task.lag, task.space.values(res.x), float(res.fun)


# --- the whole of step 1 ----------------------------------------------------------------


@dataclass
class Identification:
    """The result of step 1.

    Attributes:
        space: The searched parameters.
        values: Identified value of each searched key.
        nll: The loss at the optimum (summed negative log-likelihood).
        samples: Number of recorded velocities in the loss.
        profile: ``{lag, delay, nll}`` of every lag searched.
        timing_profile: Stage 0: ``{lag, sse, <timing keys>}`` of every lag.
        restarts: The restarts' end points (values and loss).
        std: Standard error of each key (Hessian; log-scale keys: relative, in log units).
        correlation: Correlation matrix of the searched keys (excluding the delay).
        directions: Eigen-directions of the information: ``{"std", "components"}``,
            least determined first.
        delay_interval: 95 % profile interval of the delay [s].
        searches: Number of searches and loss evaluations.
        residual_rms: RMS of the one-step residuals by recording and joint [rad/s].
    """

    space: Space
    values: dict[str, float]
    nll: float
    samples: int
    profile: list[dict[str, float]] = field(default_factory=list)
    timing_profile: list[dict[str, float]] = field(default_factory=list)
    restarts: list[dict[str, Any]] = field(default_factory=list)
    std: dict[str, float] = field(default_factory=dict)
    correlation: dict[str, dict[str, float]] = field(default_factory=dict)
    directions: list[dict[str, Any]] = field(default_factory=list)
    delay_interval: tuple[float, float] = (math.nan, math.nan)
    searches: dict[str, int] = field(default_factory=dict)
    residual_rms: dict[str, dict[str, float]] = field(default_factory=dict)


def identify(
    data: Sequence[PolicyData],
    base: Base,
    space: Space,
    executor: cf.Executor,
    *,
    seed: int = 0,
    restarts: int = 3,
    say: Callable[[str], None] = lambda s: None,
    bar: Callable[[int, str], Any] | None = None,
) -> Identification:
    """Step 1 (see the module docstring).

    Args:
        data: Prediction data of every recording.
        base: The config's participant.
        space: The searched parameters.
        executor: Where the searches run.
        seed: Seed of the restarts' random starts.
        restarts: Random restarts at the best lag.
        say: Progress messages.
        bar: Makes a progress bar ``bar(total, label)`` with ``update()``.
    """
    dt = float(data[0].t[1] - data[0].t[0])
    data = tuple(data)
    active = tuple(base.active)
    key = PARTICIPANT + "delay"
    if key in space.keys:
        p = space.params[space.index(key)]
        lags = list(range(math.ceil(p.low / dt - 1e-9), math.floor(p.high / dt + 1e-9) + 1))
        lags = [lag for lag in lags if lag_space_ok(p, lag, dt)]
    else:
        lags = [0]
    n_searches = 0

    def task(
        lag: int, start: np.ndarray, maxiter: int, label: str, staged: bool = False
    ) -> SearchTask:
        sp = lag_space(space, lag, dt) if key in space.keys else space
        return SearchTask(data, base.params, active, sp, start, maxiter, label, staged)

    def run(tasks: list[SearchTask], label: str) -> list[SearchResult]:
        nonlocal n_searches
        n_searches += len(tasks)
        progress = bar(len(tasks), label) if bar else None
        futures = [executor.submit(run_search, t) for t in tasks]
        out = []
        for fut in futures:
            out.append(fut.result())
            if progress:
                progress.update()
        return out

    timing_keys = [PARTICIPANT + k for k in ("delay", "movement_time", "gain")]
    timing_keys = [k for k in timing_keys if k in space.keys]
    if data[0].reaching == "proportional":
        timing_keys = [k for k in timing_keys if not k.endswith("movement_time")]
    whole = tuple(d for d in data if d.mode == "all")
    start = space.start.copy()
    timing_profile: list[dict[str, float]] = []
    first_lag = lag_of(base.params.delay, dt) if lag_of(base.params.delay, dt) in lags else lags[0]
    if whole and timing_keys:
        sub = Space(tuple(p for p in space.params if p.key in timing_keys))
        say(
            f"identify: timing (delay, movement time, task gain) from the hand velocity of "
            f"{len(whole)} HC recording(s), over {len(lags)} delays"
        )
        tasks = [TimingTask(whole, base.params, lag_space(sub, lag, dt), lag) for lag in lags]
        progress = bar(len(tasks), "timing searches") if bar else None
        timing = []
        for fut in [executor.submit(run_timing, t) for t in tasks]:
            timing.append(fut.result())
            if progress:
                progress.update()
        first_lag, values, _ = min(timing, key=lambda r: r[2])
        timing_profile = [{"lag": lag, "sse": sse, **v} for lag, v, sse in timing]
        for k, v in values.items():
            start[space.index(k)] = space.params[space.index(k)].to_u(v)
    say(f"identify: {len(space.keys)} parameters, from the delay {first_lag * dt:.3g} s outwards")
    first = task(first_lag, start, FULL_ITER, "profile", staged=True)
    rng = np.random.default_rng(seed)
    lows, highs = np.array(first.space.bounds).T
    # restarts from seeded random points of the box, halfway to the start (a start on a far
    # corner of a 10-dimensional box only costs iterations), beside the first search
    starts = [
        0.5 * (lows + (highs - lows) * rng.random(lows.size) + start) for _ in range(restarts)
    ]
    batch = [first] + [task(first_lag, s0, FULL_ITER, "restart", staged=True) for s0 in starts]
    rs: list[SearchResult] = []
    fine: dict[int, SearchResult] = {}
    while batch:
        for r in run(batch, "searches" if not fine else "profile searches"):
            if r.label == "restart":
                rs.append(r)
            if r.lag not in fine or r.nll < fine[r.lag].nll:
                fine[r.lag] = r
        top = min(fine.values(), key=lambda r: r.nll)
        # walk the profile outwards until it is well above the best on both sides
        batch = []
        for edge, step in ((min(fine), -1), (max(fine), 1)):
            nxt = edge + step
            if nxt in lags and nxt not in fine and fine[edge].nll - top.nll < PROFILE_EXTEND:
                batch.append(task(nxt, fine[edge].u, FULL_ITER, "profile"))
    top = min(fine.values(), key=lambda r: r.nll)
    profile = sorted(
        (
            {"lag": r.lag, "delay": r.values.get(key, base.params.delay), "nll": r.nll}
            for r in fine.values()
        ),
        key=lambda d: d["lag"],
    )
    samples = sum(d.y.size for d in data)
    ident = Identification(space, dict(top.values), top.nll, samples, profile)
    ident.restarts = [{"values": r.values, "nll": r.nll, "lag": r.lag} for r in rs]
    ident.searches = {
        "searches": n_searches,
        "evaluations": sum(r.nfev for r in [*fine.values(), *rs]),
    }
    ident.timing_profile = timing_profile
    in_95 = [d["lag"] for d in profile if d["nll"] - top.nll <= PROFILE_95]
    if key in space.keys and in_95:
        ident.delay_interval = (max(0.0, (min(in_95) - 1) * dt), max(in_95) * dt)
    lag_sp = lag_space(space, top.lag, dt) if key in space.keys else space
    _uncertainty(ident, SearchTask(data, base.params, active, lag_sp, top.u, 0), key)
    params = policy_params(base.params, active, ident.values)
    ident.residual_rms = residual_rms(data, params, active, base.n_leader)
    return ident


def lag_space_ok(p: Parameter, lag: int, dt: float) -> bool:
    """Whether the delay interval of ``lag`` meets the delay's bounds in more than a point."""
    if lag == 0:
        return p.low <= 0.0
    low, high = max((lag - 1) * dt + 1e-6, p.low), min(lag * dt, p.high)
    return high - low > 1e-6


def hessian(f: Callable[[np.ndarray], float], u: np.ndarray, h: float = 1e-3) -> np.ndarray:
    """Central-difference Hessian of ``f`` at ``u`` (step ``h`` in search coordinates)."""
    n = u.size
    H = np.zeros((n, n))
    f0 = f(u)
    E = np.eye(n) * h
    fp = [f(u + E[i]) for i in range(n)]
    fm = [f(u - E[i]) for i in range(n)]
    for i in range(n):
        H[i, i] = (fp[i] - 2 * f0 + fm[i]) / h**2
        for j in range(i + 1, n):
            fpp = f(u + E[i] + E[j])
            fmm = f(u - E[i] - E[j])
            H[i, j] = H[j, i] = (fpp - fp[i] - fp[j] + 2 * f0 - fm[i] - fm[j] + fmm) / (2 * h**2)
    return H


def _uncertainty(ident: Identification, task: SearchTask, delay_key: str) -> None:
    """Standard errors, correlations and least-determined directions from the Hessian."""
    keys = [k for k in task.space.keys if k != delay_key]
    if not keys:
        return
    idx = [task.space.index(k) for k in keys]
    u0 = task.start.copy()

    def f(sub: np.ndarray) -> float:
        u = u0.copy()
        u[idx] = sub
        return total_nll(task, u)

    H = hessian(f, u0[idx])
    H = 0.5 * (H + H.T)
    evals, evecs = np.linalg.eigh(H)
    floor = max(float(np.max(np.abs(evals))), 1.0) * 1e-12
    inv_evals = np.where(evals > floor, 1.0 / np.maximum(evals, floor), np.inf)
    with np.errstate(invalid="ignore"):
        cov = (evecs * np.where(np.isfinite(inv_evals), inv_evals, 1e12)) @ evecs.T
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    ident.std = {k: float(s) for k, s in zip(keys, std, strict=True)}
    corr = cov / np.outer(std, std)
    ident.correlation = {
        a: {b: float(corr[i, j]) for j, b in enumerate(keys)} for i, a in enumerate(keys)
    }
    order = np.argsort(evals)
    directions = []
    for i in order:
        v = evecs[:, i]
        v = v * np.sign(v[np.argmax(np.abs(v))])
        comps = {keys[j]: float(v[j]) for j in np.argsort(-np.abs(v)) if abs(v[j]) >= 0.2}
        s = float(1.0 / math.sqrt(evals[i])) if evals[i] > floor else math.inf
        directions.append({"std": s, "components": comps})
    ident.directions = directions


def residual_rms(
    data: Sequence[PolicyData], params: PolicyParams, active: Sequence[str], n_leader: int
) -> dict[str, dict[str, float]]:
    """RMS of recorded minus predicted velocity, by recording (condition) and joint [rad/s]."""
    from .policy import predict

    out: dict[str, dict[str, float]] = {}
    for i, d in enumerate(data):
        mu, _, lo, hi = predict(d, params)
        y = d.y
        inside = (y < hi - 1e-7) & (y > lo + 1e-7)
        names = list(active) if d.mode == "all" else list(active[:n_leader])
        label = f"{i}:{d.condition}"
        out[label] = {
            n: float(np.sqrt(np.mean((y[inside[:, j], j] - mu[inside[:, j], j]) ** 2)))
            for j, n in enumerate(names)
        }
    return out
