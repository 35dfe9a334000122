"""The arguments ``pinfollow serve`` and ``pinfollow device`` share, and their report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..bridge.defaults import DEFAULT_TRANSPORT
from ..bridge.transport import Options, Transport, transport, transports
from ..errors import PinfollowError
from .common import add_debug, add_overrides


def add_link_options(p: argparse.ArgumentParser, side: str) -> None:
    """CONFIG, ``--transport`` and every transport's options of ``side``, ``--duration``, ``--out``, ..."""
    p.add_argument("config", help="YAML config (the same on both sides)")
    known = transports()
    p.add_argument(
        "--transport",
        default=DEFAULT_TRANSPORT,
        metavar="NAME",
        help=f"how measurements and commands travel: {', '.join(known)} "
        f"(default {DEFAULT_TRANSPORT})",
    )
    for kind in known.values():
        for option in kind.options:
            if option.side in (side, "both"):
                p.add_argument(option.flag, metavar=option.metavar, help=option.help)
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--out", help="output folder")
    add_overrides(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="ask for real-time scheduling (SCHED_FIFO; needs root, CAP_SYS_NICE or an rtprio limit)",
    )
    add_debug(p)


def chosen_transport(args: argparse.Namespace, side: str) -> tuple[type[Transport], Options]:
    """The transport of ``--transport`` and the values of its options.

    Raises:
        PinfollowError: An unknown transport, or an option of another transport given.
    """
    chosen = transport(args.transport)
    for kind in transports().values():
        for option in kind.options:
            if kind is chosen or option.side not in (side, "both"):
                continue
            if getattr(args, option.dest, None) is not None and all(
                o.flag != option.flag for o in chosen.options
            ):
                raise PinfollowError(
                    f"{option.flag} is for --transport {kind.name}, not {chosen.name}"
                )
    values = {
        o.dest: getattr(args, o.dest, None) or o.default
        for o in chosen.options
        if o.side in (side, "both")
    }
    return chosen, values


def out_folder(args: argparse.Namespace, side: str) -> Path:
    """``--out``, or ``runs/<config name>-<side>``."""
    return Path(args.out) if args.out else Path("runs") / f"{Path(args.config).stem}-{side}"


def report(side: str, out: Path, timing: dict) -> None:
    """The counts and latencies of a finished session, and the files written."""
    lat = timing["latency_us"]
    print(
        f"{side}: {timing['received']} received, {timing['sent']} sent, "
        f"{timing['dropped']} dropped, {timing['late']} late; rate {timing['rate_hz']:.6g} Hz; "
        f"latency p50 {lat['p50']:.4g} us, p99 {lat['p99']:.4g} us, max {lat['max']:.4g} us"
    )
    print(f"wrote {out}/trajectory.csv, metrics.json, timing.json, config.yaml")
    sys.stdout.flush()
