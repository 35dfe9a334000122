"""``pinfollow serve`` and ``pinfollow device``: their arguments and commands."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError, PinfollowError
from .defaults import DEFAULT_LSL_NAME, DEFAULT_PORT, DEFAULT_WATCHDOG, TRANSPORTS


def _debug(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks of errors"
    )


def _common(p: argparse.ArgumentParser) -> None:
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
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="ask for real-time scheduling (SCHED_FIFO; needs root, CAP_SYS_NICE or an rtprio limit)",
    )
    _debug(p)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``serve`` and ``device`` to the ``pinfollow`` subcommands."""
    serve = sub.add_parser("serve", help="the follower for a device: measurements in, commands out")
    _common(serve)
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

    device = sub.add_parser("device", help="a simulated device and person talking to serve")
    _common(device)
    device.add_argument(
        "--connect",
        metavar="HOST:PORT",
        help=f"serve's UDP address (default 127.0.0.1:{DEFAULT_PORT})",
    )
    device.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="tick rate (default: 1/simulation.dt of the config)",
    )
    device.add_argument(
        "--timeout",
        type=float,
        metavar="MS",
        help="an answer later than this after its tick's start is late (default 90%% of the tick)",
    )
    device.add_argument(
        "--connect-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="give up when serve has not answered the HELLO within S seconds (default 10)",
    )
    device.add_argument(
        "--send-qdot", action="store_true", help="measurements carry the joint velocities too"
    )


def _out(args: argparse.Namespace, side: str) -> Path:
    return Path(args.out) if args.out else Path("runs") / f"{Path(args.config).stem}-{side}"


def _serve_end(args: argparse.Namespace) -> Any:
    """A factory ``layout → serve's end`` for the chosen transport."""
    if args.transport == "lsl":
        if args.bind:
            raise PinfollowError("--bind is for --transport udp; LSL finds streams by --lsl-name")
        from .lsl import LslServe

        return lambda layout: LslServe(args.lsl_name, layout)
    from .udp import UdpServe, parse_address

    host, port = parse_address(args.bind or f"127.0.0.1:{DEFAULT_PORT}", "--bind")
    return lambda layout: UdpServe(host, port, layout)


def cmd_serve(args: argparse.Namespace) -> int:
    """``pinfollow serve``: follow the measurements of one device after another."""
    from .serve import Server, install_stop_handlers

    server = Server(
        args.config,
        args.overrides,
        _serve_end(args),
        _out(args, "serve"),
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
    _report("serve", server.out, timing)
    return 0


def cmd_device(args: argparse.Namespace) -> int:
    """``pinfollow device``: run the simulated device against serve."""
    from .config import check_rate, layout_of, load_bridge_scenario
    from .device import Device
    from .serve import install_stop_handlers

    rate = None if args.rate is None else check_rate(args.rate)
    if args.timeout is not None and not args.timeout > 0:
        raise ConfigError(
            f"--timeout: expected a positive number of milliseconds, got {args.timeout:g}"
        )
    scenario = load_bridge_scenario(args.config, args.overrides, rate)
    layout = layout_of(scenario)
    if args.transport == "lsl":
        if args.connect:
            raise PinfollowError(
                "--connect is for --transport udp; LSL finds streams by --lsl-name"
            )
        from .lsl import LslDevice

        end: Any = LslDevice(args.lsl_name, layout, 1.0 / scenario.dt, args.send_qdot)
    else:
        from .udp import UdpDevice, parse_address

        host, port = parse_address(args.connect or f"127.0.0.1:{DEFAULT_PORT}", "--connect")
        if port == 0:
            raise PinfollowError("--connect: expected serve's port, got 0")
        end = UdpDevice(host, port, layout)
    device = Device(
        scenario,
        end,
        _out(args, "device"),
        duration=args.duration,
        timeout=None if args.timeout is None else args.timeout / 1000.0,
        connect_timeout=args.connect_timeout,
        send_qdot=args.send_qdot,
        quiet=args.quiet,
        realtime=args.realtime,
    )
    install_stop_handlers(device.stop)
    timing = device.run()
    _report("device", device.out, timing)
    return 0


def _report(side: str, out: Path, timing: dict) -> None:
    lat = timing["latency_us"]
    print(
        f"{side}: {timing['received']} received, {timing['sent']} sent, "
        f"{timing['dropped']} dropped, {timing['late']} late; rate {timing['rate_hz']:.6g} Hz; "
        f"latency p50 {lat['p50']:.4g} us, p99 {lat['p99']:.4g} us, max {lat['max']:.4g} us"
    )
    print(f"wrote {out}/trajectory.csv, metrics.json, timing.json, config.yaml")
    sys.stdout.flush()


COMMANDS = {"serve": cmd_serve, "device": cmd_device}
