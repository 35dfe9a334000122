"""Step 2: tune the follower for the identified participant, on held-out targets.

**Held-out targets.** Two sets are drawn, seeded, in the workspace region of the recorded
targets: uniformly in their bounding box, kept only inside their convex hull (where the
recorded targets span the task space), at least ``d`` from every recorded target and
``2d`` from the previous held-out target (``d``, then any distance, where the region is
too small for that), with ``d`` half the median distance from a recorded target to its
nearest neighbour. Three sets are drawn: the *tuning* set (seed
``seed + 1``) is where the optimiser compares candidates; the *validation* set (seed
``seed + 3``) is where the best few of them (:data:`VALIDATED`) are checked, and the
chosen one is the best of those within the whole margin there; the *test* set (seed
``seed + 2``, other noise seeds) is where the default and the chosen follower are compared
in the report. None contains a recorded target, so the result is never judged on the
recording's own targets.

**Margin.** The constrained optimum lies on the constraint, where a candidate chosen on
the tuning targets is as likely as not to break it on others: the search and the choice
keep to half the margin (:data:`SELECTION_SHARE`) on the tuning targets, the acceptance
on the test targets to the whole margin.

**Search.** Differential evolution (``scipy.optimize.differential_evolution``,
seeded, within the bounds of :mod:`pinfollow.fit.space`, the default follower in the
first population). Each generation is one batch of simulations on the executor: every
candidate on the tuning targets under each noise seed (common random numbers: every
candidate meets the same noise). Its score is :func:`pinfollow.fit.objective.tuning_score`.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..agents.registry import declared_parameters
from ..config.agents import DEFAULT_FOLLOWER
from ..errors import ConfigError, PinfollowError
from ..followers.registry import FOLLOWERS
from .objective import feasible, mean_metrics, objective_value, std_metrics, tuning_score
from .space import Space, make_parameter

#: How many of the best tuning candidates are checked on the validation targets.
VALIDATED = 4
#: Share of the margin the search and the choice keep to on the tuning targets.
SELECTION_SHARE = 0.5
#: Follower types whose intent filter has a rate α.
ALPHA_TYPES = ("intent-filter", "synergy-only", "nullspace-only")


def held_out_targets(recorded: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``n`` targets in the region of the ``recorded`` ones, none of them (see the module docstring).

    Raises:
        PinfollowError: The region is too small to place ``n`` targets apart.
    """
    recorded = np.unique(np.asarray(recorded, dtype=float), axis=0)
    lo, hi = recorded.min(axis=0), recorded.max(axis=0)
    spread = np.flatnonzero(hi - lo > 1e-9)
    if recorded.shape[0] >= 2:
        d = np.linalg.norm(recorded[:, None] - recorded[None], axis=2)
        np.fill_diagonal(d, np.inf)
        sep = 0.5 * float(np.median(d.min(axis=1)))
    else:
        sep = 0.05
    hull = None
    if spread.size and recorded.shape[0] > spread.size:
        from scipy.spatial import Delaunay, QhullError

        try:
            hull = Delaunay(recorded[:, spread])
        except QhullError:
            hull = None
    if spread.size == 0:  # one target (or all alike): a box of ±2·sep around it
        lo, hi = lo - 2 * sep, hi + 2 * sep
        spread = np.arange(lo.size)
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    # a small region may not hold targets 2d apart in sequence: d, then any distance
    for step in (2 * sep, sep, 0.0):
        for _ in range(10000):
            if len(out) == n:
                break
            p = lo.copy()
            p[spread] = lo[spread] + (hi[spread] - lo[spread]) * rng.random(spread.size)
            if hull is not None and hull.find_simplex(p[spread][None])[0] < 0:
                continue
            if np.min(np.linalg.norm(recorded - p, axis=1)) < sep:
                continue
            if out and np.linalg.norm(out[-1] - p) < max(step, 1e-9):
                continue
            out.append(p)
    if len(out) < n:
        raise PinfollowError(
            f"could place only {len(out)} of {n} held-out targets {sep:.3g} m away from the "
            "recorded ones; record targets that span more of the workspace"
        )
    return np.array(out)


def default_value(cfg: Mapping[str, Any], key: str) -> float | None:
    """The value a dotted key has in the config as the default follower runs it."""
    parts = key.split(".")
    if parts[0] == "follower" and len(parts) == 3 and parts[1] == "weights":
        fol = (cfg.get("follower") or {}).get("weights") or {}
        top = cfg.get("weights") or {}
        return float(fol.get(parts[2], top.get(parts[2], 1.0)))
    if parts[0] == "follower" and len(parts) == 2:
        fol = cfg.get("follower") or {}
        if fol.get(parts[1]) is None:  # the default its type declares
            return _declared_default(fol.get("type") or DEFAULT_FOLLOWER, parts[1])
    node: Any = cfg
    for p in parts:
        if not isinstance(node, Mapping) or p not in node:
            return None
        node = node[p]
    if isinstance(node, bool) or not isinstance(node, (int, float)):
        return None
    return float(node)


