"""``pinfollow serve CONFIG``: the follower for a device, measurements in, guarded commands out."""

from __future__ import annotations

import argparse

from ..bridge.defaults import DEFAULT_WATCHDOG
from .bridge_options import add_link_options, chosen_transport, out_folder, report


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``serve`` to the subcommands of ``pinfollow``."""
    serve = sub.add_parser("serve", help="the follower for a device: measurements in, commands out")
    add_link_options(serve, "serve")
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


def cmd_serve(args: argparse.Namespace) -> int:
    """``pinfollow serve``: follow the measurements of one device after another."""
    from ..bridge.serve import Server, install_stop_handlers

    kind, options = chosen_transport(args, "serve")
    server = Server(
        args.config,
        args.overrides,
        lambda layout: kind.serve_end(options, layout),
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
        f"serve: listening on {kind.listening(server.end)} for {args.config} "
        f"(layout {lay.hash_hex}: nq {lay.nq}, nv {lay.nv}, follower {lay.n_fv} coordinate(s)); "
        "Ctrl-C to stop",
        flush=True,
    )
    timing = server.run()
    report("serve", server.out, timing)
    return 0
