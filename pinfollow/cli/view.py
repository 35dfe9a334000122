"""``pinfollow view RUN_DIR [--html FILE]``: replay a saved run, or write it as one HTML page."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import add_debug
from .run import add_view_options


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``view`` to the subcommands of ``pinfollow``."""
    view = sub.add_parser("view", help="replay a saved run in the browser [viz]")
    view.add_argument("run_dir", help="a folder written by 'pinfollow run --out'")
    view.add_argument("--html", metavar="FILE", help="write a self-contained HTML page instead")
    add_view_options(view)
    add_debug(view)
    view.set_defaults(handler=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    """``pinfollow view``: replay a run directory in the browser, or export it as HTML."""
    from ..fast import kernels
    from ..files.pids import pid_alive
    from ..sim.outputs import open_run
    from ..viz import view_run

    kernels.use_compiled(False)  # a replay: no kernel to load

    record = open_run(Path(args.run_dir))  # a complete run, or exit 2 saying why
    for staging, pid in record.unfinished_beside():
        state = "still being written" if pid_alive(pid) else "killed before it was complete"
        print(
            f"note: {staging} holds a newer run into {record.folder} by process {pid}, "
            f"{state}; shown is the complete run in {record.folder}",
            file=sys.stderr,
        )
    if args.html is not None:
        from ..files.atomic import check_writable_file

        check_writable_file(args.html, "--html")
    view_run(record.folder, html=args.html, speed=args.speed, open_browser=args.open)
    return 0