def _declared_default(spec: str, name: str) -> float | None:
    """The default of a built-in follower type's declared number parameter ``name``."""
    if spec not in FOLLOWERS.names():
        return None
    for p in declared_parameters(FOLLOWERS.resolve(spec, [])):
        if (
            p.name == name
            and isinstance(p.default, (int, float))
            and not isinstance(p.default, bool)
        ):
            return float(p.default)
    return None


def _value(cfg: Mapping[str, Any], key: str) -> float:
    v = default_value(cfg, key)
    if v is None:
        raise ConfigError(f"{key}: the config has no value for it")
    return v


def tuning_space(
    cfg: Mapping[str, Any],
    active: Sequence[str],
    named: Mapping[str, tuple[float, float] | None],
    bounds: Mapping[str, tuple[float, float]],
    *,
    defaults: bool = True,
) -> Space:
    """The follower parameters step 2 searches.

    By default ``follower.alpha``, the follower's W on every active joint but the first
    (its unit) and the controller's K (``posture.gains``) on every joint where it is not
    zero; ``named`` (``--param``) adds keys or sets their bounds.

    Raises:
        ConfigError: A named key without a value in the config and without bounds, or a
            follower type without α when α is tuned.
    """
    fol = cfg.get("follower") or {}
    ftype = fol.get("type", "intent-filter")
    values: dict[str, float] = {}
    if defaults:
        if ftype in ALPHA_TYPES:
            values["follower.alpha"] = _value(cfg, "follower.alpha")
        for name in active[1:]:
            values[f"follower.weights.{name}"] = _value(cfg, f"follower.weights.{name}")
        gains = (cfg.get("posture") or {}).get("gains") or {}
        for name in active:
            if float(gains.get(name, 0.0) or 0.0) > 0:
                values[f"posture.gains.{name}"] = float(gains[name])
    for key, given in named.items():
        if key == "follower.alpha" and ftype not in ALPHA_TYPES:
            raise ConfigError(
                f"--param follower.alpha: the config's follower.type {ftype!r} has no α "
                f"(types with α: {', '.join(ALPHA_TYPES)})"
            )
        if key.startswith("leader."):
            raise ConfigError(
                f"--param {key}: step 2 tunes the follower; the participant's parameters are "
                "identified (their bounds go in fit.bounds)"
            )
        v = default_value(cfg, key)
        if v is None:
            if given is None:
                raise ConfigError(f"--param {key}: the config has no value for it; give LOW:HIGH")
            lo, hi = given
            v = math.sqrt(lo * hi) if lo > 0 else 0.5 * (lo + hi)
        values[key] = v
    if not values:
        raise ConfigError("nothing to tune: name parameters with --param KEY=LOW:HIGH")
    merged = {**{k: v for k, v in bounds.items() if not k.startswith("leader.")}}
    merged.update({k: b for k, b in named.items() if b is not None})
    params = {k: make_parameter(k, v, merged.get(k)) for k, v in values.items()}
    _keep_paper_conditions(cfg, params, merged)
    return Space(tuple(params.values()))


def _keep_paper_conditions(
    cfg: Mapping[str, Any], params: dict[str, Any], given: Mapping[str, Any]
) -> None:
    """Default bounds keep α > 1.1·max(γ, K) and K < α_low/1.1 (the paper's sufficient conditions)."""
    gamma = float((cfg.get("task") or {}).get("gain", 1.0))
    gains = (cfg.get("posture") or {}).get("gains") or {}
    alpha = params.get("follower.alpha")
    k_fixed = max(
        [float(v) for k, v in gains.items() if f"posture.gains.{k}" not in params] + [0.0]
    )
    if alpha is not None and "follower.alpha" not in given:
        low = max(alpha.low, 1.1 * max(gamma, k_fixed))
        if low < alpha.high:
            params["follower.alpha"] = make_parameter(
                "follower.alpha", alpha.start, (low, alpha.high)
            )
    a_low = (
        params["follower.alpha"].low
        if "follower.alpha" in params
        else default_value(cfg, "follower.alpha")
    )
    for key, p in list(params.items()):
        if key.startswith("posture.gains.") and key not in given and a_low:
            high = min(p.high, a_low / 1.1)
            if p.low < high:
                params[key] = make_parameter(key, p.start, (p.low, high))


