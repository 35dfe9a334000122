"""``pinfollow check CONFIG``: validate a config and its model without running it."""

from __future__ import annotations

import argparse
import math

from .common import add_debug, add_overrides, config_path


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``check`` to the subcommands of ``pinfollow``."""
    check = sub.add_parser("check", help="validate a config and its model without running")
    check.add_argument("config", help="YAML config, or a bundled config's name")
    add_overrides(check)
    add_debug(check)
    check.set_defaults(handler=cmd_check)


def cmd_check(args: argparse.Namespace) -> int:
    """``pinfollow check``: build the scenario (model, names, values) without running it."""
    from ..config import load_config
    from ..fast import kernels
    from ..law.reach import reach_bound

    kernels.use_compiled(False)  # nothing is run: no kernel to load
    path = config_path(args.config)
    s = load_config(path, args.overrides)
    model = s.robot.model
    print(f"{path}: valid")
    robot = s.robot
    coupled = f", {len(robot.couplings)} of them coupled" if robot.couplings else ""
    print(
        f"  model      {robot.model_spec or robot.urdf_path} (nq={model.nq}, nv={model.nv}, "
        f"{model.njoints - 1} joints{coupled})"
    )
    print(f"  leader     {', '.join(s.partition.leader_names)}")
    print(f"  follower   {', '.join(s.partition.follower_names)} ({s.config['follower']['type']})")
    print(
        f"  task       frame {s.task.frame!r} on axes {', '.join(s.task.axes)}; {len(s.targets)} target(s)"
    )
    print(f"  run        {s.n_steps} steps of {s.dt:g} s")
    bound = reach_bound(
        model, s.task.frame_id, s.partition.leader_names + s.partition.follower_names, s.q0
    )
    if math.isfinite(bound.radius) and bound.first_joint is not None:
        far = ", ".join(str(i) for i in s.out_of_reach) or "none"
        print(
            f"  reach      frame {s.task.frame!r} within {bound.radius:.4g} m of joint "
            f"{bound.first_joint!r}; targets out of reach: {far}"
        )
    limits = s.controller.limits
    if limits is not None:
        shown = ", ".join(
            f"{n} [{lo:g}, {hi:g}] at {v:g}/s"
            for n, lo, hi, v in zip(
                limits.names, limits.lower, limits.upper, limits.velocity, strict=True
            )
        )
        print(f"  limits     {shown}; saturation {s.config['limits']['saturation']}")
    guard = s.config.get("guard")
    if guard and guard.get("enabled"):
        n = guard["max_consecutive_faults"]
        print(
            "  guard      "
            + ("the first faulty measurement raises" if n == 0 else f"rides out {n} faulty ticks")
            + f"; near-singular below sigma = {guard['singular_threshold']:g}"
        )
    return 0
