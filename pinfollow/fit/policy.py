"""The simulated participant's command at every recorded row at once (one-step prediction).

:class:`pinfollow.leaders.SimulatedHuman` computes its command from what it has seen so
far: the hand position and the target ``τ`` seconds ago, the joint angles now. In a
recording all of these are known at every row, so the participant's command at row
``k`` — before its motor noise — is a deterministic function of the recording and of the
participant's parameters. :func:`predict` evaluates it for all rows in a few array
operations (the participant steps one row at a time, ~50 µs a row): the same steps as
``SimulatedHuman.command``, in the same order:

1. delayed observations ``x̃ = x(t − τ)``, ``x̃_d = x_d(t − τ)`` (the latest row at or
   before ``t − τ``);
2. the intended task velocity: minimum-jerk ``v = ẋ_r(t) − γ (x̃ − x_r(t − τ))`` with a
   path planned from ``x̃`` whenever a new target is seen, or proportional
   ``v = −γ (x̃ − x̃_d)`` (eq. 2);
3. eq. 4 with the participant's W and K over the joints of its planning mode (HC: all;
   PC and its ablations: all, keeping its own rows; FE/SS: its own, with the Jacobian
   ``J_L + J_F S`` it sees), damped as :class:`~pinfollow.law.inverse.WeightedInverse` is;
4. at the range of motion: a joint that would pass its limit is held and eq. 4 solved
   again without it (rows where this happens go through ``WeightedInverse`` itself);
5. the speed bound (the vector scaled to ``max_speed``);
6. the motor noise's standard deviation ``σ₀ + σ₁|q̇|``, and the bounds the command is
   finally clipped to.

``tests/fit/test_fit.py`` checks :func:`predict` against ``SimulatedHuman.command`` (noise
off) row by row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..law.inverse import Damping, WeightedInverse

LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class PolicyData:
    """What one recording gives the prediction (parameter-free, picklable).

    Attributes:
        condition: The recording's condition (``HC``, ``PC``, ...).
        mode: The participant's planning mode: ``all``, ``paper`` or ``aware``.
        reaching: ``minimum-jerk`` or ``proportional``.
        t: Row times ``k·dt`` (K,) [s].
        x: Task position at the recorded q (K × m) [m].
        x_d: Target (K × m) [m].
        J: The Jacobian the participant plans with (K × m × p): the task Jacobian over
            the active joints (p = n), or ``J_L + J_F S`` for an aware participant (p = l).
        offset: ``q ⊖ q̂`` over the planned joints (K × p) [rad].
        JJ: ``J_ij J_lj`` (K × m·m × p): ``JW⁻¹Jᵀ`` is ``JJ @ (1/w)``.
        JO: ``J_ij offset_j`` (K × m × p): ``−J q̂̇`` is ``JO @ K``.
        n_leader: Number of leader joints l.
        y: Recorded commanded velocities of rows 0 … K−2 (K−1 × c) [rad/s] (c = n in
            HC, l otherwise).
        lower: Lowest speed keeping each commanded joint in its range over the next step
            (K × c) [rad/s], or ``None`` without a range of motion.
        upper: Highest such speed (K × c), or ``None``.
        damping: Damping of the participant's inverse.
    """

    condition: str
    mode: str
    reaching: str
    t: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    J: np.ndarray
    offset: np.ndarray
    JJ: np.ndarray
    JO: np.ndarray
    n_leader: int
    y: np.ndarray
    lower: np.ndarray | None
    upper: np.ndarray | None
    damping: Damping

    @property
    def rows(self) -> int:
        """Number of predicted rows (K − 1: the last row has no next step)."""
        return int(self.y.shape[0])


@dataclass(frozen=True)
class PolicyParams:
    """The participant's parameters as the prediction uses them.

    Attributes:
        weights: W over the active joints (n,).
        gains: K over the active joints (n,) [1/s].
        gain: γ [1/s].
        delay: τ [s].
        movement_time: D [s].
        noise: σ₀ [rad/s].
        signal_noise: σ₁ (per unit speed).
        max_speed: Speed bound [rad/s].
    """

    weights: np.ndarray
    gains: np.ndarray
    gain: float
    delay: float
    movement_time: float
    noise: float
    signal_noise: float
    max_speed: float


def delayed_rows(t: np.ndarray, delay: float) -> np.ndarray:
    """Index of the latest row at or before ``t_k − τ`` for every k (as ``_DelayLine.at``)."""
    i = np.searchsorted(t, (t - delay) + 1e-9, side="right") - 1
    return np.maximum(i, 0)


def lag_of(delay: float, dt: float) -> int:
    """How many rows back the participant sees with delay ``τ``: ``⌈(τ − 1e-9)/dt⌉``."""
    return max(0, int(np.ceil((delay - 1e-9) / dt - 1e-12)))


def _minimum_jerk(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) ** 2


def intended_velocity(data: PolicyData, p: PolicyParams) -> np.ndarray:
    """The task velocity the participant intends at each row (K × m) [m/s], step 2."""
    seen = delayed_rows(data.t, p.delay)
    x_seen, xd_seen = data.x[seen], data.x_d[seen]
    if data.reaching == "proportional":
        return -p.gain * (x_seen - xd_seen)
    new = np.r_[True, np.any(xd_seen[1:] != xd_seen[:-1], axis=1)]
    starts = np.flatnonzero(new)
    segment = np.cumsum(new) - 1
    t0 = data.t[starts][segment]
    start = x_seen[starts][segment]
    span = xd_seen[starts][segment] - start
    D = p.movement_time
    _, dp = _minimum_jerk((data.t - t0) / D)
    pos_then, _ = _minimum_jerk(((data.t - p.delay) - t0) / D)
    vel = span * (dp / D)[:, None]
    return vel - p.gain * (x_seen - (start + span * pos_then[:, None]))


def solve_rows(data: PolicyData, v: np.ndarray, w: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """Eq. 4, ``J# v + N q̂̇``, at every row (K × c), for positive finite weights.

    Damped near singularities as :class:`~pinfollow.law.inverse.WeightedInverse` is.

    ``JW⁻¹Jᵀ`` and ``J q̂̇`` are linear in ``1/w`` and ``K``: products of the Jacobian
    precomputed in :class:`PolicyData` make each a single matrix-vector product.
    """
    K = v.shape[0]
    m = data.J.shape[1]
    inv_w = 1.0 / w
    A = (data.JJ[:K] @ inv_w).reshape(K, m, m)
    hat = -gains * data.offset[:K]
    r = v + data.JO[:K] @ gains
    if m == 1:
        sigma = A[:, 0, 0]
    elif m == 2:
        a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 1, 1]
        sigma = 0.5 * (a + c) - np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b * b, 0.0))
    else:
        sigma = _smallest_eigenvalues(A, data.damping.threshold)
    if data.damping.threshold > 0:
        ratio = np.maximum(sigma, 0.0) / data.damping.threshold
        lam2 = np.where(
            sigma < data.damping.threshold, data.damping.max_damping * (1 - ratio * ratio), 0.0
        )
        if np.any(lam2 > 0):
            A = A + lam2[:, None, None] * np.eye(m)
    else:
        lam2 = np.zeros_like(sigma)
    singular = (lam2 <= 0) & (sigma <= 0)
    if m == 2 and not singular.any():
        a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 1, 1]
        det = a * c - b * b
        y = np.stack([(c * r[:, 0] - b * r[:, 1]) / det, (a * r[:, 1] - b * r[:, 0]) / det], axis=1)
    elif not singular.any():
        y = np.linalg.solve(A, r[:, :, None])[:, :, 0]
    else:  # exactly singular, undamped: the pseudo-inverse, as WeightedInverse
        y = np.empty_like(r)
        ok = ~singular
        y[ok] = np.linalg.solve(A[ok], r[ok][:, :, None])[:, :, 0]
        y[singular] = np.einsum("kij,kj->ki", np.linalg.pinv(A[singular]), r[singular])
    Jp = data.J[:K]
    delta = np.einsum("kij,ki->kj", Jp, y) * inv_w
    return hat + delta


def _smallest_eigenvalues(A: np.ndarray, threshold: float) -> np.ndarray:
    """Smallest eigenvalue of each SPD matrix of ``A`` where it may be below ``threshold``.

    ``λ_min ≥ det A / (tr A)^(m−1)`` for a positive semi-definite A: rows where that bound
    clears the threshold are not damped and keep the bound (it is not their eigenvalue);
    the eigenvalues of the others are computed.
    """
    m = A.shape[1]
    trace = np.trace(A, axis1=1, axis2=2)
    bound = np.linalg.det(A) / np.maximum(trace, 1e-300) ** (m - 1)
    low = np.flatnonzero(~(bound >= threshold))
    sigma = np.array(bound, dtype=float)
    if low.size:
        sigma[low] = np.linalg.eigvalsh(A[low])[:, 0]
    return sigma


def predict(
    data: PolicyData, p: PolicyParams, v: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The participant's mean command, its noise and clip bounds at rows 0 … K−2.

    Args:
        data: The recording.
        p: The participant's parameters.
        v: :func:`intended_velocity` of ``p`` if already known (it depends on γ, τ, D only).

    Returns:
        ``mu`` (K−1 × c) [rad/s], the command before its noise; ``sd`` (K−1 × c), the
        noise's standard deviation; ``lo`` and ``hi`` (K−1 × c), the bounds the noisy
        command is clipped to (``±inf`` without a range of motion).
    """
    K = data.rows
    c = data.J.shape[2]
    w, gains = p.weights[:c], p.gains[:c]
    v = (intended_velocity(data, p) if v is None else v)[:K]
    plan = solve_rows(data, v, w, gains)
    keep = slice(0, data.n_leader) if data.mode == "paper" else slice(None)
    out = plan[:, keep]
    if data.lower is not None:
        assert data.upper is not None
        lo, hi = data.lower[:K], data.upper[:K]
        over = np.flatnonzero(np.any((out < lo) | (out > hi), axis=1))
        if over.size:
            out = out.copy()
            hat = -gains * data.offset[:K]
            cache: dict[tuple[int, ...], WeightedInverse] = {}
            for k in over:
                out[k] = _redistribute(
                    data.J[k], v[k], hat[k], w, out[k], lo[k], hi[k], keep, data.damping, cache
                )
    peak = np.max(np.abs(out), axis=1)
    scale = np.where(peak > p.max_speed, p.max_speed / np.where(peak > 0, peak, 1.0), 1.0)
    mu = out * scale[:, None]
    sd = noise_sd(p, mu)
    if data.lower is None:
        inf = np.full_like(mu, np.inf)
        return mu, sd, -inf, inf
    return mu, sd, np.maximum(lo, -p.max_speed), np.minimum(hi, p.max_speed)