@dataclass
class Tuning:
    """The result of step 2.

    Attributes:
        space: The tuned parameters.
        default: Each key's value in the default follower.
        chosen: Each key's value in the personal config (the default's when the best
            candidate was not accepted).
        candidate: The chosen candidate (``None``: none beat the default).
        validation: The default and the best tuning candidates on the validation targets.
        evaluations: Every candidate on the tuning targets: ``{"values", "metrics",
            "score", "feasible"}`` (metrics: means over the noise seeds).
        default_metrics: The default follower on the tuning targets.
        test: ``{"default", "chosen", "personal"}`` → ``{"mean", "std", "runs"}`` on the
            test targets (``chosen``: the best candidate of the tuning targets, if any;
            ``personal``: what the personal config runs).
        accepted: Whether the chosen follower is kept (better on the test targets, within
            the margin); otherwise the personal config keeps the default follower.
        reason: Why it was not accepted.
        tune_targets: The tuning targets; ``test_targets``: the test targets.
    """

    space: Space
    default: dict[str, float]
    chosen: dict[str, float]
    candidate: dict[str, float] | None = None
    validation: dict[str, Any] = field(default_factory=dict)
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    default_metrics: dict[str, float] = field(default_factory=dict)
    test: dict[str, dict[str, Any]] = field(default_factory=dict)
    accepted: bool = False
    reason: str = ""
    tune_targets: np.ndarray | None = None
    test_targets: np.ndarray | None = None


