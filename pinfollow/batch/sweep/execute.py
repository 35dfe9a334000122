"""Running the points of a sweep on any Executor, resumable (a finished run is skipped).

A run is named by :func:`~pinfollow.batch.sweep.identity.run_id`, a hash of its config, its
overrides, the bytes of every file it reads and the code that computes it. Each run is a
self-contained :class:`RunSpec` (its config and, when it travels, its files' bytes) and
returns its results by value (:class:`RunOutput`); this process writes every file, as each
run finishes, into ``OUT/runs/<id>/`` (a run folder, :data:`pinfollow.sim.outputs.BATCH_RUN`,
put in place whole): ``config.yaml``, ``overrides.json``, ``metrics.json`` and, when asked,
``trajectory.csv``; so the same command skips what is done even after it was killed, and
``pinfollow rerun OUT/runs/<id>`` runs one again. Runs go to any :class:`concurrent.futures.Executor`,
by default the one of ``jobs`` / ``scheduler`` (:func:`pinfollow.batch.executors.make_executor`).

Ctrl-C (and SIGTERM, see :mod:`pinfollow.batch.signals`) cancels what is queued, stops the
workers at once, writes ``results.csv`` of the runs that finished, and goes on as
``KeyboardInterrupt``.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ...errors import ConfigError, PinfollowError
from ...files.runfolder import incomplete_reason, sweep_stale_in
from ...models.bundled import resolve_config
from ...sim import outputs
from ...sim.outputs import RESULTS, RUNS
from ..executors import DEFAULT_CLUSTER_TIMEOUT, make_executor
from ..runinputs import InputReader, RunConfig, find_inputs
from .grid import Grid, expand_grid, parse_grid
from .identity import check_environment, environment, run_id
from .progress import Progress
from .reference import reference_errors
from .results import write_results


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs for one run (picklable, self-contained).

    Attributes:
        run: The run's config (overrides applied) with the files it reads
            (:class:`~pinfollow.batch.runinputs.RunConfig`; their bytes when it travels).
        reference: A reference trajectory for ``joint_error`` etc. (or ``None``).
        keep_trajectory: Also return the trajectory.
        environment: What the run's name says computes it (checked by the worker), or
            ``None`` to check nothing (a local worker is this process's copy).
    """

    run: RunConfig
    reference: Any = None
    keep_trajectory: bool = False
    environment: dict[str, str] | None = None


@dataclass
class RunOutput:
    """What a run returns to the client.

    Attributes:
        metrics: The paper's metrics, plus the reference errors when a reference is given.
        trajectory: The trajectory, when the spec asked for it.
        config: The resolved config's YAML text (``config.yaml`` of the run, which
            ``pinfollow rerun`` runs again), when the run read the client's own files;
            ``None`` when its inputs travelled (their paths there are the worker's).
    """

    metrics: dict[str, float]
    trajectory: Any = None
    config: str | None = None


def run_one(spec: RunSpec) -> RunOutput:
    """Build, simulate and measure one run (the worker's task); it writes no file.

    Raises:
        EnvironmentMismatchError: This worker computes with other versions than the spec says.
        InputChangedError: A file the run reads changed since it was named.
        PinfollowError: The run failed (recorded by the caller as a failed row).
    """
    from ...config import build_scenario, dump_config
    from ...sim.loop import simulate

    if spec.environment is not None:
        check_environment(spec.environment)
    cfg, base = spec.run.open()
    scenario = build_scenario(cfg, base_dir=base)
    traj = simulate(scenario)
    metrics = traj.metrics()
    if spec.reference is not None:
        metrics.update(reference_errors(traj, spec.reference, scenario))
    own_files = spec.run.inputs.data is None
    return RunOutput(
        metrics,
        traj if spec.keep_trajectory else None,
        dump_config(scenario.config) if own_files else None,
    )


