"""The ``pinfollow`` command line: ``run``, ``check`` and ``view``.

Any user error (bad config, unknown name, unreadable URDF) exits with status 2 and a
one-paragraph message on stderr, no traceback (``--debug`` shows it).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path

from .errors import PinfollowError

EXIT_USER_ERROR = 2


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
    run.add_argument("config", nargs="?", help="YAML config (default: the bundled default run)")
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
    _add_view_options(run)
    run.add_argument(
        "--view", action="store_true", help="watch the run in the browser as it computes [viz]"
    )
    _add_common(run)

    check = sub.add_parser("check", help="validate a config and its model without running")
    check.add_argument("config", help="YAML config")
    check.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    _add_common(check)

    models = sub.add_parser("models", help="list the models a config can name as model.urdf")
    _add_common(models)

    view = sub.add_parser("view", help="replay a saved run in the browser [viz]")
    view.add_argument("run_dir", help="a folder written by 'pinfollow run --out'")
    view.add_argument("--html", metavar="FILE", help="write a self-contained HTML page instead")
    _add_view_options(view)
    _add_common(view)
    return parser


def _add_view_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--speed", type=float, default=1.0, metavar="S",
        help="run seconds shown per second in the viewer (default 1: real time)",
    )
    p.add_argument("--open", action="store_true", help="open the viewer in a web browser")


def _config_path(arg: str | None) -> Path:
    from .config import DEFAULT_CONFIG

    return Path(arg) if arg else DEFAULT_CONFIG


def write_json(path: Path, data: dict) -> None:
    """Write JSON atomically (temporary file renamed into place)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        json.dump(data, fh, indent=2, sort_keys=False)
        fh.write("\n")
    os.replace(tmp, path)


def write_text(path: Path, text: str) -> None:
    """Write text atomically."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def cmd_run(args: argparse.Namespace) -> int:
    """``pinfollow run``: simulate, then write trajectory.csv, metrics.json, config.yaml, trajectory.png."""
    from .config import dump_config, load_config
    from .loop import simulate
    from .plotting import plot_trajectory

    path = _config_path(args.config)
    scenario = load_config(path, args.overrides, with_visuals=args.view)
    out = Path(args.out) if args.out else Path("runs") / path.stem
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "config.yaml", dump_config(scenario.config))
    if args.view:
        from .viz import live_viewer

        with live_viewer(scenario, speed=args.speed, open_browser=args.open) as on_step:
            traj = simulate(scenario, on_step=on_step)
    else:
        traj = simulate(scenario)
    traj.write_csv(out / "trajectory.csv")
    metrics = traj.metrics()
    write_json(out / "metrics.json", metrics)
    if not args.no_plot:
        plot_trajectory(
            traj,
            out / "trajectory.png",
            leader=scenario.partition.leader_names,
            follower=scenario.partition.follower_names,
            title=f"{scenario.config.get('name', path.stem)}: {scenario.config['follower']['type']}",
        )
    print(
        f"{path}: {len(traj)} steps of {scenario.dt:g} s, follower {scenario.config['follower']['type']}"
    )
    for key in ("final_error", "distance_error", "time_to_reach", "path_deviation"):
        print(f"  {key:16s} {metrics[key]:.6g}")
    for name in scenario.partition.leader_names:
        for key in (f"mean_abs_q.{name}", f"mean_abs_qdot.{name}"):
            if key in metrics:
                print(f"  {key:16s} {metrics[key]:.6g}")
    print(
        f"wrote {out}/trajectory.csv, metrics.json, config.yaml"
        + ("" if args.no_plot else ", trajectory.png")
    )
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    """``pinfollow check``: build the scenario (model, names, values) without running it."""
    from .config import load_config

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
    return 0


def cmd_models(args: argparse.Namespace) -> int:
    """``pinfollow models``: the bundled and example-robot-data models, by name."""
    from .models import format_model_list, list_models

    print(format_model_list(list_models()))
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """``pinfollow view``: replay a run directory in the browser, or export it as HTML."""
    from .viz import view_run

    view_run(args.run_dir, html=args.html, speed=args.speed, open_browser=args.open)
    return 0


COMMANDS = {"run": cmd_run, "check": cmd_check, "models": cmd_models, "view": cmd_view}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pinfollow`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = bool(getattr(args, "debug", False))

    def show_warning(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        print(f"warning: {message}", file=sys.stderr)

    warnings.showwarning = show_warning
    try:
        return COMMANDS[args.command](args)
    except PinfollowError as exc:
        if debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `pinfollow models | head`: the reader went away
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