def format_duration(seconds: float) -> str:
    """``42 s``, ``3.5 min`` or ``1.2 h``: an estimate, to two figures."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _batch(
    cfg: Mapping[str, Any],
    base_dir: str,
    candidates: Sequence[Mapping[str, float]],
    seeds: Sequence[int],
    executor: cf.Executor,
    carry_inputs: bool = False,
) -> list[list[dict[str, float]]]:
    """Metrics of every candidate under every noise seed (one batch on the executor)."""
    from ..batch.sweep import run_points

    points = [{**c, "leader.participant.seed": int(s)} for c in candidates for s in seeds]
    result = run_points(
        cfg, points, executor=executor, base_dir=base_dir, progress=False, validate=False,
        carry_inputs=carry_inputs,
    )  # fmt: skip
    out = []
    for i in range(len(candidates)):
        rows = result.rows[i * len(seeds) : (i + 1) * len(seeds)]
        failed = [r for r in rows if r["status"] == "error"]
        if failed:
            raise PinfollowError(f"a tuning run failed: {failed[0]['error']}")
        point = points[i * len(seeds)]  # the rows hold the overrides, then the metrics
        out.append(
            [{k: v for k, v in r.items() if isinstance(v, float) and k not in point} for r in rows]
        )
    return out


def tune(
    cfg: Mapping[str, Any],
    base_dir: str,
    space: Space,
    executor: cf.Executor,
    *,
    objective: Sequence[str],
    margin: float,
    tune_seeds: Sequence[int],
    test_seeds: Sequence[int],
    generations: int = 8,
    population: int = 10,
    seed: int = 0,
    say: Callable[[str], None] = lambda s: None,
    bar: Callable[[int, str], Any] | None = None,
    tune_cfg: Mapping[str, Any],
    validate_cfg: Mapping[str, Any],
    test_cfg: Mapping[str, Any],
    carry_inputs: bool = False,
) -> Tuning:
    """Step 2 (see the module docstring).

    Args:
        cfg: The personal config before tuning (the identified participant in it).
        base_dir: Where its paths resolve.
        space: The tuned parameters.
        executor: Where the simulations run.
        objective: Metrics whose sum is minimised (the hip's ``mean_abs_q``).
        margin: Allowed relative excess of distance error and time to reach.
        tune_seeds: Noise seeds of the participant on the tuning targets.
        test_seeds: Noise seeds on the test targets.
        generations: Generations of differential evolution.
        population: Candidates per generation.
        seed: Seed of the search.
        say: Progress messages.
        bar: Makes a progress bar.
        tune_cfg: ``cfg`` on the tuning targets.
        validate_cfg: ``cfg`` on the validation targets.
        test_cfg: ``cfg`` on the test targets.
        carry_inputs: Each simulation carries the files it reads (for a cluster's workers).
    """
    from scipy.optimize import differential_evolution

    default = {k: v for k, v in ((k, default_value(cfg, k)) for k in space.keys)}
    # the constrained optimum lies on the constraint: searched and chosen within half the
    # margin on the tuning targets, it keeps the whole margin on others
    select = SELECTION_SHARE * margin
    start = np.array([p.to_u(p.start) for p in space.params])
    started = time.perf_counter()
    (default_runs,) = _batch(tune_cfg, base_dir, [{}], tune_seeds, executor, carry_inputs)
    per_candidate = time.perf_counter() - started  # the default follower is one candidate
    d_metrics = mean_metrics(default_runs)
    res = Tuning(space, {k: float(v) for k, v in default.items() if v is not None}, {})
    res.default_metrics = d_metrics
    cache: dict[tuple[float, ...], float] = {}
    n = len(space.keys)
    popsize = max(1, math.ceil(population / n))
    total = popsize * n * (generations + 1)
    progress = bar(total, "tuning candidates") if bar else None
    say(
        f"tune: {n} parameters, {generations + 1} generations of {popsize * n} candidates on "
        f"{len(tune_cfg['task']['targets'])} held-out targets x {len(tune_seeds)} noise seeds; "
        f"about {format_duration(per_candidate * total)} "
        f"(one candidate, the default follower, took {per_candidate:.1f} s)"
    )

    def scores(U: np.ndarray) -> np.ndarray:
        U = np.atleast_2d(U.T).T if U.ndim == 1 else U
        cols = [tuple(np.round(U[:, j], 12)) for j in range(U.shape[1])]
        new = [c for c in dict.fromkeys(cols) if c not in cache]
        if new:
            cands = [space.values(c) for c in new]
            for c, vals, runs in zip(
                new,
                cands,
                _batch(tune_cfg, base_dir, cands, tune_seeds, executor, carry_inputs),
                strict=True,
            ):
                m = mean_metrics(runs)
                score = tuning_score(m, d_metrics, objective, select)
                cache[c] = score
                res.evaluations.append(
                    {
                        "values": vals,
                        "metrics": m,
                        "score": score,
                        "feasible": feasible(m, d_metrics, select),
                    }
                )
                if progress:
                    progress.update()
        return np.array([cache[c] for c in cols])

    differential_evolution(
        scores,
        space.bounds,
        x0=start,
        popsize=popsize,
        maxiter=generations,
        tol=0.0,
        atol=0.0,
        seed=seed,
        polish=False,
        vectorized=True,
        updating="deferred",
        init="latinhypercube",
    )
    h0 = objective_value(d_metrics, objective)
    # better than the default by more than rounding (the default is in the first population)
    ok = [
        e
        for e in res.evaluations
        if e["feasible"] and objective_value(e["metrics"], objective) < h0 * (1 - 1e-6)
    ]
    ranked = sorted(ok, key=lambda e: objective_value(e["metrics"], objective))[:VALIDATED]
    best = None
    passed: list[tuple[float, dict[str, Any]]] = []
    if ranked:
        # the best few on the validation targets: a candidate that is good on the tuning
        # targets only (caught on another target, slow elsewhere) is not chosen
        runs = _batch(
            validate_cfg, base_dir, [{}] + [e["values"] for e in ranked], tune_seeds, executor,
            carry_inputs,
        )  # fmt: skip
        dv = mean_metrics(runs[0])
        res.validation = {"default": dv, "candidates": []}
        for e, r in zip(ranked, runs[1:], strict=True):
            m = mean_metrics(r)
            good = feasible(m, dv, margin) and objective_value(m, objective) < objective_value(
                dv, objective
            )
            res.validation["candidates"].append(
                {"values": e["values"], "metrics": m, "passed": good}
            )
            if good:
                passed.append((objective_value(m, objective), e))
        best = min(passed, key=lambda x: x[0])[1] if passed else None
    res.chosen = dict(best["values"]) if best else dict(res.default)
    res.candidate = dict(best["values"]) if best else None
    say(
        "tune: "
        + (
            f"chosen candidate uses {objective_value(best['metrics'], objective) / h0:.0%} of the "
            f"default's objective on the tuning targets ({len(passed)} of {len(ranked)} "
            "best candidates passed the validation targets)"
            if best
            else "no candidate beat the default follower within the margin on the tuning and "
            "validation targets"
        )
    )
    cands: list[dict[str, float]] = [{}] + ([res.chosen] if best else [])
    runs = _batch(test_cfg, base_dir, cands, test_seeds, executor, carry_inputs)
    for name, r in zip(("default", "chosen"), runs, strict=False):
        res.test[name] = {"mean": mean_metrics(r), "std": std_metrics(r), "runs": r}
    dm = res.test["default"]["mean"]
    pm = res.test["chosen"]["mean"] if best else dm
    if not best:
        res.accepted = False
        res.reason = "no candidate beat the default on the tuning and validation targets"
    elif not feasible(pm, dm, margin):
        res.accepted = False
        res.reason = (
            "on the test targets the chosen follower exceeds the margin on distance error "
            "or time to reach"
        )
    elif objective_value(pm, objective) > objective_value(dm, objective):
        res.accepted, res.reason = (
            False,
            "on the test targets the chosen follower is not better than the default",
        )
    else:
        res.accepted = True
    res.test["personal"] = res.test["chosen"] if res.accepted else res.test["default"]
    if not res.accepted:
        res.chosen = dict(res.default)
    return res
