"""What every command shares: the exit status of a user error, and the options defined once.

``--debug``, ``--set KEY=VALUE``, ``--jobs`` and the parsing of ``KEY=VALUE`` pairs are
defined here and nowhere else; a ``CONFIG`` argument is a YAML file or the name of a
bundled config (:func:`pinfollow.models.bundled.resolve_config`).
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

#: The exit status of a user error (bad config, unknown name, unreadable URDF).
EXIT_USER_ERROR = 2


def positive_number(text: str) -> float:
    """An argparse type: a positive finite number (NaN, 0, negative and inf refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not 0 < value < math.inf:
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return value


def add_debug(p: argparse.ArgumentParser) -> None:
    """``--debug``: show the traceback of an error."""
    # SUPPRESS: a subcommand's unset --debug must not reset `pinfollow --debug COMMAND`
    p.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks of errors"
    )


def add_overrides(p: argparse.ArgumentParser, help: str | None = None) -> None:
    """``--set KEY=VALUE`` (repeatable): config overrides by dotted key, in ``args.overrides``."""
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=help,
    )


def add_jobs(p: argparse.ArgumentParser, help: str = "parallel runs") -> None:
    """``--jobs N``: worker processes (default: the machine's CPUs); checked by :func:`jobs_of`."""
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help=help)


def jobs_of(args: argparse.Namespace) -> int:
    """``--jobs`` checked: a positive integer.

    Raises:
        ConfigError: It is not.
    """
    from ..batch.options import check_jobs

    return check_jobs(args.jobs)


def parse_pairs(items: Sequence[str], flag: str) -> dict[str, Any]:
    """``KEY=VALUE`` strings → {dotted key: YAML value}.

    Raises:
        ConfigError: An item without ``=``, or a value that is not YAML.
    """
    from ..config.safe_yaml import yaml_value
    from ..errors import ConfigError

    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"{flag} expects KEY=VALUE, got {item!r}")
        key, _, text = item.partition("=")
        out[key.strip()] = yaml_value(text, key=key.strip(), flag=flag)
    return out


def config_path(arg: str | None) -> Path:
    """The config file of an argument: a path, a bundled config's name, or the default."""
    from ..models.bundled import default_config, resolve_config

    return resolve_config(arg) if arg else default_config()


def where(args: argparse.Namespace) -> str:
    """Where the runs of a batch command went: ``with 2 job(s)`` or ``on tcp://...``."""
    return f"on {args.scheduler}" if args.scheduler else f"with {args.jobs} job(s)"


def add_keep_trajectories(p: argparse.ArgumentParser) -> None:
    """``--keep-trajectories`` of ``sweep`` and ``experiment``: each run's trajectory.csv."""
    p.add_argument(
        "--keep-trajectories",
        action="store_true",
        help="also write each run's trajectory.csv (OUT/runs/<id>/: pinfollow view replays "
        "it; without, pinfollow rerun OUT/runs/<id> rebuilds it)",
    )
