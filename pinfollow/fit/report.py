"""The outputs of a fit, written in one place: personal.yaml, report.json and two plots.

* ``personal.yaml``: the input config with the identified participant
  (``leader.type: simulated-human``, a complete ``leader.participant``) and the tuned
  follower merged in; its file paths are made absolute, so ``pinfollow run
  DIR/personal.yaml`` and ``pinfollow experiment DIR/personal.yaml`` run it as it is,
  wherever DIR is moved.
* ``report.json``: ``participant`` (identified dotted keys → values), ``follower``
  (tuned dotted keys → values), ``fit_error``, ``objective`` (default vs personal on the
  held-out test targets, every metric beside it, with the spread over noise seeds),
  ``uncertainty``, ``tuning`` and the timings.
* ``fit_trajectories.png``: recorded vs fitted joint trajectories.
* ``tradeoff.png``: hip use against time to reach of every tuning candidate, the
  non-dominated front, the default and the chosen follower.

Every file goes through :mod:`pinfollow.files.atomic` (written whole or not at all).
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OutputError
from ..files.atomic import atomic_open
from ..sim import outputs
from .objective import CONSTRAINED, objective_value
from .personalise import FitResult, absolute_paths
from .tune import SELECTION_SHARE

PARTICIPANT = "leader.participant."


def _finite(value: Any) -> Any:
    """JSON-safe values: NaN and inf as null, arrays as lists."""
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, np.ndarray):
        return _finite(value.tolist())
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


#: Largest ``1.96·σ`` of a log-scaled parameter whose interval is still written: beyond it
#: the interval spans more than 10¹⁰⁰ times the value (or ``exp`` overflows), which says
#: only that the recordings do not determine the parameter.
MAX_LOG_HALF_WIDTH = 100 * math.log(10)


def ci95(value: float, std: float, *, log: bool) -> tuple[list[float] | None, str | None]:
    """The 95 % interval of a parameter from its standard error, or ``None`` and why.

    Args:
        value: The identified value.
        std: Its standard error (of ``log(value)`` when ``log``) [the parameter's unit, or
            none for ``log``].
        log: The parameter is searched on a log scale: the interval is
            ``value·exp(±1.96·std)``, else ``value ± 1.96·std``.

    Returns:
        ``([low, high], None)``, or ``(None, reason)`` when the data cannot determine the
        interval (an infinite or NaN standard error, or one so large the bounds overflow).
    """
    half = 1.96 * float(std)
    if not math.isfinite(half) or half < 0:
        return None, f"not determined by the recordings (standard error {std!r})"
    if log:
        if half > MAX_LOG_HALF_WIDTH:
            return None, (
                f"not determined by the recordings: the standard error of log(value) is "
                f"{std:.3g}, an interval wider than a factor 1e100 either way"
            )
        lo, hi = value * math.exp(-half), value * math.exp(half)
    else:
        lo, hi = value - half, value + half
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return None, f"not determined by the recordings (standard error {std:.3g})"
    return [lo, hi], None


def report_dict(result: FitResult) -> dict[str, Any]:
    """The content of ``report.json``."""
    ident, tuning = result.identification, result.tuning
    delay_key = PARTICIPANT + "delay"
    uncertainty: dict[str, Any] = {
        "std_log": {k: v for k, v in ident.std.items()},
        "ci95": {},
        "restarts": ident.restarts,
        "delay_profile": ident.profile,
        "timing_profile": ident.timing_profile,
        "least_determined": ident.directions[: min(4, len(ident.directions))],
        "correlation": ident.correlation,
    }
    undetermined: dict[str, str] = {}
    uncertainty["ci95_undetermined"] = undetermined
    for p in ident.space.params:
        v = ident.values[p.key]
        if p.key == delay_key:
            uncertainty["ci95"][p.key] = list(ident.delay_interval)
        elif p.key in ident.std:
            interval, why = ci95(v, ident.std[p.key], log=p.log)
            uncertainty["ci95"][p.key] = interval
            if why is not None:
                undetermined[p.key] = why
    at_bound = [
        p.key
        for p in ident.space.params
        if p.key != delay_key
        and (
            abs(p.to_u(ident.values[p.key]) - p.to_u(p.low)) < 1e-3
            or abs(p.to_u(ident.values[p.key]) - p.to_u(p.high)) < 1e-3
        )
    ]
    peak = max(float(np.max(np.abs(np.diff(r.q, axis=0)))) / r.dt for r in result.recordings)
    fit_error = {
        "nll": ident.nll,
        "nll_per_sample": ident.nll / max(ident.samples, 1),
        "samples": ident.samples,
        "one_step_rms": ident.residual_rms,
        "free_run_joint_error": {f["label"]: f["joint_error"] for f in result.free_runs},
        "free_run_noise_floor": {f["label"]: f["noise_floor"] for f in result.free_runs},
        "parameters_at_a_bound": at_bound,
        "not_identified": {
            "leader.participant.max_speed": (
                f"kept at {result.participant['max_speed']:g} rad/s: the recordings' peak joint "
                f"speed is {peak:.3g} rad/s; a bound above it leaves no trace"
            )
            if PARTICIPANT + "max_speed" not in ident.values
            else None,
            "leader.participant.reaching": f"kept: {result.participant['reaching']}",
        },
    }
    dt_, pt_ = tuning.test["default"], tuning.test["personal"]
    objective = {
        "metric": "+".join(result.objective),
        "margin": result.margin,
        "targets": _finite(tuning.test_targets),
        "noise_seeds": len(dt_["runs"]),
        "default": objective_value(dt_["mean"], result.objective),
        "personal": objective_value(pt_["mean"], result.objective),
        "default_metrics": dt_["mean"],
        "personal_metrics": pt_["mean"],
        "default_std": dt_["std"],
        "personal_std": pt_["std"],
        "paired_change": _paired(dt_["runs"], pt_["runs"], result.objective),
        "accepted": tuning.accepted,
        "reason": tuning.reason or None,
    }
    if "chosen" in tuning.test and not tuning.accepted:
        c = tuning.test["chosen"]
        objective["rejected_candidate"] = {
            "follower": tuning.candidate,
            "value": objective_value(c["mean"], result.objective),
            "metrics": c["mean"],
        }
    feasible = [e for e in tuning.evaluations if e["feasible"]]
    return _finite(
        {
            "config": str(result.config_path),
            "recordings": [
                {
                    "folder": str(r.folder),
                    "condition": r.condition,
                    "duration": r.duration,
                    "rows": int(r.t.size),
                }
                for r in result.recordings
            ],
            "participant": dict(ident.values),
            "participant_mapping": result.participant,
            "follower": dict(tuning.chosen),
            "follower_default": dict(tuning.default),
            "fit_error": fit_error,
            "objective": objective,
            "uncertainty": uncertainty,
            "tuning": {
                "parameters": [
                    {"key": q.key, "low": q.low, "high": q.high, "log": q.log}
                    for q in tuning.space.params
                ],
                "evaluations": len(tuning.evaluations),
                "feasible": len(feasible),
                "tuning_targets": tuning.tune_targets,
                "default_on_tuning_targets": tuning.default_metrics,
                "candidate": tuning.candidate,
                "validation": tuning.validation,
            },
            "identification": {
                "parameters": [
                    {"key": q.key, "low": q.low, "high": q.high, "log": q.log, "start": q.start}
                    for q in ident.space.params
                ],
                "searches": ident.searches,
            },
            "seconds": result.seconds,
        }
    )


def _paired(
    default_runs: list, personal_runs: list, objective: list[str]
) -> dict[str, dict[str, float]]:
    """Mean and standard deviation over noise seeds of personal − default, per metric."""
    keys = [*dict.fromkeys([*objective, *CONSTRAINED])]
    out = {}
    for k in keys:
        diff = np.array([p[k] - d[k] for d, p in zip(default_runs, personal_runs, strict=True)])
        out[k] = {
            "mean": float(diff.mean()),
            "std": float(diff.std(ddof=1)) if diff.size > 1 else 0.0,
        }
    return out


def personal_yaml(result: FitResult, out: Path) -> str:
    """Text of ``personal.yaml`` (paths resolving from ``out``)."""
    from ..config import dump_config

    cfg = absolute_paths(result.personal, result.config_path.resolve().parent)
    keys = ", ".join(result.tuning.chosen) or "none"
    head = (
        f"# Personal config written by `pinfollow fit` from {result.config_path.name} and "
        f"{len(result.recordings)} recording(s).\n"
        "# leader.participant: the identified participant; tuned follower keys: "
        f"{keys}{'' if result.tuning.accepted else ' (default kept: ' + result.tuning.reason + ')'}.\n"
        "# See report.json beside this file.\n"
    )
    return head + dump_config(cfg)


def plot_trajectories(result: FitResult, path: Path) -> Path:
    """Recorded (black) vs fitted (colour) joint trajectories, one column per recording."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [f for f in result.free_runs if "q_fit" in f]
    if not runs:
        runs = []
    n_joints = max((len(f["joints"]) for f in runs), default=1)
    fig, axes = plt.subplots(
        n_joints, max(len(runs), 1), figsize=(5.2 * max(len(runs), 1), 1.6 * n_joints + 1.0),
        sharex="col", squeeze=False,
    )  # fmt: skip
    for c, f in enumerate(runs):
        for j, name in enumerate(f["joints"]):
            ax = axes[j, c]
            ax.plot(f["t"], f["q"][:, j], color="k", lw=0.8, label="recorded")
            ax.plot(
                f["t"], f["q_fit"][:, j], color="tab:red", lw=0.8, alpha=0.8, label="fitted model"
            )
            ax.set_ylabel(f"{name} [rad]", fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0, c].set_title(
            f"{f['condition']}: mean |q - q_rec| {f['joint_error']:.3f} rad "
            f"(noise floor {f['noise_floor']:.3f})",
            fontsize=9,
        )
        axes[len(f["joints"]) - 1, c].set_xlabel("t [s]")
    if runs:
        axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.suptitle(
        "recorded vs fitted joint trajectories (the fitted participant run under each recording's condition)",
        fontsize=10,
    )
    fig.tight_layout()
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, dpi=130, format="png")
    plt.close(fig)
    return path


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated points (both coordinates minimised), by the first."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    front, best = [], math.inf
    for i in order:
        if points[i, 1] < best:
            front.append(i)
            best = points[i, 1]
    return np.array(front, dtype=int)


