"""``pinfollow serve CONFIG``: the follower for a device, measurements in, guarded commands out."""

from __future__ import annotations

import argparse
from typing import Any

from ..bridge.defaults import DEFAULT_PORT, DEFAULT_WATCHDOG
from ..errors import PinfollowError
from .bridge_options import add_link_options, out_folder, report


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``serve`` to the subcommands of ``pinfollow``."""
    serve = sub.add_parser("serve", help="the follower for a device: measurements in, commands out")
    add_link_options(serve)
    serve.add_argument(
        "--bind",
        metavar="HOST:PORT",
        help=f"UDP address to listen on (default 127.0.0.1:{DEFAULT_PORT}; port 0: a free one)",
    )
    serve.add_argument(
        "--watchdog",
        type=float,
        default=DEFAULT_WATCHDOG,
        metavar="S",
        help=f"silence after which the link is lost and the follower reset (default {DEFAULT_WATCHDOG:g} s)",
    )
    serve.add_argument(
        "--view", action="store_true", help="watch the connection in the browser [viz]"
    )
    serve.add_argument("--open", action="store_true", help="open the viewer in a web browser")
    serve.set_defaults(handler=cmd_serve)


def _serve_end(args: argparse.Namespace) -> Any:
    """A factory ``layout → serve's end`` for the chosen transport."""
    if args.transport == "lsl":
        if args.bind:
            raise PinfollowError("--bind is for --transport udp; LSL finds streams by --lsl-name")
        from ..bridge.lsl import LslServe

        return lambda layout: LslServe(args.lsl_name, layout)
    from ..bridge.udp import UdpServe, parse_address

    host, port = parse_address(args.bind or f"127.0.0.1:{DEFAULT_PORT}", "--bind")
    return lambda layout: UdpServe(host, port, layout)


def cmd_serve(args: argparse.Namespace) -> int:
    """``pinfollow serve``: follow the measurements of one device after another."""
    from ..bridge.serve import Server, install_stop_handlers

    server = Server(
        args.config,
        args.overrides,
        _serve_end(args),
        out_folder(args, "serve"),
        watchdog=args.watchdog,
        duration=args.duration,
        view=args.view,
        quiet=args.quiet,
        realtime=args.realtime,
    )
    install_stop_handlers(server.stop)
    lay = server.layout
    print(
        f"serve: listening on {args.transport} {server.end.where} for {args.config} "
        f"(layout {lay.hash_hex}: nq {lay.nq}, nv {lay.nv}, follower {lay.n_fv} coordinate(s)); "
        "Ctrl-C to stop",
        flush=True,
    )
    timing = server.run()
    report("serve", server.out, timing)
    return 0