def warm_up(spec: RunSpec) -> None:
    """One step of a run (loads or compiles the kernels it uses; the result is dropped)."""
    from ...config import build_scenario
    from ...sim.loop import simulate

    cfg, base = spec.run.open()
    scenario = build_scenario(cfg, base_dir=base)
    scenario.duration = scenario.dt
    simulate(scenario)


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

    A file may be given by a bundled config's name (:func:`pinfollow.models.bundled.resolve_config`).
    """
    from ...config import read_yaml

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
    from ...config import apply_overrides, build_scenario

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
    scheduler: str | None = None,
    cluster_timeout: float = DEFAULT_CLUSTER_TIMEOUT,
    out: str | os.PathLike[str] | None = None,
    base_dir: str | os.PathLike[str] | None = None,
    reference: Mapping[str, Any] | None = None,
    fixed: Mapping[str, Any] | None = None,
    progress: bool | Any = True,
    keep_trajectories: bool = False,
    validate: bool = True,
    carry_inputs: bool | None = None,
) -> SweepResult:
    """Run every point of a grid and collect the metrics.

    Args:
        config: A config file, or a config mapping (then ``base_dir`` resolves its paths).
        grid: ``{key: [values]}`` or ``--grid`` strings (``["follower.alpha=10,20"]``).
        executor: Where runs go (any ``concurrent.futures.Executor``). ``None``: the
            executor of ``jobs`` and ``scheduler`` (:func:`pinfollow.batch.executors.make_executor`).
        jobs: Local worker processes (``1``: this process).
        scheduler: Address of a Dask scheduler (``tcp://host:8786``): the runs go to its
            workers, which need none of this machine's files (docs/cluster.md).
        cluster_timeout: Seconds to wait for the scheduler and its workers [s].
        out: Folder of ``results.csv`` and ``runs/<hash>/``; ``None`` keeps nothing
            (and nothing is skipped).
        base_dir: For a config mapping: the folder its relative paths resolve against.
        reference: Overrides of a reference run (e.g. ``{"follower.type": "centralized"}``);
            each row then gets ``joint_error``, ``task_error``, ``nullspace_error``.
        fixed: Overrides applied to every point (the ``--set`` of the sweep).
        progress: ``True`` for a bar on stderr, ``False`` for none, or a stream.
        keep_trajectories: Also write each run's ``trajectory.csv``.
        validate: Build every point's scenario first, so a bad value fails before any run.
        carry_inputs: Tasks carry the bytes of the files they read (for workers without
            this machine's files). Default: with ``scheduler`` only; pass ``True`` for an
            ``executor`` whose workers run elsewhere.

    Returns:
        A :class:`SweepResult`; ``out/results.csv`` is written when ``out`` is given.

    Raises:
        ConfigError: A bad grid or point (before any run).
        ClusterError: The cluster cannot be used (:func:`pinfollow.batch.cluster.connect`).
        KeyboardInterrupt: Ctrl-C or SIGTERM; ``results.csv`` then lists the finished runs.
    """
    grid = parse_grid(grid)
    fixed = dict(fixed or {})
    points = [{**fixed, **p} for p in expand_grid(grid)]
    result = run_points(
        config,
        points,
        executor=executor,
        jobs=jobs,
        scheduler=scheduler,
        cluster_timeout=cluster_timeout,
        out=out,
        base_dir=base_dir,
        reference=reference,
        reference_base=fixed,
        progress=progress,
        keep_trajectories=keep_trajectories,
        validate=validate,
        columns=[*fixed, *grid],
        carry_inputs=carry_inputs,
    )
    result.grid = grid
    return result


@dataclass
class _Job:
    """A run to do: its row, its task, where its record goes."""

    index: int
    spec: RunSpec
    run_dir: Path | None
    point: dict[str, Any]


def run_points(
    config: str | os.PathLike[str] | Mapping[str, Any],
    points: Sequence[Mapping[str, Any]],
    *,
    executor: cf.Executor | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    cluster_timeout: float = DEFAULT_CLUSTER_TIMEOUT,
    out: str | os.PathLike[str] | None = None,
    base_dir: str | os.PathLike[str] | None = None,
    reference: Mapping[str, Any] | None = None,
    reference_base: Mapping[str, Any] | None = None,
    progress: bool | Any = True,
    keep_trajectories: bool = False,
    validate: bool = True,
    columns: Sequence[str] | None = None,
    carry_inputs: bool | None = None,
) -> SweepResult:
    """Run a list of override mappings (the engine of :func:`run_sweep`; same arguments).

    Args:
        config: A config file or mapping.
        points: One override mapping per run.
        executor: See :func:`run_sweep`.
        jobs: See :func:`run_sweep`.
        scheduler: See :func:`run_sweep`.
        cluster_timeout: See :func:`run_sweep`.
        out: See :func:`run_sweep`.
        base_dir: See :func:`run_sweep`.
        reference: Overrides of the reference run, applied over ``reference_base``.
        reference_base: Overrides shared by the reference and every point.
        progress: See :func:`run_sweep`.
        keep_trajectories: See :func:`run_sweep`.
        validate: See :func:`run_sweep`.
        columns: Override keys shown in ``results.csv`` (default: the keys of the points).
        carry_inputs: See :func:`run_sweep`.
    """
    from ...config import apply_overrides, build_scenario
    from ...sim.loop import simulate

    cfg, base = read_config_source(config, base_dir)
    file = None if isinstance(config, Mapping) else str(resolve_config(config))
    points = [dict(p) for p in points]
    if validate:
        validate_points(cfg, base, points, file)
    travels = carry_inputs if carry_inputs is not None else scheduler is not None
    reader = InputReader(keep_data=travels)
    env = environment()
    ref_traj = None
    ref_key: dict[str, Any] | None = None
    if reference is not None:
        ref_cfg = apply_overrides(cfg, {**(reference_base or {}), **reference}, file=file)
        ref_traj = simulate(build_scenario(ref_cfg, base_dir=base, source=file))
        ref_inputs = reader.inputs(find_inputs(ref_cfg, base, file, reader.modules)).digests()
        ref_key = {"overrides": dict(reference), "inputs": ref_inputs}
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        sweep_stale_in(out_dir / RUNS)  # staging folders of killed sweeps, once for all runs
    result = SweepResult(grid={})
    start = time.perf_counter()
    bar = None
    if progress:
        bar = Progress(len(points), stream=None if progress is True else progress)
    rows: list[dict[str, Any]] = [{} for _ in points]
    finished = [False] * len(points)
    keys = (
        list(columns) if columns is not None else list(dict.fromkeys(k for p in points for k in p))
    )

    def finish(job: _Job, outcome: RunOutput | BaseException) -> None:
        if isinstance(outcome, BaseException):
            rows[job.index] = {**rows[job.index], "status": "error", "error": _reason(outcome)}
        else:
            if job.run_dir is not None:
                _record(job.run_dir, job.point, outcome, job.spec.run)
            rows[job.index] = {**rows[job.index], **outcome.metrics}
        finished[job.index] = True
        result.ran += 1
        if bar:
            bar.update(failed=rows[job.index]["status"] == "error")

    todo: list[_Job] = []
    try:
        for i, point in enumerate(points):
            try:
                cfg_point = apply_overrides(cfg, point, file=file)
            except PinfollowError as exc:  # only without validation: this point fails
                rows[i] = {"run": "", "status": "error", **point, "error": _reason(exc)}
                finished[i] = True
                result.ran += 1
                continue
            refs = find_inputs(cfg_point, base, file, reader.modules)
            run = RunConfig(cfg_point, base, reader.inputs(refs))
            rid = run_id(cfg, {"point": point, "reference": ref_key}, run.inputs.digests(), env)
            run_dir = out_dir / RUNS / rid if out_dir is not None else None
            rows[i] = {"run": rid, "status": "done", **point}
            done = _read_done(run_dir)
            if done is not None:
                rows[i].update(done)
                finished[i] = True
                result.skipped += 1
                if bar:
                    bar.update(skipped=True)
                continue
            spec = RunSpec(run, ref_traj, keep_trajectories, env if travels else None)
            todo.append(_Job(i, spec, run_dir, dict(point)))
        if todo and executor is not None:
            _submit_all(executor, todo, finish)
        elif todo:
            first = replace(todo[0].spec, reference=None)
            with make_executor(
                jobs,
                scheduler,
                warm_up=functools.partial(warm_up, first),
                timeout=cluster_timeout,
            ) as own:
                _submit_all(own, todo, finish)
    except KeyboardInterrupt:
        for job in todo:  # a record put in place just before the interrupt is a finished run
            done = None if finished[job.index] else _read_done(job.run_dir)
            if done is not None:
                rows[job.index] = {**rows[job.index], **done}
                finished[job.index] = True
        done_rows = [r for r, f in zip(rows, finished, strict=True) if f]
        if out_dir is not None:
            write_results(out_dir / RESULTS, done_rows, keys)
            print(
                f"interrupted: {len(done_rows)} of {len(points)} runs finished "
                f"({result.ran} run now, {result.skipped} already done); "
                f"{out_dir / RESULTS} lists them; the same command runs the other "
                f"{len(points) - len(done_rows)}",
                file=sys.stderr,
            )
        elif progress:  # nothing was kept (no folder): nothing resumes; a caller says more
            print(
                f"interrupted: {len(done_rows)} of {len(points)} runs finished; without an "
                "output folder none of them was kept",
                file=sys.stderr,
            )
        raise
    result.rows = rows
    result.seconds = time.perf_counter() - start
    if out_dir is not None:
        write_results(out_dir / RESULTS, result.rows, keys)
    return result


def _submit_all(executor: cf.Executor, todo: Sequence[_Job], finish: Any) -> None:
    """Submit every job, then finish each as it completes; on any exception cancel the rest."""
    pending: dict[cf.Future, _Job] = {}
    try:
        for job in todo:
            future = executor.submit(run_one, job.spec)
            if future.done():
                finish(job, _outcome(future))
            else:
                pending[future] = job
        for future in cf.as_completed(list(pending)):
            finish(pending.pop(future), _outcome(future))
    except BaseException:
        for future in pending:
            future.cancel()
        raise


def _outcome(future: cf.Future) -> RunOutput | BaseException:
    if future.cancelled():
        return cf.CancelledError("the run was cancelled before it finished")
    exc = future.exception()
    return exc if exc is not None else future.result()


def _reason(exc: BaseException) -> str:
    text = str(exc) or repr(exc)
    return f"{type(exc).__name__}: {text}"


def _record(run_dir: Path, point: Mapping[str, Any], output: RunOutput, run: RunConfig) -> None:
    """Write a finished run's folder (:data:`pinfollow.sim.outputs.BATCH_RUN`), whole or not at all.

    ``config.yaml`` (the resolved config: ``pinfollow rerun`` runs it again bit for bit),
    ``overrides.json``, ``metrics.json`` and, with ``--keep-trajectories``,
    ``trajectory.csv`` go into a staging folder renamed to ``run_dir`` once complete, so
    a folder that holds ``metrics.json`` is a finished run.
    """
    config = output.config if output.config is not None else _resolved_config(run)
    with outputs.RunWriter(run_dir, outputs.BATCH_RUN, sweep=False) as writer:
        if output.trajectory is not None:
            writer.write_trajectory(output.trajectory)
        writer.write_overrides(point)
        writer.write_config(config)
        writer.write_metrics(output.metrics)


def _resolved_config(run: RunConfig) -> str:
    """``config.yaml`` of a run whose inputs travelled: resolved here, against this machine's files."""
    from ...config import build_scenario, dump_config

    return dump_config(build_scenario(run.config, base_dir=run.base_dir).config)


def _read_done(run_dir: Path | None) -> dict[str, float] | None:
    """The metrics of a finished run in ``run_dir``, or ``None`` (no run, or one to run again)."""
    if run_dir is None:
        return None
    path = run_dir / outputs.METRICS
    if not path.is_file() or incomplete_reason(run_dir) is not None:
        return None
    try:
        done = outputs.read_metrics(path)
    except PinfollowError:
        return None  # a damaged record is run again
    return done