def plot_tradeoff(result: FitResult, path: Path) -> Path:
    """Hip use against time to reach of every candidate on the tuning targets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tuning, obj = result.tuning, result.objective
    ev = tuning.evaluations
    pts = np.array(
        [[objective_value(e["metrics"], obj), e["metrics"]["time_to_reach"]] for e in ev]
    )
    ok = np.array([e["feasible"] for e in ev])
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    if pts.size:
        ax.scatter(pts[~ok, 0], pts[~ok, 1], s=12, c="0.75", label="candidate (outside)")
        ax.scatter(
            pts[ok, 0], pts[ok, 1], s=14, c="tab:blue", label="candidate (within the limits)"
        )
        front = pareto_front(pts)
        ax.step(
            pts[front, 0],
            pts[front, 1],
            where="post",
            color="tab:blue",
            lw=1.0,
            label="non-dominated front",
        )
    dm = tuning.default_metrics
    select = SELECTION_SHARE * result.margin
    ax.axhline((1 + select) * dm["time_to_reach"], color="0.4", lw=0.8, ls="--",
               label=f"time to reach limit of the choice (+{select:.0%})")  # fmt: skip
    ax.plot(objective_value(dm, obj), dm["time_to_reach"], "k*", ms=14, label="default follower")
    if tuning.candidate is not None:
        match = [e for e in ev if e["values"] == tuning.candidate]
        if match:
            m = match[0]["metrics"]
            label = "chosen" + ("" if tuning.accepted else " (rejected on the test targets)")
            ax.plot(objective_value(m, obj), m["time_to_reach"], "*", color="tab:red", ms=14,
                    label=label)  # fmt: skip
    ax.set_xlabel(f"{'+'.join(obj)} (hip use) [rad]")
    ax.set_ylabel("time to reach [s]")
    n_targets = 0 if tuning.tune_targets is None else len(tuning.tune_targets)
    ax.set_title(
        f"tuning candidates on {n_targets} held-out targets (mean of noise seeds)",
        fontsize=9,
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, dpi=130, format="png")
    plt.close(fig)
    return path


def write_outputs(result: FitResult, out: str | os.PathLike[str]) -> list[Path]:
    """Write personal.yaml, report.json, fit_trajectories.png and tradeoff.png into ``out``.

    ``out`` is a run folder (:class:`pinfollow.sim.outputs.RunWriter`): written in a staging
    folder and put in place whole. ``personal.yaml`` (the result) comes first; should a
    later file fail, what was written is kept, marked ``INCOMPLETE``, so a fit never loses
    its result to its report. A plot that cannot be drawn is a warning, not a failure.

    Returns:
        The files written (in ``out``).
    """
    out = Path(out)
    with outputs.RunWriter(out, outputs.FIT) as writer:
        writer.write_text(outputs.PERSONAL, personal_yaml(result, out))
        writer.write_json(outputs.REPORT, report_dict(result))
        for name, plot in (
            (outputs.FIT_TRAJECTORIES, plot_trajectories),
            (outputs.TRADEOFF, plot_tradeoff),
        ):
            try:
                plot(result, writer.file(name))
            except OutputError:
                raise
            except Exception as exc:  # noqa: BLE001 - a figure is not the result
                warnings.warn(
                    f"{out / name}: not drawn ({type(exc).__name__}: {exc})", stacklevel=2
                )
        names = writer.written()
    return [out / name for name in outputs.FIT.files if name in names]
