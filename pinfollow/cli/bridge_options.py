"""The arguments ``pinfollow serve`` and ``pinfollow device`` share, and their report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..bridge.defaults import DEFAULT_LSL_NAME, TRANSPORTS
from .common import add_debug, add_overrides


def add_link_options(p: argparse.ArgumentParser) -> None:
    """CONFIG, ``--transport``, ``--lsl-name``, ``--duration``, ``--out``, ``--set`` ... of both sides."""
    p.add_argument("config", help="YAML config (the same on both sides)")
    p.add_argument("--transport", choices=TRANSPORTS, default="udp", help="udp (default) or lsl")
    p.add_argument(
        "--lsl-name",
        default=DEFAULT_LSL_NAME,
        metavar="NAME",
        help=f"LSL: streams NAME-measurement and NAME-command (default {DEFAULT_LSL_NAME})",
    )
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
