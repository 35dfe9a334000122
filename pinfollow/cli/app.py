"""The ``pinfollow`` program: its parser (one module per command) and its entry point.

Any user error (bad config, unknown name, unreadable URDF) exits with status 2 and a
one-paragraph message on stderr, no traceback (``--debug`` shows it). ``run``, ``check``
and ``view`` take the plain path of the control tick, the other commands the compiled one
when numba is installed (:mod:`pinfollow.fast.kernels`).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
import warnings
from collections.abc import Sequence

from ..batch.signals import terminate_as_interrupt
from ..errors import PinfollowError, Terminated
from . import (
    check,
    configs,
    device,
    experiment,
    fit,
    ik,
    models,
    rerun,
    run,
    serve,
    study,
    sweep,
    view,
)
from .common import EXIT_USER_ERROR, add_debug

#: The commands in the order ``pinfollow --help`` lists them: each module adds its
#: subparser with its handler (``add_parser``).
COMMANDS = (
    run, check, models, configs, view, rerun, sweep, experiment, fit, serve, device, ik, study,
)  # fmt: skip


def version_line() -> str:
    """``pinfollow X.Y.Z (Pinocchio A.B.C, Python D.E.F)``: what a bug report needs first."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    from .. import __version__

    try:
        pin = version("pin")
    except PackageNotFoundError:  # Pinocchio built from source, not from the wheel
        pin = "not from the pin wheel"
    return f"pinfollow {__version__} (Pinocchio {pin}, Python {platform.python_version()})"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``pinfollow``."""
    parser = argparse.ArgumentParser(
        prog="pinfollow",
        description="Intent-aware leader-follower control of redundant chains (ICRA 2021).",
    )
    parser.add_argument(
        "--version", action="version", version=version_line(), help="print the version and exit"
    )
    add_debug(parser)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pinfollow`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = bool(getattr(args, "debug", False))

    def show_warning(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        print(f"warning: {message}", file=sys.stderr)

    warnings.showwarning = show_warning
    from ..fast import kernels

    jit = kernels.compiled_wanted()  # a command may switch it off (run, check, view)
    try:
        with terminate_as_interrupt():
            return int(args.handler(args))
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
