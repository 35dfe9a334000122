"""``pinfollow fit``: identify a person's participant model, then tune the follower for them.

:func:`fit_person` runs the two steps of :mod:`pinfollow.fit.identify` and
:mod:`pinfollow.fit.tune` on one person's recordings and returns a :class:`FitResult`;
:func:`pinfollow.fit.report.write_outputs` writes it to a folder.
"""

from __future__ import annotations

import copy
import functools
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..batch.executors import DEFAULT_CLUSTER_TIMEOUT
from ..batch.runinputs import pack
from ..batch.sweep.execute import RunSpec
from ..batch.sweep.execute import warm_up as warm_up_run
from ..errors import ConfigError, PinfollowError, RecordingError, suggest
from ..fast import kernels
from ..models.bundled import resolve_config
from .executor import open_executor
from .identify import (
    Base,
    Identification,
    base_participant,
    identification_space,
    identify,
    participant_mapping,
    policy_data,
)
from .objective import DEFAULT_MARGIN, objective_value
from .recording import Recording, check_recordings, read_run_folder
from .space import config_bounds, parse_param
from .tasks import Simulation, simulate_run
from .tune import Tuning, held_out_targets, tune, tuning_space

#: Conditions a fit needs at least: the person moving all joints, and with the paper's follower.
REQUIRED_CONDITIONS = ("HC", "PC")
#: Default number of targets in each held-out set.
DEFAULT_HELD_OUT = 12


@dataclass
class FitResult:
    """Everything a fit found (what ``report.json`` holds, and the arrays of its plots).

    Attributes:
        config_path: The fit's config file.
        config: Its mapping.
        recordings: The recordings.
        base: The config's participant (the search's start).
        identification: Step 1.
        participant: The identified participant, a complete ``leader.participant``.
        free_runs: Per recording: ``label``, ``condition``, ``t``, ``q`` (recorded),
            ``q_fit`` (the fitted participant run under the recording's condition and
            targets), ``joint_error`` [rad] and ``noise_floor`` [rad] (the same error
            between two noise seeds of the fitted model), ``joints``.
        tuning: Step 2.
        personal: The personal config (paths as in the input config).
        objective: Metrics whose sum step 2 minimises.
        margin: Step 2's margin.
        seconds: Wall-clock time by stage [s].
    """

    config_path: Path
    config: dict[str, Any]
    recordings: list[Recording]
    base: Base
    identification: Identification
    participant: dict[str, Any]
    free_runs: list[dict[str, Any]]
    tuning: Tuning
    personal: dict[str, Any]
    objective: list[str]
    margin: float
    seconds: dict[str, float] = field(default_factory=dict)


class Console:
    """Progress on stderr: stage lines and bars (or nothing)."""

    def __init__(self, enabled: bool | Any = True):
        self.stream = None if not enabled else (sys.stderr if enabled is True else enabled)

    def say(self, text: str) -> None:
        """One progress line."""
        if self.stream is not None:
            self.stream.write(text + "\n")
            self.stream.flush()

    def bar(self, total: int, label: str) -> Any:
        """A progress bar of ``total`` items."""
        from ..batch.sweep import Progress

        return Progress(total, stream=self.stream, label=label) if self.stream is not None else None


def _fit_settings(cfg: Mapping[str, Any], file: str) -> dict[str, Any]:
    """The config's ``fit:`` section, checked (keys: bounds, objective, margin, held_out, seed)."""
    fit = cfg.get("fit") or {}
    if not isinstance(fit, Mapping):
        raise ConfigError("expected a mapping", key="fit", file=file)
    out: dict[str, Any] = {}
    if fit.get("objective") is not None:
        if not isinstance(fit["objective"], str):
            raise ConfigError(
                "expected a metric name, e.g. mean_abs_q.hip", key="fit.objective", file=file
            )
        out["objective"] = fit["objective"]
    for key, kind in (("margin", float), ("held_out", int), ("seed", int)):
        v = fit.get(key)
        if v is None:
            continue
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or (kind is int and not isinstance(v, int))
        ):
            raise ConfigError(
                f"expected {'an integer' if kind is int else 'a number'}, got {v!r}",
                key=f"fit.{key}",
                file=file,
            )
        out[key] = v
    return out


def _objective(text: str | None, active: Sequence[str]) -> list[str]:
    keys = [k.strip() for k in (text or f"mean_abs_q.{active[0]}").split("+")]
    if not all(keys):
        raise ConfigError(f"--objective {text!r}: expected METRIC or METRIC+METRIC")
    return keys


