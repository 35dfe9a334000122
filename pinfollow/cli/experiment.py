"""``pinfollow experiment CONFIG --out DIR``: the paper's protocol (section V) with simulated participants."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ..batch.options import add_scheduler_options
from .common import (
    add_debug,
    add_jobs,
    add_keep_trajectories,
    add_overrides,
    config_path,
    jobs_of,
    parse_pairs,
    where,
)

if TYPE_CHECKING:
    from ..batch.experiment import ExperimentResult


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``experiment`` to the subcommands of ``pinfollow``."""
    exp = sub.add_parser(
        "experiment", help="the paper's protocol (fig. 5): conditions x simulated participants"
    )
    exp.add_argument(
        "config", nargs="?", help="YAML config with leader.type: simulated-human (not with --from)"
    )
    exp.add_argument(
        "--from",
        dest="sessions",
        metavar="DIR",
        help="analyse the recorded sessions under DIR (pinfollow study --out DIR) instead",
    )
    exp.add_argument("--participants", type=int, default=10, help="participants (default 10)")
    exp.add_argument("--seed", type=int, default=0, help="seed of the participants (default 0)")
    add_overrides(exp)
    add_jobs(exp)
    add_scheduler_options(exp)
    exp.add_argument("--out", help="output folder (default: runs/<config name>-experiment)")
    add_keep_trajectories(exp)
    exp.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_debug(exp)
    exp.set_defaults(handler=cmd_experiment)


def cmd_experiment(args: argparse.Namespace) -> int:
    """``pinfollow experiment``: fig. 5 → metrics.csv, percent_of_hc.csv, fig5.png."""
    from ..batch.experiment import run_experiment, sessions_experiment
    from ..errors import ConfigError

    if (args.config is None) == (args.sessions is None):
        raise ConfigError(
            "pinfollow experiment takes a CONFIG (simulated participants) or --from DIR "
            "(recorded sessions), not both"
            if args.config
            else "pinfollow experiment needs a CONFIG, or --from DIR of recorded sessions"
        )
    if args.out is None:  # like run's runs/<config name>
        name = Path(args.sessions).name if args.sessions else config_path(args.config).stem
        args.out = str(Path("runs") / f"{name}-experiment")
    if args.sessions is not None:
        res = sessions_experiment(args.sessions, args.out)
        who = sorted({r["participant"] for r in res.rows})
        print(f"{len(res.rows)} blocks of {len(who)} participant(s) under {args.sessions}")
        _print_medians(res)
        print(f"wrote {args.out}/metrics.csv, percent_of_hc.csv, fig5.png")
        return 0
    jobs_of(args)
    res = run_experiment(
        args.config,
        participants=args.participants,
        seed=args.seed,
        jobs=args.jobs,
        scheduler=args.scheduler,
        cluster_timeout=args.cluster_timeout,
        out=args.out,
        overrides=parse_pairs(args.overrides, "--set"),
        progress=not args.no_progress,
        keep_trajectories=args.keep_trajectories,
    )
    print(
        f"{len(res.rows)} runs ({len(res.participants)} participants, seed {args.seed}) "
        f"in {res.seconds:.1f} s {where(args)}"
    )
    _print_medians(res)
    print(f"wrote {args.out}/metrics.csv, percent_of_hc.csv, fig5.png")
    return 0


def _print_medians(res: ExperimentResult) -> None:
    """The median % of HC of each fig. 5 metric, by condition."""
    metrics = res.metrics
    print("median % of HC:")
    med = res.median_percent()
    names = {m: m.replace("mean_abs_", "") for m in metrics}
    print("  " + "condition".ljust(10) + "".join(n.rjust(16) for n in names.values()))
    for cond, vals in med.items():
        print("  " + cond.ljust(10) + "".join(f"{vals[m]:16.1f}" for m in metrics))
