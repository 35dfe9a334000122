"""``pinfollow study CONFIG --participant ID ...``: the paper's experiment with a person (docs/study.md)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import ConfigError, PinfollowError
from .common import add_debug, add_overrides, parse_pairs


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (0 <= value < math.inf):
        raise argparse.ArgumentTypeError(f"expected a number of seconds >= 0, got {text!r}")
    return value


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``study`` to the subcommands of ``pinfollow``."""
    from ..study.display import DEFAULT_PORT
    from ..study.inputs import DEFAULT_INPUT_TIMEOUT

    p = sub.add_parser(
        "study",
        help="run the paper's experiment with a person: the participant's screen, the protocol, live input",
        description=(
            "One participant's session of section V: the conditions in a counterbalanced "
            "order, a training before each, the config's targets; the participant's page at "
            f"http://127.0.0.1:{DEFAULT_PORT}/, the operator's at /operator, the state on the "
            "LSL stream NAME-state. Writes DIR/ID/session.json and a run folder per block."
        ),
    )
    p.add_argument("config", help="YAML config (the experiment's: leader, follower, targets)")
    p.add_argument(
        "--participant", required=True, metavar="ID", help="participant ID (names DIR/ID)"
    )
    p.add_argument(
        "--input",
        default="sim",
        metavar="sim|lsl|FILE",
        help="sim: the config's simulated participant (a dry run); lsl: markers from an LSL "
        "stream of type Mocap through the config's marker set and the marker IK, or joint "
        "angles from an LSL stream labelled q.<joint>; FILE: a recorded marker file (.c3d, "
        ".xdf, .csv of NAME.x...) or a CSV of t, q.<joint>, replayed in real time (default sim)",
    )
    p.add_argument(
        "--lsl-input",
        metavar="NAME",
        help="--input lsl: the stream's name (default: the first found)",
    )
    p.add_argument(
        "--conditions",
        metavar="LIST",
        help="comma-separated conditions (default: HC,FE,SS,PC,PC-S,PC-N)",
    )
    p.add_argument(
        "--order",
        choices=("latin", "fixed"),
        default="latin",
        help="condition order (default latin)",
    )
    p.add_argument(
        "--training",
        type=_seconds,
        default=30.0,
        metavar="S",
        help="training per condition (default 30 s)",
    )
    p.add_argument(
        "--rest",
        type=_seconds,
        default=30.0,
        metavar="S",
        help="rest between blocks (default 30 s)",
    )
    p.add_argument(
        "--display",
        default=f"127.0.0.1:{DEFAULT_PORT}",
        metavar="HOST:PORT",
        help=f"where the pages are served (default 127.0.0.1:{DEFAULT_PORT}; port 0: a free one)",
    )
    p.add_argument("--open", action="store_true", help="open both pages in a web browser")
    p.add_argument(
        "--lsl-name",
        default="pinfollow",
        metavar="NAME",
        help="LSL outlet NAME-state (default pinfollow)",
    )
    p.add_argument("--no-lsl", action="store_true", help="no LSL outlet")
    p.add_argument(
        "--resume", action="store_true", help="continue DIR/ID at its first unfinished block"
    )
    p.add_argument("--out", default="study", metavar="DIR", help="output folder (default study)")
    p.add_argument(
        "--unattended",
        action="store_true",
        help="start and resume without the operator (a dry run with --input sim)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help="--input sim: run X times faster than real time (a quick dry run; default 1)",
    )
    p.add_argument("--no-personalise", action="store_true", help="no fit and no validation block")
    p.add_argument(
        "--input-timeout",
        type=_seconds,
        default=DEFAULT_INPUT_TIMEOUT,
        metavar="S",
        help=f"input silence that holds the follower (default {DEFAULT_INPUT_TIMEOUT:g} s)",
    )
    p.add_argument(
        "--fit-arg",
        action="append",
        default=[],
        metavar="ARG",
        help="an argument of the fit step's 'pinfollow fit' (repeat), e.g. --fit-arg=--jobs=2",
    )
    add_overrides(p)
    add_debug(p)
    p.set_defaults(handler=cmd_study)
    return p


def make_input(spec: str, config: str, overrides: dict, stream: str | None) -> object:
    """The input ``--input`` names (sim, lsl, or a recorded file).

    Raises:
        PinfollowError: An unreadable file, no such stream, markers without a marker set.
    """
    from ..study.inputs import SimulatedPerson
    from ..study.markers import file_input, lsl_input

    if spec == "sim":
        return SimulatedPerson()
    from ..config import load_config

    scenario = load_config(config, overrides)
    if spec == "lsl":
        return lsl_input(scenario, stream)
    path = Path(spec)
    if not path.is_file():
        raise PinfollowError(
            f"--input {spec!r}: expected sim, lsl or a recorded file (no such file)"
        )
    return file_input(scenario, path)


def cmd_study(args: argparse.Namespace) -> int:
    """``pinfollow study``: run one participant's session."""
    from ..study.display import parse_display
    from ..study.session import Study, StudyOptions, check_participant

    check_participant(args.participant)
    conditions = None
    if args.conditions:
        conditions = [c.strip() for c in args.conditions.split(",") if c.strip()]
        if not conditions:
            raise ConfigError(
                f"--conditions expects a comma-separated list, got {args.conditions!r}"
            )
    overrides = parse_pairs(args.overrides, "--set")
    options = StudyOptions(
        participant=args.participant,
        conditions=conditions,
        order=args.order,
        training=args.training,
        rest=args.rest,
        display=parse_display(args.display),
        lsl_name=None if args.no_lsl else args.lsl_name,
        resume=args.resume,
        out=Path(args.out),
        unattended=args.unattended,
        personalise=not args.no_personalise,
        input_timeout=args.input_timeout if args.input_timeout > 0 else 0.5,
        open_browser=args.open,
        fit_args=args.fit_arg,
        speed=args.speed,
    )
    if not (args.speed > 0 and math.isfinite(args.speed)):
        raise ConfigError(f"--speed expects a positive number, got {args.speed!r}")
    person = make_input(args.input, args.config, overrides, args.lsl_input)
    study = Study(args.config, person, options, overrides)  # type: ignore[arg-type]
    record = study.run()
    done = [b for b in record["blocks"] if b["status"] == "done"]
    print(f"{study.folder}: {len(done)} block(s) done; session {record.get('status')}")
    for b in record["blocks"]:
        lat = b.get("latency_ms", {})
        ic, cf = lat.get("input_to_command", {}), lat.get("command_to_frame", {})
        print(
            f"  {b['index']:2d} {b['kind']:10s} {b['condition']:10s} {b['status']:11s} "
            f"rows {b.get('rows', 0):6d}  late {b.get('late_ticks', 0)}  "
            f"input->command p99 {_fmt(ic.get('p99'))}  command->frame p99 {_fmt(cf.get('p99'))}"
        )
    pers = record.get("personalisation")
    if pers and not pers.get("validation") and pers.get("reason"):
        print(f"personalisation: {pers['reason']}")
    if pers and pers.get("validation"):
        v = pers["validation"]
        key = "+".join(v["objective"])
        print(
            f"personal follower {'helped' if v['helped'] else 'did not help'}: {key} "
            f"{v['default'][key] if key in v['default'] else float('nan'):.4g} (default) -> "
            f"{v['personal'][key] if key in v['personal'] else float('nan'):.4g} (personal), "
            f"{v['objective_change_percent']:+.1f} %"
        )
    return 0 if record.get("status") == "done" else 1


def _fmt(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f} ms"