def _check_objective(objective: Sequence[str], metrics: Mapping[str, float]) -> None:
    for k in objective:
        if k not in metrics:
            raise ConfigError(
                f"--objective: {k!r} is not a metric.{suggest(k, metrics)} Metrics: {', '.join(metrics)}"
            )


def absolute_paths(cfg: dict[str, Any], from_dir: Path) -> dict[str, Any]:
    """The config with its file paths made absolute (named models kept as names).

    Relative paths of a config resolve from its own folder; the personal config is
    written elsewhere, so its paths are written absolute (as ``pinfollow run`` writes
    them in a run's ``config.yaml``): they resolve from the output folder wherever it is
    moved.
    """
    out = copy.deepcopy(cfg)

    def absolute(spec: str) -> str:
        p = Path(spec).expanduser()
        p = p if p.is_absolute() else from_dir / p
        return str(p.resolve()) if p.exists() else spec  # else a named model (sagittal_arm)

    model = out.get("model") or {}
    if isinstance(model.get("urdf"), str):
        model["urdf"] = absolute(model["urdf"])
    if isinstance(model.get("package_dirs"), list):
        model["package_dirs"] = [
            absolute(d) if isinstance(d, str) else d for d in model["package_dirs"]
        ]
    for dev in model.get("attach") or []:
        if isinstance(dev, dict) and isinstance(dev.get("urdf"), str):
            dev["urdf"] = absolute(dev["urdf"])
    return out


