"""The ``pinfollow`` command line: run, check, configs, models, view, sweep, experiment.

A ``CONFIG`` argument is a YAML file or the name of a bundled config
(:func:`pinfollow.bundled.resolve_config`). ``run``, ``check`` and ``view`` take the plain
path of the control tick, the other commands the compiled one when numba is installed
(:mod:`pinfollow.kernels`). Any user error (bad config, unknown name, unreadable URDF)
exits with status 2 and a one-paragraph message on stderr, no traceback (``--debug``
shows it).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from .bridge import cli as bridge_cli
from .errors import OutputError, PinfollowError
from .files import write_json, write_text
from .runfolder import INCOMPLETE, RunFolder, check_writable_folder
from .scheduler_options import add_scheduler_options
from .signals import Terminated, terminate_as_interrupt

if TYPE_CHECKING:
    from .scenario import Scenario
    from .trajectory import Trajectory

EXIT_USER_ERROR = 2
#: The files of a run folder (``pinfollow run --out``); a folder holding others is not replaced.
RUN_FILES = ("config.yaml", "trajectory.csv", "metrics.json", "trajectory.png")


def positive_number(text: str) -> float:
    """An argparse type: a positive finite number (NaN, 0, negative and inf refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not 0 < value < math.inf:
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return value


def _add_common(p: argparse.ArgumentParser) -> None:
    # SUPPRESS: a subcommand's unset --debug must not reset `pinfollow --debug COMMAND`
    p.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks of errors"
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``pinfollow``."""
    parser = argparse.ArgumentParser(
        prog="pinfollow",
        description="Intent-aware leader-follower control of redundant chains (ICRA 2021).",
    )
    _add_common(parser)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run one scenario headless and write its outputs")
    run.add_argument(
        "config",
        nargs="?",
        help="YAML config, or a bundled config's name (default: human_prosthetic_elbow)",
    )
    run.add_argument("--out", help="output folder (default: runs/<config name>)")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key by dotted path, e.g. --set follower.alpha=20",
    )
    run.add_argument("--no-plot", action="store_true", help="skip trajectory.png")
    run.add_argument(
        "--jit",
        action="store_true",
        help="use the compiled kernels (numba, the [fast] extra): pays for a long run only",
    )
    _add_view_options(run)
    run.add_argument(
        "--view", action="store_true", help="watch the run in the browser as it computes [viz]"
    )
    _add_common(run)

    check = sub.add_parser("check", help="validate a config and its model without running")
    check.add_argument("config", help="YAML config, or a bundled config's name")
    check.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    _add_common(check)

    models = sub.add_parser("models", help="list the models a config can name as model.urdf")
    _add_common(models)

    configs = sub.add_parser("configs", help="list the bundled configs, runnable by name")
    configs.add_argument(
        "name",
        nargs="?",
        help="print this bundled config's YAML (to start your own: pinfollow configs NAME > my.yaml)",
    )
    _add_common(configs)

    view = sub.add_parser("view", help="replay a saved run in the browser [viz]")
    view.add_argument("run_dir", help="a folder written by 'pinfollow run --out'")
    view.add_argument("--html", metavar="FILE", help="write a self-contained HTML page instead")
    _add_view_options(view)
    _add_common(view)
    _add_sweep(sub)
    _add_experiment(sub)
    from .fit.cli import add_parser as add_fit

    add_fit(sub)
    bridge_cli.add_parser(sub)
    return parser


def _add_view_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--speed",
        type=positive_number,
        default=1.0,
        metavar="S",
        help="run seconds shown per second in the viewer (default 1: real time)",
    )
    p.add_argument("--open", action="store_true", help="open the viewer in a web browser")


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    sweep = sub.add_parser("sweep", help="run the Cartesian product of config overrides")
    sweep.add_argument("config", help="YAML config, or a bundled config's name")
    sweep.add_argument(
        "--grid",
        action="append",
        default=[],
        required=True,
        metavar="KEY=V1,V2,...",
        help="a config key and its values (repeat for a product), e.g. follower.alpha=10,20,40",
    )
    sweep.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    sweep.add_argument(
        "--reference",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="overrides of a reference run: adds joint_error, task_error, nullspace_error",
    )
    sweep.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel runs")
    add_scheduler_options(sweep)
    sweep.add_argument("--out", required=True, help="output folder (results.csv, runs/)")
    sweep.add_argument("--metric", help="metric of the plot (default: distance_error)")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_common(sweep)


def _add_experiment(sub: argparse._SubParsersAction) -> None:
    exp = sub.add_parser(
        "experiment", help="the paper's protocol (fig. 5): conditions x simulated participants"
    )
    exp.add_argument("config", help="YAML config with leader.type: simulated-human")
    exp.add_argument("--participants", type=int, default=10, help="participants (default 10)")
    exp.add_argument("--seed", type=int, default=0, help="seed of the participants (default 0)")
    exp.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    exp.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel runs")
    add_scheduler_options(exp)
    exp.add_argument("--out", required=True, help="output folder")
    exp.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_common(exp)


def _config_path(arg: str | None) -> Path:
    """The config file of an argument: a path, a bundled config's name, or the default."""
    from .bundled import default_config, resolve_config

    return resolve_config(arg) if arg else default_config()


def write_partial(folder: RunFolder, exc: BaseException) -> bool:
    """After a run failed halfway: write the rows it computed and where it stopped.

    ``trajectory.csv`` gets the steps recorded before the failure, ``metrics.json`` the
    metrics of those steps (when there are at least two) with ``status: "failed"``,
    ``stopped_at_step``, ``stopped_at_time`` [s] and ``error``. The folder is then marked
    incomplete by :class:`~pinfollow.runfolder.RunFolder`. Returns ``False`` when the
    exception carries no partial trajectory.
    """
    partial = getattr(exc, "partial_trajectory", None)
    if partial is None:
        return False
    partial.write_csv(folder.file("trajectory.csv"))
    metrics: dict = partial.metrics() if len(partial) >= 2 else {}
    for key in ("status", "stopped_at_step", "stopped_at_time", "error"):
        metrics[key] = partial.info[key]
    write_json(folder.file("metrics.json"), metrics)
    out = folder.path
    print(
        f"run stopped at step {partial.info['stopped_at_step']} "
        f"(t = {partial.info['stopped_at_time']:g} s): {partial.info['error']}; "
        f"wrote the {len(partial)} steps before it to {out}/trajectory.csv and "
        f"status 'failed' to {out}/metrics.json (the folder is marked {INCOMPLETE})",
        file=sys.stderr,
    )
    return True


def _report_safety(traj, metrics: dict) -> None:  # noqa: ANN001
    """Print what the guard saw: faults, saturation, near-singular time and a stall."""
    from .conditioning import stall_message

    summary = traj.info.get("guard")
    if summary:
        faults = {k: summary[k] for k in ("q", "xdot", "dt", "dropped xdot", "command")}
        faulty = ", ".join(f"{k} {v}" for k, v in faults.items() if v) or "none"
        print(
            f"  safety: {summary['saturated']} saturated step(s); faulty ticks: {faulty}; "
            f"near-singular leader {metrics.get('time_near_leader_singularity', 0.0):.3g} s, "
            f"task {metrics.get('time_near_task_singularity', 0.0):.3g} s"
        )
    capped = traj.info.get("leader_speed_capped")
    if capped:
        print(f"  leader: held to its joints' velocity limits at {capped} step(s)")
    message = stall_message(metrics)
    if message:
        print(f"warning: {message}")


def cmd_run(args: argparse.Namespace) -> int:
    """``pinfollow run``: simulate, then write trajectory.csv, metrics.json, config.yaml, trajectory.png.

    The folder is written as one unit (:class:`~pinfollow.runfolder.RunFolder`): it holds
    the new run once complete, or the steps done marked incomplete when the run failed.
    """
    from . import kernels
    from .config import dump_config, load_config
    from .loop import simulate

    kernels.use_compiled(args.jit)  # a single run: the plain path unless asked
    path = _config_path(args.config)
    out = Path(args.out) if args.out else Path("runs") / path.stem
    check_writable_folder(out, "--out", RUN_FILES)
    scenario = load_config(path, args.overrides, with_visuals=args.view)
    try:
        with RunFolder(out, key="--out", replaces=RUN_FILES) as folder:
            write_text(folder.file("config.yaml"), dump_config(scenario.config))
            try:
                if args.view:
                    from .viz import live_viewer

                    with live_viewer(scenario, speed=args.speed, open_browser=args.open) as on_step:
                        traj = simulate(scenario, on_step=on_step)
                else:
                    traj = simulate(scenario)
            except BaseException as exc:
                write_partial(folder, exc)
                raise
            metrics = traj.metrics()
            if scenario.out_of_reach:
                metrics["targets_out_of_reach"] = float(len(scenario.out_of_reach))
            _write_outputs(folder, scenario, traj, metrics, path, plot=not args.no_plot)
    except OutputError as exc:
        if exc.path == out or exc.key is not None:
            raise
        raise OutputError(f"{exc.path.name} {exc.problem}", out, "--out") from None
    _report_run(scenario, traj, metrics, path)
    print(
        f"wrote {out}/trajectory.csv, metrics.json, config.yaml"
        + ("" if args.no_plot else ", trajectory.png")
    )
    return 0


def _write_outputs(
    folder: RunFolder,
    scenario: Scenario,
    traj: Trajectory,
    metrics: dict,
    path: Path,
    plot: bool,
) -> None:
    """trajectory.csv, metrics.json and (with ``plot``) trajectory.png into the run folder."""
    traj.write_csv(folder.file("trajectory.csv"))
    write_json(folder.file("metrics.json"), metrics)
    if plot:
        from .plotting import plot_trajectory  # matplotlib: only when a plot is drawn

        plot_trajectory(
            traj,
            folder.file("trajectory.png"),
            leader=scenario.partition.leader_names,
            follower=scenario.partition.follower_names,
            title=f"{scenario.config.get('name', path.stem)}: {scenario.config['follower']['type']}",
        )


def _report_run(scenario: Scenario, traj: Trajectory, metrics: dict, path: Path) -> None:
    """The run's summary on stdout: metrics, safety, targets out of reach."""
    print(
        f"{path}: {len(traj)} steps of {scenario.dt:g} s, follower {scenario.config['follower']['type']}"
    )
    rows = [
        (key, "") for key in ("final_error", "distance_error", "time_to_reach", "path_deviation")
    ]
    part = scenario.partition
    for role, names in (("leader", part.leader_names), ("follower", part.follower_names)):
        for name in names:  # a joint of several coordinates has one figure per coordinate
            for kind in ("mean_abs_q", "mean_abs_qdot"):
                own = f"{kind}.{name}"
                rows += [(k, role) for k in metrics if k == own or k.startswith(own + ".")]
    width = max(len(key) for key, _ in rows)
    for key, role in rows:
        print(f"  {key:{width}s} {metrics[key]:.6g}" + (f"  ({role})" if role else ""))
    _report_safety(traj, metrics)
    if scenario.out_of_reach:
        shown = ", ".join(str(i) for i in scenario.out_of_reach)
        print(
            f"warning: target(s) {shown} out of the chain's reach (see task.targets); the run "
            f"ended {metrics['final_error']:.4g} m from its last target"
        )


def cmd_check(args: argparse.Namespace) -> int:
    """``pinfollow check``: build the scenario (model, names, values) without running it."""
    from . import kernels
    from .config import load_config
    from .reach import reach_bound

    kernels.use_compiled(False)  # nothing is run: no kernel to load
    path = _config_path(args.config)
    s = load_config(path, args.overrides)
    model = s.robot.model
    print(f"{path}: valid")
    print(
        f"  model      {s.robot.urdf_path} (nq={model.nq}, nv={model.nv}, {model.njoints - 1} joints)"
    )
    print(f"  leader     {', '.join(s.partition.leader_names)}")
    print(f"  follower   {', '.join(s.partition.follower_names)} ({s.config['follower']['type']})")
    print(
        f"  task       frame {s.task.frame!r} on axes {', '.join(s.task.axes)}; {len(s.targets)} target(s)"
    )
    print(f"  run        {s.n_steps} steps of {s.dt:g} s")
    bound = reach_bound(
        model, s.task.frame_id, s.partition.leader_names + s.partition.follower_names, s.q0
    )
    if math.isfinite(bound.radius) and bound.first_joint is not None:
        far = ", ".join(str(i) for i in s.out_of_reach) or "none"
        print(
            f"  reach      frame {s.task.frame!r} within {bound.radius:.4g} m of joint "
            f"{bound.first_joint!r}; targets out of reach: {far}"
        )
    limits = s.controller.limits
    if limits is not None:
        shown = ", ".join(
            f"{n} [{lo:g}, {hi:g}] at {v:g}/s"
            for n, lo, hi, v in zip(
                limits.names, limits.lower, limits.upper, limits.velocity, strict=True
            )
        )
        print(f"  limits     {shown}; saturation {s.config['limits']['saturation']}")
    guard = s.config.get("guard")
    if guard and guard.get("enabled"):
        n = guard["max_consecutive_faults"]
        print(
            "  guard      "
            + ("the first faulty measurement raises" if n == 0 else f"rides out {n} faulty ticks")
            + f"; near-singular below sigma = {guard['singular_threshold']:g}"
        )
    return 0


def cmd_models(args: argparse.Namespace) -> int:
    """``pinfollow models``: the bundled and example-robot-data models, by name."""
    from .models import format_model_list, list_models

    print(format_model_list(list_models()))
    return 0


def cmd_configs(args: argparse.Namespace) -> int:
    """``pinfollow configs [NAME]``: the bundled configs with their descriptions, or one's YAML.

    A printed config names its model and data by name or by an absolute path, so a copy of
    it (``pinfollow configs ur5_base_leader > my.yaml``) runs from any folder.
    """
    from .config.catalog import bundled_configs, format_config_list, portable_text

    if args.name is None:
        print(format_config_list(bundled_configs()))
    else:
        print(portable_text(args.name), end="")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """``pinfollow view``: replay a run directory in the browser, or export it as HTML."""
    from . import kernels
    from .runfolder import check_complete
    from .viz import view_run

    kernels.use_compiled(False)  # a replay: no kernel to load

    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise PinfollowError(
            f"{run_dir}: not a folder (expected a run folder written by 'pinfollow run --out')"
        )
    check_complete(run_dir)
    if args.html is not None:
        from .files import check_writable_file

        check_writable_file(args.html, "--html")
    view_run(run_dir, html=args.html, speed=args.speed, open_browser=args.open)
    return 0


def _pairs(items: Sequence[str], flag: str) -> dict:
    """``KEY=VALUE`` strings → {dotted key: YAML value}."""
    from .config.safe_yaml import yaml_value
    from .errors import ConfigError

    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"{flag} expects KEY=VALUE, got {item!r}")
        key, _, text = item.partition("=")
        out[key.strip()] = yaml_value(text, key=key.strip(), flag=flag)
    return out


