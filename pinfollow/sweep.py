"""Parameter sweeps: a Cartesian grid of config overrides, run on any Executor, resumable.

A grid is ``{dotted key: [values]}`` (the keys of ``--set``); each point of the product
is one run. A run is named by a hash of the config and its overrides and writes
``OUT/runs/<hash>/metrics.json`` atomically when it finishes, so a rerun skips what is
done. ``OUT/results.csv`` has one row per point: the overrides, then every metric.

Runs go to any :class:`concurrent.futures.Executor` (a process pool by default, so a
Dask ``Client.get_executor()`` works unchanged); with one job and no executor they run
in this process. Against a reference run (e.g. the centralized solution) each row also
gets ``joint_error``, ``task_error`` and ``nullspace_error`` (figs. 2–3).
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import functools
import hashlib
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError, PinfollowError
from .files import atomic_open, write_text

#: A grid: dotted config key → the values it takes.
Grid = dict[str, list[Any]]


def _split_top(text: str) -> list[str]:
    """Split at commas outside brackets and quotes (``[1, 2],3`` → ``["[1, 2]", "3"]``)."""
    parts, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        if ch == "," and depth == 0 and not quote:
            parts.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    parts.append("".join(cur))
    if depth != 0 or quote:
        raise ConfigError(f"--grid {text!r}: unbalanced brackets or quotes")
    return parts


def parse_grid(items: Sequence[str] | Mapping[str, Sequence[Any]]) -> Grid:
    """Parse ``--grid KEY=V1,V2,...`` items (or check a mapping) into a grid.

    Values are YAML (``0.5`` is a number, ``[1, 2]`` a list); commas inside brackets do
    not split.

    Raises:
        ConfigError: An item without ``=``, a malformed dotted key, an empty value, a key
            given twice, or a key with no values.
    """
    from .config.safe_yaml import yaml_value

    grid: Grid = {}
    if isinstance(items, Mapping):
        pairs = [(str(k), list(v) if isinstance(v, (list, tuple)) else v) for k, v in items.items()]
        for key, values in pairs:
            if not isinstance(values, list):
                raise ConfigError(f"grid key {key!r}: expected a list of values, got {values!r}")
            _check_key(key)
            if not values:
                raise ConfigError(f"grid key {key!r}: no values")
            grid[key] = values
        return grid
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--grid expects KEY=V1,V2,...; got {item!r} (no '=')")
        key, _, text = item.partition("=")
        key = key.strip()
        _check_key(key)
        if key in grid:
            raise ConfigError(f"--grid key {key!r} given twice; list all its values in one --grid")
        if not text.strip():
            raise ConfigError(f"--grid {key}: no values after '='")
        values = []
        for part in _split_top(text):
            if not part.strip():
                raise ConfigError(f"--grid {key}: empty value in {text!r}")
            values.append(yaml_value(part, key=key, flag="--grid"))
        grid[key] = values
    return grid


def _check_key(key: str) -> None:
    parts = key.split(".")
    if not key or not all(p.strip() for p in parts) or any(" " in p for p in parts):
        raise ConfigError(f"grid: not a dotted config key: {key!r} (e.g. follower.alpha)")


def expand_grid(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """The Cartesian product of a grid, last key fastest: a list of override mappings."""
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]


def run_id(config: Mapping[str, Any], overrides: Mapping[str, Any]) -> str:
    """A stable name of one run (16 hex digits).

    It hashes the config, its overrides and the code (:func:`code_fingerprint`), so a
    resumed sweep reuses only the runs the same pinfollow computed.
    """
    blob = json.dumps(
        {"config": config, "overrides": overrides, "code": code_fingerprint()},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A hash of pinfollow's own source files: it changes whenever the code does."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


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


def reference_errors(traj: Any, reference: Any, scenario: Any) -> dict[str, float]:
    """Errors against a reference run [rad or m]: joint, task and null-space (figs. 2–3).

    ``nullspace_error`` = (1/T)∫‖N (q − q_ref)‖ dt with ``N = I − J⁺J`` the unweighted
    projector onto the null space of the task at ``q_ref`` (the part of the joint error
    that does not change the hand position; for the 1-D model ``|Δq_L − Δq_F|/√2``).
    """
    from .kinematics import TaskKinematics
    from .metrics import joint_error, task_error

    kin = TaskKinematics(scenario.robot.model, scenario.partition, scenario.task)
    act = scenario.partition.active_idx
    dq = (traj.q - reference.q)[:-1]
    total = 0.0
    for k in range(dq.shape[0]):
        _, J = kin.evaluate(reference.q[k])
        d = dq[k, act]
        total += float(np.linalg.norm(d - np.linalg.pinv(J) @ (J @ d)))
    return {
        "joint_error": joint_error(traj, reference),
        "task_error": task_error(traj, reference),
        "nullspace_error": total / max(dq.shape[0], 1),
    }


def run_one(spec: RunSpec) -> dict[str, float]:
    """Build, simulate and measure one run; write its metrics atomically (the worker).

    Returns:
        The metrics (the paper's, plus the reference errors when a reference is given).
    """
    from .config import apply_overrides, build_scenario
    from .loop import simulate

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


class Progress:
    """A one-line progress bar on a stream (stderr): ``[####....] 6/16 runs, 2 skipped``."""

    def __init__(self, total: int, stream: Any = None, width: int = 30, label: str = "runs"):
        self.total, self.width, self.label = total, width, label
        self.stream = sys.stderr if stream is None else stream
        self.done = self.skipped = self.failed = 0
        self.start = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1.0

    def update(self, skipped: bool = False, failed: bool = False) -> None:
        """Count one finished (or skipped, or failed) run and redraw."""
        self.done += 1
        self.skipped += skipped
        self.failed += failed
        now = time.perf_counter()
        if self._tty or self.done == self.total or now - self._last > 5.0:
            self._last = now
            self.draw()

    def draw(self) -> None:
        """Write the bar (a carriage return on a terminal, a line otherwise)."""
        n = self.total or 1
        filled = int(self.width * self.done / n)
        bar = "#" * filled + "." * (self.width - filled)
        extra = f", {self.skipped} skipped" if self.skipped else ""
        extra += f", {self.failed} failed" if self.failed else ""
        text = (
            f"[{bar}] {self.done}/{self.total} {self.label}{extra}, "
            f"{time.perf_counter() - self.start:.1f} s"
        )
        end = "" if self._tty and self.done < self.total else "\n"
        self.stream.write(("\r" if self._tty else "") + text + end)
        self.stream.flush()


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
    """A config file or mapping → (the mapping, the folder its relative paths resolve against)."""
    from .config import read_yaml

    if isinstance(config, Mapping):
        return dict(config), str(Path(base_dir) if base_dir is not None else Path.cwd())
    path = Path(config)
    return read_yaml(path), str(path.resolve().parent)


def validate_points(
    cfg: Mapping[str, Any], base_dir: str, points: Iterable[Mapping[str, Any]], file: str | None
) -> None:
    """Build the scenario of every point before running any (config errors first).

    Raises:
        ConfigError: A point's overrides make an invalid config; the message names the point.
    """
    from .config import apply_overrides, build_scenario

    for point in points:
        try:
            build_scenario(apply_overrides(cfg, point, file=file), base_dir=base_dir, source=file)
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
    file = None if isinstance(config, Mapping) else str(config)
    points = [dict(p) for p in points]
    if validate:
        validate_points(cfg, base, points, file)
    ref_traj = None
    if reference is not None:
        from .config import apply_overrides, build_scenario
        from .loop import simulate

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
            rid = run_id(cfg, {"point": point, "reference": ref_key})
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
                cfg, base, point, str(run_dir) if run_dir else None, ref_traj, keep_trajectories
            )
            if executor is None:
                rows[i] = _finish(base_row, _call(run_one, spec))
                result.ran += 1
                if bar:
                    bar.update(failed=rows[i]["status"] == "error")
            else:
                pending[executor.submit(run_one, spec)] = i
                rows[i] = base_row
        for fut in cf.as_completed(pending):
            i = pending[fut]
            exc = fut.exception()
            rows[i] = _finish(rows[i], exc if exc is not None else fut.result())
            result.ran += 1
            if bar:
                bar.update(failed=rows[i]["status"] == "error")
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
    cfg: Mapping[str, Any], base: Path | None, point: Mapping[str, Any], file: str | None
) -> None:
    """Run one step of a point in this process, before the pool forks its workers.

    Workers forked from this process then start with the compiled kernels loaded (each
    would otherwise load them itself, ~0.3 s).
    """
    from .config import apply_overrides, build_scenario
    from .loop import simulate

    try:
        one = apply_overrides(cfg, {**point}, file=file)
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