def fit_person(
    config: str | os.PathLike[str],
    run_dirs: Sequence[str | os.PathLike[str]],
    *,
    jobs: int = 1,
    seed: int | None = None,
    objective: str | None = None,
    margin: float | None = None,
    params: Sequence[str] = (),
    defaults: bool = True,
    held_out: int | None = None,
    tune_seeds: int = 2,
    test_seeds: int = 3,
    restarts: int = 1,
    generations: int = 8,
    population: int = 10,
    progress: bool | Any = True,
    scheduler: str | None = None,
    cluster_timeout: float = DEFAULT_CLUSTER_TIMEOUT,
) -> FitResult:
    """Identify the participant from ``run_dirs``, then tune the follower for it.

    Args:
        config: The config the person's personal config starts from (its model, task,
            controller; its ``leader.participant``, if any, is where the search starts).
        run_dirs: Run folders of one person (at least one HC and one PC recording).
        jobs: Worker processes (1: all in this process).
        seed: Seed of everything random (restarts, held-out targets, noise seeds, the
            search); default the config's ``fit.seed`` or 0.
        objective: Metric(s) minimised in step 2, ``A`` or ``A+B`` (default: the first
            active joint's ``mean_abs_q``, the paper's hip utilisation).
        margin: Allowed relative excess of distance error and time to reach over the
            default follower's (default 0.1).
        params: ``KEY=LOW:HIGH`` (or ``KEY``) of further parameters to tune.
        defaults: Tune the default parameters too (``False``: only ``params``).
        held_out: Targets in each held-out set (tuning, test); default 12.
        tune_seeds: Noise seeds per candidate on the tuning targets.
        test_seeds: Noise seeds on the test targets.
        restarts: Random restarts of the identification at the best delay.
        generations: Generations of the tuning's differential evolution.
        population: Candidates per generation (about).
        progress: Progress on stderr (or a stream, or ``False``).
        scheduler: Address of a Dask scheduler: the batches run on its workers, which need
            none of this machine's files (docs/cluster.md).
        cluster_timeout: Seconds to wait for the scheduler and its workers [s].

    Raises:
        RecordingError: A bad recording, or HC or PC missing.
        ConfigError: A bad config, option or bound.
    """
    from ..config import apply_overrides, read_yaml

    started = time.perf_counter()
    seconds: dict[str, float] = {}
    console = Console(progress)
    config_path = resolve_config(config)  # a file, or a bundled config's name
    cfg = read_yaml(config_path)
    base_dir = str(config_path.resolve().parent)
    settings = _fit_settings(cfg, str(config_path))
    seed = int(settings.get("seed", 0) if seed is None else seed)
    margin = float(settings.get("margin", DEFAULT_MARGIN) if margin is None else margin)
    if not (margin >= 0 and math.isfinite(margin)):
        raise ConfigError(f"--margin expects a number >= 0, got {margin!r}")
    held_out = int(settings.get("held_out", DEFAULT_HELD_OUT) if held_out is None else held_out)
    for name, v in (
        ("--held-out", held_out),
        ("--tune-seeds", tune_seeds),
        ("--test-seeds", test_seeds),
        ("--generations", generations),
        ("--population", population),
    ):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"{name} expects a positive integer, got {v!r}")
    if not isinstance(restarts, int) or restarts < 0:
        raise ConfigError(f"--restarts expects an integer >= 0, got {restarts!r}")
    named = dict(parse_param(p) for p in params)
    bounds = config_bounds(cfg, str(config_path))
    if not run_dirs:
        raise RecordingError("no recording given: pass the run folders of one person (HC and PC)")

    check_recordings(run_dirs)
    recordings = [read_run_folder(d, cfg, base_dir) for d in run_dirs]
    have = [r.condition for r in recordings]
    missing = [c for c in REQUIRED_CONDITIONS if c not in have]
    if missing:
        raise RecordingError(
            f"the fit needs at least one recording of each of {', '.join(REQUIRED_CONDITIONS)} "
            f"(HC: follower.type centralized; PC: intent-filter); missing {', '.join(missing)}; "
            "given: " + ", ".join(f"{r.folder} ({r.condition})" for r in recordings)
        )
    base = base_participant(cfg, base_dir)
    space = identification_space(base, bounds)
    objective_keys = _objective(objective or settings.get("objective"), base.active)
    _check_objective(objective_keys, _metric_names(recordings[0].config, base_dir))
    console.say(
        f"fit: {config_path} with {len(recordings)} recording(s): "
        + ", ".join(f"{r.condition} {r.duration:g} s" for r in recordings)
    )
    if not kernels.AVAILABLE:
        console.say(
            "fit: numba is not installed (or PINFOLLOW_NO_JIT is set): the simulations take "
            "the plain path, about twice as slow; pip install 'pinfollow[fast]' "
            "(pinfollow[fit] brings it)"
        )

    # the compiled kernels loaded before a pool forks its workers, or on each cluster worker
    carry = scheduler is not None
    warm_up = functools.partial(
        warm_up_run, RunSpec(pack(recordings[0].config, base_dir, carry=carry))
    )

    with open_executor(jobs, warm_up, scheduler=scheduler, timeout=cluster_timeout) as executor:
        t0 = time.perf_counter()
        data = [policy_data(r, base_dir) for r in recordings]
        ident = identify(
            data,
            base,
            space,
            executor,
            seed=seed,
            restarts=restarts,
            say=console.say,
            bar=console.bar,
        )
        seconds["identify"] = time.perf_counter() - t0
        participant = participant_mapping(base, ident.values, seed=seed)
        console.say(
            "identify: "
            + ", ".join(
                f"{k[len('leader.participant.') :]}={v:.4g}" for k, v in ident.values.items()
            )
        )
        t0 = time.perf_counter()
        free_runs = _free_runs(recordings, participant, base_dir, executor, seed, carry)
        seconds["check"] = time.perf_counter() - t0
        console.say(
            "check: fitted vs recorded joints, mean |q - q_rec| "
            + ", ".join(
                f"{f['condition']} {f['joint_error']:.3g} rad (noise floor {f['noise_floor']:.3g})"
                for f in free_runs
            )
        )

        lead = dict(cfg.get("leader") or {})
        lead.pop("recording", None)
        lead.update(type="simulated-human", participant=participant)
        lead.setdefault("assumes", "paper")
        cfg_p = {**copy.deepcopy(cfg), "leader": lead}
        recorded = np.vstack([r.targets()[0] for r in recordings])
        tune_targets = held_out_targets(recorded, held_out, seed + 1)
        test_targets = held_out_targets(recorded, held_out, seed + 2)
        validate_targets = held_out_targets(recorded, held_out, seed + 3)
        tune_cfg = apply_overrides(
            cfg_p, {"task.targets": tune_targets.tolist(), "simulation.duration": None}
        )
        validate_cfg = apply_overrides(
            cfg_p, {"task.targets": validate_targets.tolist(), "simulation.duration": None}
        )
        test_cfg = apply_overrides(
            cfg_p, {"task.targets": test_targets.tolist(), "simulation.duration": None}
        )
        tspace = tuning_space(cfg_p, base.active, named, bounds, defaults=defaults)
        _validate_tuning(tune_cfg, base_dir, tspace, objective_keys)
        t0 = time.perf_counter()
        tuning = tune(
            cfg_p,
            base_dir,
            tspace,
            executor,
            objective=objective_keys,
            margin=margin,
            tune_seeds=[seed * 1000 + 1 + i for i in range(tune_seeds)],
            test_seeds=[seed * 1000 + 101 + i for i in range(test_seeds)],
            generations=generations,
            population=population,
            seed=seed,
            say=console.say,
            bar=console.bar,
            tune_cfg=tune_cfg,
            validate_cfg=validate_cfg,
            test_cfg=test_cfg,
            carry_inputs=carry,
        )
        seconds["tune"] = time.perf_counter() - t0
        tuning.tune_targets, tuning.test_targets = tune_targets, test_targets
    d = tuning.test["default"]["mean"]
    p = tuning.test["personal"]["mean"]
    console.say(
        f"test: on {held_out} held-out targets, {'+'.join(objective_keys)} "
        f"{objective_value(d, objective_keys):.4g} "
        f"(default) -> {objective_value(p, objective_keys):.4g} (personal)"
        + ("" if tuning.accepted else f"; default follower kept: {tuning.reason}")
    )
    personal = apply_overrides(cfg_p, tuning.chosen)
    seconds["total"] = time.perf_counter() - started
    return FitResult(
        config_path, cfg, recordings, base, ident, participant, free_runs, tuning, personal,
        objective_keys, margin, seconds,
    )  # fmt: skip


