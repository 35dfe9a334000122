"""``pinfollow device CONFIG``: a simulated device and person talking to ``pinfollow serve``."""

from __future__ import annotations

import argparse

from ..errors import ConfigError
from .bridge_options import add_link_options, chosen_transport, out_folder, report


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``device`` to the subcommands of ``pinfollow``."""
    device = sub.add_parser("device", help="a simulated device and person talking to serve")
    add_link_options(device, "device")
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
    device.set_defaults(handler=cmd_device)


def cmd_device(args: argparse.Namespace) -> int:
    """``pinfollow device``: run the simulated device against serve."""
    from ..bridge.config import check_rate, layout_of, load_bridge_scenario
    from ..bridge.device import Device
    from ..bridge.serve import install_stop_handlers

    rate = None if args.rate is None else check_rate(args.rate)
    if args.timeout is not None and not args.timeout > 0:
        raise ConfigError(
            f"--timeout: expected a positive number of milliseconds, got {args.timeout:g}"
        )
    kind, options = chosen_transport(args, "device")
    scenario = load_bridge_scenario(args.config, args.overrides, rate)
    layout = layout_of(scenario)
    end = kind.device_end(options, layout, 1.0 / scenario.dt, args.send_qdot)
    device = Device(
        scenario,
        end,
        out_folder(args, "device"),
        duration=args.duration,
        timeout=None if args.timeout is None else args.timeout / 1000.0,
        connect_timeout=args.connect_timeout,
        send_qdot=args.send_qdot,
        quiet=args.quiet,
        realtime=args.realtime,
    )
    install_stop_handlers(device.stop)
    timing = device.run()
    report("device", device.out, timing)
    return 0
