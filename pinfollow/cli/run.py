"""``pinfollow run [CONFIG] [--out DIR] [--set KEY=VALUE ...]``: one headless run and its outputs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..sim import outputs
from .common import add_debug, add_overrides, config_path, positive_number

if TYPE_CHECKING:
    from ..sim.scenario import Scenario
    from ..sim.trajectory import Trajectory


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``run`` to the subcommands of ``pinfollow``."""
    run = sub.add_parser("run", help="run one scenario headless and write its outputs")
    run.add_argument(
        "config",
        nargs="?",
        help="YAML config, or a bundled config's name (default: human_prosthetic_elbow)",
    )
    run.add_argument("--out", help="output folder (default: runs/<config name>)")
    add_overrides(run, help="override a config key by dotted path, e.g. --set follower.alpha=20")
    run.add_argument("--no-plot", action="store_true", help="skip trajectory.png")
    run.add_argument(
        "--jit",
        action="store_true",
        help="use the compiled kernels (numba, the [fast] extra): pays for a long run only",
    )
    add_view_options(run)
    run.add_argument(
        "--view", action="store_true", help="watch the run in the browser as it computes [viz]"
    )
    add_debug(run)
    run.set_defaults(handler=cmd_run)


def add_view_options(p: argparse.ArgumentParser) -> None:
    """``--speed`` and ``--open`` of the viewer (``run --view``, ``view``)."""
    p.add_argument(
        "--speed",
        type=positive_number,
        default=1.0,
        metavar="S",
        help="run seconds shown per second in the viewer (default 1: real time)",
    )
    p.add_argument("--open", action="store_true", help="open the viewer in a web browser")


def write_partial(writer: outputs.RunWriter, exc: BaseException) -> bool:
    """After a run failed halfway: write the rows it computed and where it stopped, and say so.

    :meth:`~pinfollow.sim.outputs.RunWriter.write_failed` writes the files; the folder is
    then marked incomplete when the exception leaves the writer's block. Returns ``False``
    when the exception carries no partial trajectory.
    """
    partial = getattr(exc, "partial_trajectory", None)
    if partial is None:
        return False
    writer.write_failed(partial)
    out = writer.path
    print(
        f"run stopped at step {partial.info['stopped_at_step']} "
        f"(t = {partial.info['stopped_at_time']:g} s): {partial.info['error']}; "
        f"wrote the {len(partial)} steps before it to {out}/{outputs.TRAJECTORY} and "
        f"status 'failed' to {out}/{outputs.METRICS} (the folder is marked {outputs.INCOMPLETE})",
        file=sys.stderr,
    )
    return True


def _report_safety(traj, metrics: dict) -> None:  # noqa: ANN001
    """Print what the guard saw: faults, saturation, near-singular time and a stall."""
    from ..sim.conditioning import stall_message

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

    The folder is written as one unit (:class:`~pinfollow.sim.outputs.RunWriter`): it holds
    the new run once complete, or the steps done marked incomplete when the run failed.
    """
    from ..config import dump_config, load_config
    from ..fast import kernels

    kernels.use_compiled(args.jit)  # a single run: the plain path unless asked
    path = config_path(args.config)
    out = Path(args.out) if args.out else Path("runs") / path.stem
    outputs.check_out(out)
    scenario = load_config(path, args.overrides, with_visuals=args.view)
    run_into(out, scenario, dump_config(scenario.config), path, args)
    return 0


def run_into(
    out: Path, scenario: Scenario, config_text: str, path: Path, args: argparse.Namespace
) -> tuple[Trajectory, dict]:
    """Simulate ``scenario`` into the run folder ``out`` and print the summary (``run``, ``rerun``).

    ``args`` holds ``view``, ``speed``, ``open`` and ``no_plot``. The folder is written as
    one unit (:class:`~pinfollow.sim.outputs.RunWriter`).

    Returns:
        The trajectory and its metrics.
    """
    from ..sim.loop import simulate

    with outputs.RunWriter(out, outputs.RUN) as writer:
        writer.write_config(config_text)
        try:
            if args.view:
                from ..viz import live_viewer

                with live_viewer(scenario, speed=args.speed, open_browser=args.open) as on_step:
                    traj = simulate(scenario, on_step=on_step)
            else:
                traj = simulate(scenario)
        except BaseException as exc:
            write_partial(writer, exc)
            raise
        metrics = traj.metrics()
        if scenario.out_of_reach:
            metrics["targets_out_of_reach"] = float(len(scenario.out_of_reach))
        write_run(writer, scenario, traj, metrics, path, plot=not args.no_plot)
    _report_run(scenario, traj, metrics, path)
    print(
        f"wrote {out}/{outputs.TRAJECTORY}, {outputs.METRICS}, {outputs.CONFIG}"
        + ("" if args.no_plot else f", {outputs.PLOT}")
    )
    return traj, metrics


def write_run(
    writer: outputs.RunWriter,
    scenario: Scenario,
    traj: Trajectory,
    metrics: dict,
    path: Path,
    plot: bool,
) -> None:
    """trajectory.csv, metrics.json and (with ``plot``) trajectory.png into the run folder."""
    writer.write_trajectory(traj)
    writer.write_metrics(metrics)
    if plot:
        writer.write_plot(
            traj,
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