def _redistribute(
    J: np.ndarray,
    v: np.ndarray,
    hat: np.ndarray,
    w: np.ndarray,
    qdot: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    keep: slice,
    damping: Damping,
    cache: dict[tuple[int, ...], WeightedInverse],
) -> np.ndarray:
    """Step 4 at one row: hold the joints that would leave their range, plan again.

    As ``SimulatedHuman._redistribute`` does.
    """
    frozen: tuple[int, ...] = ()
    for _ in range(qdot.size):
        over = [i for i in np.flatnonzero((qdot < lo) | (qdot > hi)) if i not in frozen]
        if not over:
            break
        frozen = tuple(sorted({*frozen, *(int(i) for i in over)}))
        inverse = cache.get(frozen)
        if inverse is None:
            wf = np.array(w, dtype=float)
            wf[list(frozen)] = np.inf
            inverse = cache[frozen] = WeightedInverse(wf, damping)
        qdot = inverse.solve(J, v, hat)[keep]
    return qdot


def noise_sd(p: PolicyParams, mu: np.ndarray) -> np.ndarray:
    """Standard deviation of the motor noise on a command ``mu``: ``σ₀ + σ₁|mu|`` [rad/s]."""
    return p.noise + p.signal_noise * np.abs(mu)


def log_likelihood(
    y: np.ndarray, mu: np.ndarray, sd: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Log-density of each recorded velocity given the model (K−1 × c).

    Gaussian ``N(mu, sd²)``; a value at a clip bound is censored: its log-probability is
    that of the noisy command reaching past the bound.
    """
    from scipy.special import log_ndtr

    tol = 1e-7 * np.maximum(1.0, np.abs(y))
    at_hi = y >= hi - tol
    at_lo = y <= lo + tol
    z = (y - mu) / sd
    ll = -np.log(sd) - 0.5 * z * z - 0.5 * LOG_2PI
    if at_hi.any():
        ll = np.where(at_hi, log_ndtr((mu - hi) / sd), ll)
    if at_lo.any():
        ll = np.where(at_lo, log_ndtr((lo - mu) / sd), ll)
    return ll