def write_results(path: Path, rows: Sequence[Mapping[str, Any]], keys: Sequence[str] = ()) -> Path:
    """Write ``results.csv``: ``run``, ``status``, the override ``keys``, metrics, ``error``.

    Metric columns are sorted by name; ``error`` (a failed run's message) comes last.
    """
    fixed = ["run", "status", *keys]
    metric_cols = sorted({c for r in rows for c in r if c not in fixed and c != "error"})
    columns = fixed + metric_cols + (["error"] if any("error" in r for r in rows) else [])
    with atomic_open(path, newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row.get(c, "")) for c in columns])
    return path


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return str(value)


def plot_sweep(
    result: SweepResult, path: str | os.PathLike[str], metric: str = "distance_error"
) -> Path | None:
    """A line plot (one grid key) or a heatmap (two keys) of ``metric``; ``None`` otherwise."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(result.grid)
    if len(keys) not in (1, 2):
        return None
    ok = [r for r in result.rows if r["status"] == "done" and metric in r]
    if not ok:
        return None
    path = Path(path)
    if len(keys) == 1:
        (k,) = keys
        values = result.grid[k]
        ys = [next((r[metric] for r in ok if r[k] == v), np.nan) for v in values]
        fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
        numeric = all(isinstance(v, (int, float)) for v in values)
        xs = values if numeric else list(range(len(values)))
        ax.plot(xs, ys, "o-")
        if not numeric:
            ax.set_xticks(xs, [str(v) for v in values])
        ax.set_xlabel(k)
        ax.set_ylabel(metric)
    else:
        k1, k2 = keys
        v1, v2 = result.grid[k1], result.grid[k2]
        Z = np.full((len(v1), len(v2)), np.nan)
        for r in ok:
            Z[v1.index(r[k1]), v2.index(r[k2])] = r[metric]
        fig, ax = plt.subplots(figsize=(6.5, 5), constrained_layout=True)
        im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(v2)), [str(v) for v in v2])
        ax.set_yticks(range(len(v1)), [str(v) for v in v1])
        ax.set_xlabel(k2)
        ax.set_ylabel(k1)
        fig.colorbar(im, ax=ax, label=metric)
        for i in range(len(v1)):
            for j in range(len(v2)):
                if np.isfinite(Z[i, j]):
                    ax.text(j, i, f"{Z[i, j]:.3g}", ha="center", va="center", fontsize=7, color="w")
    ax.set_title(f"{metric} over the grid")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def mismatch_table(values: Sequence[float], errors: np.ndarray) -> str:
    """Text of a leader-vs-follower assumption heatmap (figs. 2 and 3c).

    Args:
        values: The assumed values (rows: the leader's, columns: the follower's).
        errors: The error of each pair, shape (len(values), len(values)).
    """
    lines = ["mismatch joint error (rows: leader w_F, columns: follower w_F):"]
    lines.append("        " + "".join(f"{v:8g}" for v in values))
    lines += [f"{v:8g}" + "".join(f"{z:8.4f}" for z in errors[i]) for i, v in enumerate(values)]
    spread = np.nanmax(errors, axis=0) - np.nanmin(errors, axis=0)
    lines.append(
        f"range over the leader's assumption, by follower w_F: {np.round(spread, 4).tolist()}"
    )
    return "\n".join(lines)


def mismatch_matrix(
    rows: Iterable[Mapping[str, Any]],
    values: Sequence[float],
    leader_key: str,
    follower_key: str,
    metric: str = "joint_error",
) -> np.ndarray:
    """``metric`` of each (leader's, follower's) assumption of a sweep, as a square array.

    Row i is the leader's ``values[i]``, column j the follower's ``values[j]``; pairs the
    sweep did not run are NaN.
    """
    errors = np.full((len(values), len(values)), np.nan)
    for r in rows:
        errors[values.index(r[leader_key]), values.index(r[follower_key])] = r[metric]
    return errors


def plot_mismatch(ax: Any, values: Sequence[float], errors: np.ndarray, *, title: str,
                  what: str = "w_F", norm: Any = None) -> Any:  # fmt: skip
    """Draw a leader-vs-follower assumption heatmap (figs. 2 and 3c) on a matplotlib axis."""
    im = ax.imshow(errors, origin="lower", cmap="viridis", norm=norm)
    ticks = [f"{v:g}" for v in values]
    ax.set_xticks(range(len(values)), ticks)
    ax.set_yticks(range(len(values)), ticks)
    ax.set_xlabel(f"{what} assumed by the follower")
    ax.set_ylabel(f"{what} assumed by the leader")
    ax.set_title(title)
    for i in range(len(values)):
        for j in range(len(values)):
            ax.text(j, i, f"{errors[i, j]:.3f}", ha="center", va="center", fontsize=7, color="w")
    ax.figure.colorbar(im, ax=ax)
    return im
