"""``pinfollow sweep CONFIG --grid KEY=V1,V2,... --out DIR``: one run per point of a grid."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..batch.options import add_scheduler_options
from ..sim import outputs
from .common import (
    add_debug,
    add_jobs,
    add_keep_trajectories,
    add_overrides,
    jobs_of,
    parse_pairs,
    where,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``sweep`` to the subcommands of ``pinfollow``."""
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
    add_overrides(sweep)
    sweep.add_argument(
        "--reference",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="overrides of a reference run: adds joint_error, task_error, nullspace_error",
    )
    add_jobs(sweep)
    add_scheduler_options(sweep)
    sweep.add_argument("--out", required=True, help="output folder (results.csv, runs/)")
    add_keep_trajectories(sweep)
    sweep.add_argument("--metric", help="metric of the plot (default: distance_error)")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_debug(sweep)
    sweep.set_defaults(handler=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``pinfollow sweep``: runs of a grid → results.csv, runs/<hash>/, sweep.png."""
    from ..batch.sweep import parse_grid, plot_sweep, run_sweep

    jobs_of(args)
    grid = parse_grid(args.grid)
    reference = parse_pairs(args.reference, "--reference") if args.reference else None
    result = run_sweep(
        args.config,
        grid,
        jobs=args.jobs,
        scheduler=args.scheduler,
        cluster_timeout=args.cluster_timeout,
        out=args.out,
        reference=reference,
        fixed=parse_pairs(args.overrides, "--set"),
        progress=not args.no_progress,
        keep_trajectories=args.keep_trajectories,
    )
    metric = args.metric or ("joint_error" if reference else "distance_error")
    plot = plot_sweep(result, Path(args.out) / outputs.SWEEP_PLOT, metric)
    print(
        f"{len(result.rows)} runs ({result.ran} run now, {result.skipped} already done, "
        f"{len(result.failed)} failed) in {result.seconds:.1f} s {where(args)}"
    )
    print(f"wrote {args.out}/{outputs.RESULTS}" + (f", {plot.name}" if plot else ""))
    for row in result.failed:
        print(f"  failed {row['run']}: {row['error']}", file=sys.stderr)
    return 1 if result.failed else 0
