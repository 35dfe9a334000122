"""``pinfollow rerun RUN_DIR [--out DIR]``: run a recorded run again from its folder, and compare.

A run folder's ``config.yaml`` is the resolved config (every default filled in, paths
absolute), so it builds the same scenario: ``rerun`` simulates it into a new run folder
(the files of ``pinfollow run``) and compares what it computed with what the folder
recorded: ``trajectory.csv`` byte for byte when the folder kept it, and every metric of
its ``metrics.json`` bit for bit. This is how a run of a sweep or an experiment
(``OUT/runs/<id>/``, which keeps its trajectory only with ``--keep-trajectories``) is
replayed: ``pinfollow view`` the new folder.

The compiled kernels and the plain path agree to rounding only (docs/safety.md), so the
rerun takes the path of the command that wrote the folder: the compiled kernels for a run
of a sweep or an experiment (when numba is installed), the plain path for a ``run``;
``--jit`` / ``--no-jit`` choose.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from ..errors import OutputError, PinfollowError
from ..sim import outputs
from .common import add_debug
from .run import add_view_options

#: Exit status when the rerun computed something other than the record.
EXIT_DIFFERS = 1


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``rerun`` to the subcommands of ``pinfollow``."""
    p = sub.add_parser(
        "rerun",
        help="run a recorded run again from its folder (config.yaml) and compare",
        description=(
            "Simulate RUN_DIR/config.yaml into a new run folder and compare it with the "
            "record: trajectory.csv byte for byte (when kept), metrics.json bit for bit. "
            "Exit 1 when they differ."
        ),
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (run, sweep or experiment)")
    p.add_argument("--out", help="output folder (default: runs/rerun_<RUN_DIR's name>)")
    p.add_argument("--no-plot", action="store_true", help="skip trajectory.png")
    jit = p.add_mutually_exclusive_group()
    jit.add_argument(
        "--jit",
        dest="jit",
        action="store_const",
        const=True,
        help="the compiled kernels (default for a run of a sweep or an experiment)",
    )
    jit.add_argument(
        "--no-jit",
        dest="jit",
        action="store_const",
        const=False,
        help="the plain path (default for a folder of 'pinfollow run')",
    )
    add_view_options(p)
    p.set_defaults(view=False)
    add_debug(p)
    p.set_defaults(handler=cmd_rerun)


def cmd_rerun(args: argparse.Namespace) -> int:
    """``pinfollow rerun``: simulate a run folder's config.yaml again, write it, compare."""
    from ..config import load_config
    from ..fast import kernels
    from .run import run_into

    record = outputs.open_run(args.run_dir, need=(outputs.CONFIG,))
    if record.has(outputs.TIMING):
        raise PinfollowError(
            f"{record.folder}: a session of 'pinfollow serve' or 'device' ({outputs.TIMING}); "
            "its motion came from a device and a clock, which a simulation does not repeat: "
            f"'pinfollow view {record.folder}' replays it, 'pinfollow run "
            f"{record.config_path}' simulates its config"
        )
    batch = record.has(outputs.OVERRIDES)
    jit = args.jit if args.jit is not None else (batch and kernels.compiled_wanted())
    kernels.use_compiled(jit)
    name = Path(os.path.abspath(record.folder)).name
    out = Path(args.out) if args.out else Path("runs") / f"rerun_{name}"
    if os.path.realpath(out) == os.path.realpath(record.folder):
        raise OutputError(
            "is RUN_DIR itself; a rerun writes a new folder, the record stays as it is",
            out,
            "--out",
        )
    outputs.check_out(out)
    scenario = load_config(record.config_path)
    config_text = record.config_path.read_text(encoding="utf-8")
    traj, metrics = run_into(out, scenario, config_text, record.config_path, args)
    problems = compare(record, out, metrics)
    if problems:
        print(
            f"rerun of {record.folder} differs from the record: "
            + "; ".join(problems)
            + (
                ""
                if args.jit is not None
                else " (the compiled kernels and the plain path agree to rounding only: "
                "--jit / --no-jit choose the other)"
            ),
            file=sys.stderr,
        )
        return EXIT_DIFFERS
    kept = record.has(outputs.TRAJECTORY)
    print(
        f"same as the record in {record.folder}: "
        + (f"{outputs.TRAJECTORY} byte for byte, " if kept else "")
        + f"{len(_recorded(record))} metrics bit for bit"
    )
    return 0


def _recorded(record: outputs.RunRecord) -> dict[str, float]:
    return record.metrics() if record.has(outputs.METRICS) else {}


def compare(record: outputs.RunRecord, out: Path, metrics: dict) -> list[str]:
    """What the rerun in ``out`` computed differently from ``record`` (empty: the same)."""
    problems = []
    if record.has(outputs.TRAJECTORY):
        old = record.trajectory_path.read_bytes()
        new = (out / outputs.TRAJECTORY).read_bytes()
        if old != new:
            where = next(
                (
                    i
                    for i, (a, b) in enumerate(
                        zip(old.splitlines(), new.splitlines(), strict=False)
                    )
                    if a != b
                ),
                min(old.count(b"\n"), new.count(b"\n")),
            )
            problems.append(f"{outputs.TRAJECTORY} differs from line {where + 1}")
    differ = []
    for key, old_value in _recorded(record).items():
        if key not in metrics:
            continue  # reference errors of a sweep are not recomputed by one run
        new_value = metrics[key]
        both_nan = (
            isinstance(old_value, float)
            and isinstance(new_value, float)
            and math.isnan(old_value)
            and math.isnan(new_value)
        )
        if old_value != new_value and not both_nan:
            differ.append(f"{key} {old_value!r} -> {new_value!r}")
    if differ:
        shown = ", ".join(differ[:5]) + (
            f", ... ({len(differ) - 5} more)" if len(differ) > 5 else ""
        )
        problems.append(f"metrics differ: {shown}")
    return problems
