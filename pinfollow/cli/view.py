"""``pinfollow view RUN_DIR [--html FILE]``: replay a saved run, or write it as one HTML page."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import PinfollowError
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
    from ..files.runfolder import check_complete
    from ..viz import view_run

    kernels.use_compiled(False)  # a replay: no kernel to load

    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise PinfollowError(
            f"{run_dir}: not a folder (expected a run folder written by 'pinfollow run --out')"
        )
    check_complete(run_dir)
    if args.html is not None:
        from ..files.atomic import check_writable_file

        check_writable_file(args.html, "--html")
    view_run(run_dir, html=args.html, speed=args.speed, open_browser=args.open)
    return 0