def _metric_names(cfg: Mapping[str, Any], base_dir: str) -> dict[str, float]:
    """The metrics a run of ``cfg`` reports (from a run of two steps)."""
    from ..config import build_scenario
    from ..sim.loop import simulate

    scenario = build_scenario(cfg, base_dir=base_dir)
    scenario.duration = 2 * scenario.dt
    return simulate(scenario).metrics()


def _validate_tuning(
    cfg: Mapping[str, Any], base_dir: str, space: Any, objective: Sequence[str]
) -> None:
    """Build the tuning scenario at both ends of the bounds (bad keys fail before any run)."""
    from ..config import apply_overrides, build_scenario
    from ..sim.loop import simulate

    for end in (0, 1):
        values = {p.key: (p.low, p.high)[end] for p in space.params}
        try:
            scenario = build_scenario(apply_overrides(dict(cfg), values), base_dir=base_dir)
        except PinfollowError as exc:
            raise ConfigError(f"a tuned parameter does not fit the config: {exc}") from None
    scenario.duration = 2 * scenario.dt
    _check_objective(objective, simulate(scenario).metrics())  # the personal config's metrics


def _free_runs(
    recordings: Sequence[Recording],
    participant: Mapping[str, Any],
    base_dir: str,
    executor: Any,
    seed: int,
    carry: bool = False,
) -> list[dict[str, Any]]:
    """The fitted participant run under each recording's condition, targets and start.

    With ``carry`` each run carries the files it reads (for a cluster's workers).
    """
    from ..config import build_scenario

    runs: list[Simulation] = []
    meta: list[tuple[Recording, list[str], list[int]] | None] = []
    for i, rec in enumerate(recordings):
        targets, hold = rec.targets()
        scenario = build_scenario(rec.config, base_dir=base_dir)
        model, part = scenario.robot.model, scenario.partition
        names = [*part.leader_names, *part.follower_names]
        cols = [model.joints[model.getJointId(n)].idx_q for n in names]
        if hold is None:
            meta.append(None)
            continue
        initial = {
            str(model.names[j]): float(rec.q[0, model.joints[j].idx_q])
            for j in range(1, model.njoints)
            if model.joints[j].nq == 1
        }
        over = {
            "task.targets": targets.tolist(),
            "task.target_duration": hold,
            "simulation.duration": rec.duration,
            "simulation.initial": initial,
        }
        inputs = pack(rec.config, base_dir, carry=carry).inputs
        for s in (0, 1):
            p = {**participant, "seed": seed * 1000 + 201 + 2 * i + s}
            over_p = {**over, "leader.participant": p}
            runs.append(Simulation(rec.config, base_dir, over_p, f"{i}:{s}", inputs))
        meta.append((rec, names, cols))
    results = {r["label"]: r for r in executor.map(simulate_run, runs)}
    out = []
    for i, m in enumerate(meta):
        rec = recordings[i]
        if m is None:
            note = "targets not held for equal times: no free run"
            out.append({"label": f"{i}:{rec.condition}", "condition": rec.condition,
                        "folder": str(rec.folder), "joint_error": math.nan,
                        "noise_floor": math.nan, "note": note})  # fmt: skip
            continue
        _, names, cols = m
        a, b = results[f"{i}:0"]["q"], results[f"{i}:1"]["q"]
        n = min(a.shape[0], rec.q.shape[0]) - 1
        err = float(np.mean(np.linalg.norm(a[:n, cols] - rec.q[:n, cols], axis=1)))
        floor = float(np.mean(np.linalg.norm(a[:n, cols] - b[:n, cols], axis=1)))
        out.append(
            {
                "label": f"{i}:{rec.condition}",
                "condition": rec.condition,
                "folder": str(rec.folder),
                "joints": names,
                "t": rec.t[: n + 1],
                "q": rec.q[: n + 1][:, cols],
                "q_fit": a[: n + 1][:, cols],
                "joint_error": err,
                "noise_floor": floor,
            }
        )
    return out
