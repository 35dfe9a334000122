"""``pinfollow fit CONFIG RUN_DIR... [--out DIR] [--jobs N] ...``: the command line of the fit."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..batch.options import add_scheduler_options
from ..errors import ConfigError, shown
from .common import add_debug, add_jobs, jobs_of


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``fit`` to the subcommands of ``pinfollow``."""
    p = sub.add_parser(
        "fit",
        help="identify a person's participant model from recordings, then tune the follower [fit]",
        description=(
            "Step 1: identify the simulated participant (leader.participant.*) from one "
            "person's run folders (at least HC and PC). Step 2: tune the follower for it on "
            "held-out targets. Writes DIR/personal.yaml, report.json, fit_trajectories.png, "
            "tradeoff.png."
        ),
    )
    p.add_argument("config", help="YAML config the personal config starts from")
    p.add_argument(
        "run_dirs", nargs="+", metavar="RUN_DIR", help="run folders (trajectory.csv + config.yaml)"
    )
    p.add_argument("--out", help="output folder (default: runs/fit_<config name>)")
    add_jobs(p, help="worker processes (1: in this process)")
    p.add_argument("--seed", type=int, help="seed of everything random (default: fit.seed or 0)")
    p.add_argument(
        "--objective",
        metavar="METRIC[+METRIC]",
        help="metric(s) step 2 minimises (default: mean_abs_q of the first leader joint, the hip)",
    )
    p.add_argument(
        "--margin",
        type=float,
        help="allowed excess of distance error and time to reach over the default follower's (default 0.1)",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=LOW:HIGH",
        help="also tune this config key within these bounds (repeat); KEY alone: default bounds",
    )
    p.add_argument(
        "--no-default-params",
        action="store_true",
        help="tune only the --param keys (default: also alpha, the follower's W, the posture gains)",
    )
    p.add_argument("--held-out", type=int, help="targets in each held-out set (default 12)")
    p.add_argument("--restarts", type=int, default=1, help="random restarts of step 1 (default 1)")
    p.add_argument("--generations", type=int, default=8, help="generations of step 2 (default 8)")
    p.add_argument(
        "--population", type=int, default=10, help="candidates per generation (default 10)"
    )
    p.add_argument(
        "--tune-seeds", type=int, default=2, help="noise seeds per tuning candidate (default 2)"
    )
    p.add_argument(
        "--test-seeds", type=int, default=3, help="noise seeds on the test targets (default 3)"
    )
    add_scheduler_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress on stderr")
    add_debug(p)
    p.set_defaults(handler=cmd_fit)
    return p


def cmd_fit(args: argparse.Namespace) -> int:
    """``pinfollow fit``: identify, tune, write the personal config and its report."""
    try:
        import scipy  # noqa: F401
    except ImportError:
        raise ConfigError(
            "pinfollow fit needs scipy (its optimisers): pip install 'pinfollow[fit]'"
        ) from None
    from ..fit.personalise import fit_person
    from ..fit.recording import check_fit_out, check_recordings
    from ..fit.report import write_outputs

    jobs_of(args)
    stem = Path(args.config).name.removesuffix(".yaml")
    out = Path(args.out) if args.out else Path("runs") / f"fit_{stem}"
    check_recordings(args.run_dirs)
    check_fit_out(out, args.run_dirs)  # before the fit: its results must have a place
    try:
        result = _fit(args, fit_person)
    except KeyboardInterrupt:
        print(
            f"fit interrupted: nothing was written to {out}; a fit does not resume, the same "
            "command starts it again from the beginning",
            file=sys.stderr,
        )
        raise
    written = write_outputs(result, out)
    _print_result(args, result, written)
    return 0


def _fit(args: argparse.Namespace, fit_person: Any) -> Any:
    """Run :func:`pinfollow.fit.personalise.fit_person` with the command's options."""
    return fit_person(
        args.config,
        args.run_dirs,
        jobs=args.jobs,
        seed=args.seed,
        objective=args.objective,
        margin=args.margin,
        params=args.param,
        defaults=not args.no_default_params,
        held_out=args.held_out,
        restarts=args.restarts,
        generations=args.generations,
        population=args.population,
        tune_seeds=args.tune_seeds,
        test_seeds=args.test_seeds,
        progress=not args.no_progress,
        scheduler=args.scheduler,
        cluster_timeout=args.cluster_timeout,
    )


def _print_result(args: argparse.Namespace, result: Any, written: list[Path]) -> None:
    """The summary of a finished fit on stdout."""
    ident, tuning = result.identification, result.tuning
    print(
        f"{args.config}: fitted {len(result.recordings)} recording(s) in "
        f"{result.seconds['total']:.1f} s "
        + (f"on {args.scheduler}" if args.scheduler else f"with {args.jobs} job(s)")
    )
    print("participant (95 % interval):")
    from ..fit.report import report_dict

    ci = report_dict(result)["uncertainty"]["ci95"]
    d, p = tuning.test["default"]["mean"], tuning.test["personal"]["mean"]
    tested = [*result.objective, "distance_error", "time_to_reach", "path_deviation"]
    width = table_width([*ident.values, *tuning.chosen, *tested])
    for key, value in ident.values.items():
        lo, hi = ci.get(key) or (float("nan"), float("nan"))
        print(f"  {shown(key, quoted=False):{width}s} {value:10.4g}   [{lo:.4g}, {hi:.4g}]")
    for f in result.free_runs:
        print(
            f"  free run {f['condition']:4s} mean |q - q_rec| {f['joint_error']:.4g} rad "
            f"(noise floor {f['noise_floor']:.4g})"
        )
    print("follower" + ("" if tuning.accepted else f" (default kept: {tuning.reason})") + ":")
    for key, value in tuning.chosen.items():
        default = tuning.default.get(key, float("nan"))
        print(f"  {shown(key, quoted=False):{width}s} {value:10.4g}   (default {default:.4g})")
    print(
        f"held-out test targets ({0 if tuning.test_targets is None else len(tuning.test_targets)}, "
        f"{len(tuning.test['default']['runs'])} noise seeds): default -> personal"
    )
    for key in tested:
        print(f"  {shown(key, quoted=False):{width}s} {d[key]:10.4g} -> {p[key]:.4g}")
    print("wrote " + ", ".join(str(w) for w in written))


def table_width(keys: list[str]) -> int:
    """The width of the name column of fit's tables (so the numbers line up).

    The longest name as shown (cut at 80 characters), at least 44.
    """
    return max([44, *(len(shown(k, quoted=False)) for k in keys)])