def cmd_sweep(args: argparse.Namespace) -> int:
    """``pinfollow sweep``: runs of a grid → results.csv, runs/<hash>/, sweep.png."""
    from .errors import ConfigError
    from .sweep import parse_grid, plot_sweep, run_sweep

    if args.jobs < 1:
        raise ConfigError(f"--jobs expects a positive integer, got {args.jobs}")
    grid = parse_grid(args.grid)
    reference = _pairs(args.reference, "--reference") if args.reference else None
    result = run_sweep(
        args.config,
        grid,
        jobs=args.jobs,
        scheduler=args.scheduler,
        cluster_timeout=args.cluster_timeout,
        out=args.out,
        reference=reference,
        fixed=_pairs(args.overrides, "--set"),
        progress=not args.no_progress,
    )
    metric = args.metric or ("joint_error" if reference else "distance_error")
    plot = plot_sweep(result, Path(args.out) / "sweep.png", metric)
    print(
        f"{len(result.rows)} runs ({result.ran} run now, {result.skipped} already done, "
        f"{len(result.failed)} failed) in {result.seconds:.1f} s {_where(args)}"
    )
    print(f"wrote {args.out}/results.csv" + (f", {plot.name}" if plot else ""))
    for row in result.failed:
        print(f"  failed {row['run']}: {row['error']}", file=sys.stderr)
    return 1 if result.failed else 0


