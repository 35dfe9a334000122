"""Running the points of a sweep on any Executor, resumable (a finished run is skipped).

A run is named by :func:`~pinfollow.sweep.identity.run_id` and writes
``OUT/runs/<id>/metrics.json`` atomically when it finishes, so a rerun skips what is
done. Runs go to any :class:`concurrent.futures.Executor` (a process pool by default, so
a Dask ``Client.get_executor()`` works unchanged); with one job and no executor they run
in this process.
"""

from __future__ import annotations

import concurrent.futures as cf
import inspect
import json
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..bundled import resolve_config
from ..errors import ConfigError, PinfollowError
from ..files import write_text
from .grid import Grid, expand_grid, parse_grid
from .identity import run_id
from .progress import Progress
from .reference import reference_errors
from .results import write_results


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs for one run (picklable).

    Attributes:
        config: The config mapping (a YAML file's content), before overrides.
        base_dir: The folder relative paths of the config resolve against.
        overrides: Dotted-key overrides of this run.
        out: Where the run writes ``metrics.json`` (``None``: nowhere).
        reference: A reference trajectory for ``joint_error`` etc. (or ``None``).
        keep_trajectory: Also write ``trajectory.csv`` beside the metrics.
    """

    config: dict[str, Any]
    base_dir: str
    overrides: dict[str, Any]
    out: str | None = None
    reference: Any = None
    keep_trajectory: bool = False


def run_one(spec: RunSpec) -> dict[str, float]:
    """Build, simulate and measure one run; write its metrics atomically (the worker).

    Returns:
        The metrics (the paper's, plus the reference errors when a reference is given).
    """
    from ..config import apply_overrides, build_scenario
    from ..loop import simulate

    cfg = apply_overrides(spec.config, spec.overrides)
    scenario = build_scenario(cfg, base_dir=spec.base_dir)
    traj = simulate(scenario)
    metrics = traj.metrics()
    if spec.reference is not None:
        metrics.update(reference_errors(traj, spec.reference, scenario))
    if spec.out is not None:
        out = Path(spec.out)
        if spec.keep_trajectory:
            traj.write_csv(out / "trajectory.csv")
        write_text(out / "overrides.json", json.dumps(spec.overrides, indent=2, default=str))
        write_text(out / "metrics.json", json.dumps(metrics, indent=2))
    return metrics


@dataclass
class SweepResult:
    """What a sweep did.

    Attributes:
        grid: The grid.
        rows: One mapping per point, in grid order: ``run``, ``status``, the overrides,
            then the metrics (``error`` holds a failed run's message).
        ran: Number of runs simulated now; ``skipped``: already done before.
        seconds: Wall-clock time of the sweep [s].
    """

    grid: Grid
    rows: list[dict[str, Any]] = field(default_factory=list)
    ran: int = 0
    skipped: int = 0
    seconds: float = 0.0

    @property
    def failed(self) -> list[dict[str, Any]]:
        """The rows of runs that raised."""
        return [r for r in self.rows if r["status"] == "error"]


def read_config_source(
    config: str | os.PathLike[str] | Mapping[str, Any], base_dir: Any
) -> tuple[dict, str]:
    """A config file or mapping → (the mapping, the folder its relative paths resolve against).

    A file may be given by a bundled config's name (:func:`pinfollow.bundled.resolve_config`).
    """
    from ..config import read_yaml

    if isinstance(config, Mapping):
        return dict(config), str(Path(base_dir) if base_dir is not None else Path.cwd())
    path = resolve_config(config)
    return read_yaml(path), str(path.resolve().parent)


def validate_points(
    cfg: Mapping[str, Any], base_dir: str, points: Iterable[Mapping[str, Any]], file: str | None
) -> None:
    """Build the scenario of every point before running any (config errors first).

    Raises:
        ConfigError: A point's overrides make an invalid config; the message names the point.
    """
    from ..config import apply_overrides, build_scenario

    for point in points:
        try:
            cfg_point = apply_overrides(dict(cfg), point, file=file)
            build_scenario(cfg_point, base_dir=base_dir, source=file)
        except PinfollowError as exc:
            shown = ", ".join(f"{k}={v}" for k, v in point.items())
            raise ConfigError(f"grid point {shown}: {exc}") from exc


def run_sweep(
    config: str | os.PathLike[str] | Mapping[str, Any],
    grid: Mapping[str, Sequence[Any]] | Sequence[str],
    *,
    executor: cf.Executor | None = None,
    jobs: int = 1,
    out: str | os.PathLike[str] | None = None,
    base_dir: str | os.PathLike[str] | None = None,
    reference: Mapping[str, Any] | None = None,
    fixed: Mapping[str, Any] | None = None,
    progress: bool | Any = True,
    keep_trajectories: bool = False,
    validate: bool = True,
) -> SweepResult:
    """Run every point of a grid and collect the metrics.

    Args:
        config: A config file, or a config mapping (then ``base_dir`` resolves its paths).
        grid: ``{key: [values]}`` or ``--grid`` strings (``["follower.alpha=10,20"]``).
        executor: Where runs go (any ``concurrent.futures.Executor``). ``None``: a
            process pool of ``jobs`` workers, or this process when ``jobs == 1``.
        jobs: Workers of the default pool.
        out: Folder of ``results.csv`` and ``runs/<hash>/``; ``None`` keeps nothing
            (and nothing is skipped).
        base_dir: For a config mapping: the folder its relative paths resolve against.
        reference: Overrides of a reference run (e.g. ``{"follower.type": "centralized"}``);
            each row then gets ``joint_error``, ``task_error``, ``nullspace_error``.
        fixed: Overrides applied to every point (the ``--set`` of the sweep).
        progress: ``True`` for a bar on stderr, ``False`` for none, or a stream.
        keep_trajectories: Also write each run's ``trajectory.csv``.
        validate: Build every point's scenario first, so a bad value fails before any run.

    Returns:
        A :class:`SweepResult`; ``out/results.csv`` is written when ``out`` is given.
    """
    grid = parse_grid(grid)
    fixed = dict(fixed or {})
    points = [{**fixed, **p} for p in expand_grid(grid)]
    result = run_points(
        config,
        points,
        executor=executor,
        jobs=jobs,
        out=out,
        base_dir=base_dir,
        reference=reference,
        reference_base=fixed,
        progress=progress,
        keep_trajectories=keep_trajectories,
        validate=validate,
        columns=[*fixed, *grid],
    )
    result.grid = grid
    return result


def run_points(
    config: str | os.PathLike[str] | Mapping[str, Any],
    points: Sequence[Mapping[str, Any]],
    *,
    executor: cf.Executor | None = None,
    jobs: int = 1,
    out: str | os.PathLike[str] | None = None,
    base_dir: str | os.PathLike[str] | None = None,
    reference: Mapping[str, Any] | None = None,
    reference_base: Mapping[str, Any] | None = None,
    progress: bool | Any = True,
    keep_trajectories: bool = False,
    validate: bool = True,
    columns: Sequence[str] | None = None,
) -> SweepResult:
    """Run a list of override mappings (the engine of :func:`run_sweep`; same arguments).

    Args:
        config: A config file or mapping.
        points: One override mapping per run.
        executor: See :func:`run_sweep`.
        jobs: See :func:`run_sweep`.
        out: See :func:`run_sweep`.
        base_dir: See :func:`run_sweep`.
        reference: Overrides of the reference run, applied over ``reference_base``.
        reference_base: Overrides shared by the reference and every point.
        progress: See :func:`run_sweep`.
        keep_trajectories: See :func:`run_sweep`.
        validate: See :func:`run_sweep`.
        columns: Override keys shown in ``results.csv`` (default: the keys of the points).
    """
    cfg, base = read_config_source(config, base_dir)
    file = None if isinstance(config, Mapping) else str(resolve_config(config))
    points = [dict(p) for p in points]
    if validate:
        validate_points(cfg, base, points, file)
    ref_traj = None
    if reference is not None:
        from ..config import apply_overrides, build_scenario
        from ..loop import simulate

        ref_cfg = apply_overrides(cfg, {**(reference_base or {}), **reference}, file=file)
        ref_traj = simulate(build_scenario(ref_cfg, base_dir=base, source=file))
    out_dir = Path(out) if out is not None else None
    result = SweepResult(grid={})
    start = time.perf_counter()
    bar = None
    if progress:
        bar = Progress(len(points), stream=None if progress is True else progress)
    pending: dict[cf.Future, int] = {}
    rows: list[dict[str, Any] | None] = [None] * len(points)
    ref_key = None if reference is None else dict(reference)
    own_pool = None
    if executor is None and jobs > 1:
        if points:
            _warm_up(cfg, base, points[0], file)
        own_pool = executor = cf.ProcessPoolExecutor(max_workers=jobs)
    try:
        for i, point in enumerate(points):
            sources = _plugin_sources(cfg, base, point, file)
            rid = run_id(cfg, {"point": point, "reference": ref_key}, sources)
            run_dir = out_dir / "runs" / rid if out_dir is not None else None
            base_row = {"run": rid, "status": "done", **point}
            done = _read_done(run_dir)
            if done is not None:
                rows[i] = {**base_row, **done}
                result.skipped += 1
                if bar:
                    bar.update(skipped=True)
                continue
            spec = RunSpec(
                cfg, base, dict(point), str(run_dir) if run_dir else None, ref_traj,
                keep_trajectories,
            )  # fmt: skip
            if executor is None:
                row = rows[i] = _finish(base_row, _call(run_one, spec))
                result.ran += 1
                if bar:
                    bar.update(failed=row["status"] == "error")
            else:
                pending[executor.submit(run_one, spec)] = i
                rows[i] = base_row
        for fut in cf.as_completed(pending):
            i = pending[fut]
            exc = fut.exception()
            row = rows[i] = _finish(rows[i] or {}, exc if exc is not None else fut.result())
            result.ran += 1
            if bar:
                bar.update(failed=row["status"] == "error")
    finally:
        if own_pool is not None:
            own_pool.shutdown(cancel_futures=True)
    result.rows = [r for r in rows if r is not None]
    result.seconds = time.perf_counter() - start
    if out_dir is not None:
        keys = (
            list(columns)
            if columns is not None
            else list(dict.fromkeys(k for p in points for k in p))
        )
        write_results(out_dir / "results.csv", result.rows, keys)
    return result


def _warm_up(
    cfg: Mapping[str, Any], base: str | Path | None, point: Mapping[str, Any], file: str | None
) -> None:
    """Run one step of a point in this process, before the pool forks its workers.

    Workers forked from this process then start with the compiled kernels loaded (each
    would otherwise load them itself, ~0.3 s).
    """
    from ..config import apply_overrides, build_scenario
    from ..loop import simulate

    try:
        one = apply_overrides(dict(cfg), {**point}, file=file)
        scenario = build_scenario(one, base_dir=base, source=file)
        scenario.duration = scenario.dt
        simulate(scenario)
    except Exception:  # noqa: S110 - only a warm-up; the run itself reports its errors
        pass


def _call(fn: Callable[[RunSpec], dict], spec: RunSpec) -> dict | BaseException:
    try:
        return fn(spec)
    except Exception as exc:  # a failed run is recorded, the sweep goes on
        return exc


def _finish(row: dict[str, Any], outcome: Any) -> dict[str, Any]:
    if isinstance(outcome, BaseException):
        return {**row, "status": "error", "error": f"{type(outcome).__name__}: {outcome}"}
    return {**row, **outcome}


def _read_done(run_dir: Path | None) -> dict[str, float] | None:
    if run_dir is None:
        return None
    path = run_dir / "metrics.json"
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None  # a damaged record is run again


def _plugin_sources(
    cfg: Mapping[str, Any], base: str, point: Mapping[str, Any], file: str | None
) -> list[str]:
    """The source files of a user's follower or leader a point runs (for its run id).

    A point whose agent types cannot be resolved gets none: its run fails and says why.
    """
    from ..config import agent_classes, apply_overrides

    try:
        classes = agent_classes(apply_overrides(dict(cfg), point, file=file), base, file)
    except PinfollowError:
        return []
    out = []
    for cls in classes:
        if not cls.__module__.startswith("pinfollow."):
            path = inspect.getsourcefile(cls)
            if path is not None:
                out.append(path)
    return out
