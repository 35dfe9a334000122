"""The two documented objectives of the fit.

**Step 1 — the identification loss** (:func:`negative_log_likelihood`). For a recording
of rows ``k = 0 … K−1`` with recorded joint velocities ``y_k = (q_{k+1} − q_k)/dt`` of the
joints the participant commands (all in HC, its own otherwise), the participant's command
before noise ``μ_k(θ)`` (:func:`pinfollow.fit.policy.predict`, with the reaction delay
built in) and its motor noise ``s_k = σ₀ + σ₁|μ_k|``::

    L(θ) = Σ_recordings Σ_k Σ_joints  [ log s_k + ½ ((y_k − μ_k)/s_k)² + ½ log 2π ]

(values at the range-of-motion clip are censored: ``−log P(noisy command past the
bound)``). It is the exact negative log-likelihood of the recorded velocities under the
model, whose only randomness is the motor noise.

**Step 2 — the tuning objective** (:func:`tuning_score`). With ``h`` the hip utilisation
(``mean_abs_q`` of the objective's joint, the paper's metric [rad]), ``e`` the distance
error and ``r`` the time to reach, each the mean over the noise seeds on the held-out
targets, and the default follower's ``h₀, e₀, r₀`` on the same targets and seeds::

    score = h/h₀ + P · ( max(0, e/e₀ − 1 − m) + max(0, r/r₀ − 1 − m) )

with margin ``m`` and penalty ``P = 10``. A candidate is *feasible* when both brackets
are zero; the chosen follower is the feasible candidate of lowest ``h`` (the default
itself when none is lower). The default scores exactly 1. (The tuning uses half the
user's margin on its own targets, the whole margin on the test targets: see
:mod:`pinfollow.fit.tune`.)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .policy import PolicyData, PolicyParams, log_likelihood, predict

#: Penalty P per unit of relative constraint violation.
PENALTY = 10.0
#: Default margin m over the default follower's distance error and time to reach.
DEFAULT_MARGIN = 0.10
#: The constrained metrics.
CONSTRAINED = ("distance_error", "time_to_reach")


def negative_log_likelihood(data: PolicyData, params: PolicyParams) -> float:
    """Step 1's loss for one recording (see the module docstring)."""
    mu, sd, lo, hi = predict(data, params)
    return float(-np.sum(log_likelihood(data.y, mu, sd, lo, hi)))


def objective_value(metrics: Mapping[str, float], objective: Sequence[str]) -> float:
    """The objective's value: the sum of its metrics (one by default: the hip's ``mean_abs_q``)."""
    return float(sum(metrics[k] for k in objective))


def violations(
    metrics: Mapping[str, float], default: Mapping[str, float], margin: float
) -> dict[str, float]:
    """Relative excess of each constrained metric over ``(1 + margin)`` × the default's."""
    out = {}
    for k in CONSTRAINED:
        ref = default[k]
        ratio = metrics[k] / ref if ref > 0 else (1.0 if metrics[k] <= 0 else np.inf)
        out[k] = float(max(0.0, ratio - 1.0 - margin))
    return out


def tuning_score(
    metrics: Mapping[str, float],
    default: Mapping[str, float],
    objective: Sequence[str],
    margin: float,
) -> float:
    """Step 2's penalised score (lower is better; the default scores 1)."""
    h0 = objective_value(default, objective)
    h = objective_value(metrics, objective)
    ratio = h / h0 if h0 > 0 else h
    return float(ratio + PENALTY * sum(violations(metrics, default, margin).values()))


def feasible(metrics: Mapping[str, float], default: Mapping[str, float], margin: float) -> bool:
    """Whether distance error and time to reach stay within the margin of the default's."""
    return not any(v > 0 for v in violations(metrics, default, margin).values())


def mean_metrics(runs: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Mean of each float metric over runs (the noise seeds)."""
    keys = [k for k, v in runs[0].items() if isinstance(v, float)]
    return {k: float(np.mean([r[k] for r in runs])) for k in keys}


def std_metrics(runs: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Standard deviation of each float metric over runs (0 for one run)."""
    keys = [k for k, v in runs[0].items() if isinstance(v, float)]
    return {k: float(np.std([r[k] for r in runs], ddof=1)) if len(runs) > 1 else 0.0 for k in keys}