def _where(args: argparse.Namespace) -> str:
    """Where the runs of a batch command went: ``with 2 job(s)`` or ``on tcp://...``."""
    return f"on {args.scheduler}" if args.scheduler else f"with {args.jobs} job(s)"


def cmd_experiment(args: argparse.Namespace) -> int:
    """``pinfollow experiment``: fig. 5 → metrics.csv, percent_of_hc.csv, fig5.png."""
    from .errors import ConfigError
    from .experiment import FIG5_METRICS, run_experiment

    if args.jobs < 1:
        raise ConfigError(f"--jobs expects a positive integer, got {args.jobs}")
    res = run_experiment(
        args.config,
        participants=args.participants,
        seed=args.seed,
        jobs=args.jobs,
        scheduler=args.scheduler,
        cluster_timeout=args.cluster_timeout,
        out=args.out,
        overrides=_pairs(args.overrides, "--set"),
        progress=not args.no_progress,
    )
    print(
        f"{len(res.rows)} runs ({len(res.participants)} participants, seed {args.seed}) "
        f"in {res.seconds:.1f} s {_where(args)}"
    )
    print("median % of HC:")
    med = res.median_percent()
    names = {m: m.replace("mean_abs_", "") for m in FIG5_METRICS}
    print("  " + "condition".ljust(10) + "".join(n.rjust(16) for n in names.values()))
    for cond, vals in med.items():
        print("  " + cond.ljust(10) + "".join(f"{vals[m]:16.1f}" for m in FIG5_METRICS))
    print(f"wrote {args.out}/metrics.csv, percent_of_hc.csv, fig5.png")
    return 0


def cmd_fit(args: argparse.Namespace) -> int:
    """``pinfollow fit``: see :mod:`pinfollow.fit.cli`."""
    from .fit.cli import cmd_fit as run

    return run(args)


COMMANDS = {
    "run": cmd_run,
    "check": cmd_check,
    "models": cmd_models,
    "configs": cmd_configs,
    "view": cmd_view,
    "sweep": cmd_sweep,
    "experiment": cmd_experiment,
    "fit": cmd_fit,
    **bridge_cli.COMMANDS,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pinfollow`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = bool(getattr(args, "debug", False))

    def show_warning(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        print(f"warning: {message}", file=sys.stderr)

    warnings.showwarning = show_warning
    from . import kernels

    jit = kernels.compiled_wanted()  # a command may switch it off (run, check, view)
    try:
        with terminate_as_interrupt():
            return COMMANDS[args.command](args)
    except PinfollowError as exc:
        if debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except Terminated:
        print("terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `pinfollow models | head`: the reader went away
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    finally:
        kernels.use_compiled(jit)  # as it was: main() may be called in a longer process


if __name__ == "__main__":
    raise SystemExit(main())
