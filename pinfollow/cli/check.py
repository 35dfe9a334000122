"""``pinfollow check CONFIG``: validate a config and its model without running it.

``check`` reports every error it can find in one pass: after an error at a key, it
validates the config again as if that key were left out (its default, or the whole list
or section it belongs to; a required number takes the default config's value as a
stand-in), up to :data:`MAX_ERRORS` errors; it stops at an error it cannot get past (a
required key that is no number, the model itself, the YAML text).
It names the plug-in modules a config's ``module:Class`` types made it import (their
top-level code ran, as with any import: docs/safety.md), and warns where a value has no
effect (``follower.alpha`` at or above ``1/dt``: the estimate's step is capped at
``α·dt = 1``, docs/method.md).
"""

from __future__ import annotations

import argparse
import copy
import math
import re
import sys
import sysconfig
import warnings
from collections.abc import Mapping, MutableMapping, Sequence
from pathlib import Path
from typing import Any

from .common import add_debug, add_overrides, config_path

#: Most errors one ``check`` reports.
MAX_ERRORS = 20
#: ``key[3]`` parts of a dotted key.
_INDEX = re.compile(r"^(.*?)((?:\[\d+\])+)$")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``check`` to the subcommands of ``pinfollow``."""
    check = sub.add_parser("check", help="validate a config and its model without running")
    check.add_argument("config", help="YAML config, or a bundled config's name")
    add_overrides(check)
    add_debug(check)
    check.set_defaults(handler=cmd_check)


def cmd_check(args: argparse.Namespace) -> int:
    """``pinfollow check``: build the scenario (model, names, values) without running it."""
    from ..config import PinfollowWarning
    from ..fast import kernels

    kernels.use_compiled(False)  # nothing is run: no kernel to load
    path = config_path(args.config)
    before = set(sys.modules)
    s, errors, caught = survey(path, args.overrides)
    for w in caught:  # the warnings of the last (complete) attempt only
        warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    imported = plugin_modules(s, before)
    if errors:
        if len(errors) == 1:
            raise errors[0]
        for exc in errors:
            print(f"error: {exc}", file=sys.stderr)
        print(
            f"error: {path}: {len(errors)} errors (each found with the keys of the errors "
            "before it left out, or a required number set to the default config's)",
            file=sys.stderr,
        )
        _print_plugins(imported, sys.stderr)
        return 2
    assert s is not None
    _print_summary(s, path)
    _print_plugins(imported, sys.stdout)
    alpha = s.config.get("follower", {}).get("alpha")
    if isinstance(alpha, (int, float)) and alpha * s.dt >= 1:
        warnings.warn(
            PinfollowWarning(
                f"{path}: follower.alpha = {alpha:g} /s is at or above 1/dt = {1 / s.dt:g} /s: "
                "the estimate's step α·dt is capped at 1, so it is the last observed ẋ and "
                f"any alpha from {1 / s.dt:g} /s up acts alike (docs/method.md)"
            ),
            stacklevel=1,
        )
    return 0


def survey(
    path: Path, overrides: Sequence[str] | None
) -> tuple[Any, list[Exception], list[warnings.WarningMessage]]:
    """Build the scenario of a config, collecting every error found on the way.

    Returns:
        The scenario (``None`` when an error was found), the errors in the order found, and
        the warnings of the last attempt.

    Raises:
        PinfollowError: The config cannot be read at all (a file or YAML error).
    """
    from ..config import DEFAULT_CONFIG, build_scenario
    from ..config.yaml_io import apply_overrides, read_yaml
    from ..errors import ConfigError, PinfollowError

    cfg = apply_overrides(read_yaml(path), overrides, file=str(path))
    standard = read_yaml(DEFAULT_CONFIG)
    errors: list[Exception] = []
    seen: set[str] = set()
    stood_in: set[str] = set()
    last: list[warnings.WarningMessage] = []
    while len(errors) < MAX_ERRORS:
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            try:
                scenario = build_scenario(cfg, base_dir=path.parent, source=path)
            except PinfollowError as exc:
                failure: PinfollowError | None = exc
            else:
                failure = None
        last = list(record or [])
        if failure is None:
            return scenario, errors, last
        if not isinstance(failure, ConfigError) or failure.key is None:
            errors.append(failure)  # the model, a recording: nothing gets past it
            break
        if failure.key in seen:  # a required key left out: a stand-in, if a number
            if failure.key in stood_in or not stand_in(cfg, failure.key, standard):
                break
            stood_in.add(failure.key)
            continue
        errors.append(failure)
        if not leave_out(cfg, failure.key):
            break
        seen.add(failure.key)
    return None, errors, last


def leave_out(cfg: MutableMapping[str, Any], key: str) -> bool:
    """Remove the dotted ``key`` (``task.targets[0]``: the whole ``task.targets``) from ``cfg``.

    Mappings on the way are copied, so ``cfg``'s values are never changed in place.

    Returns:
        Whether there was such a key.
    """
    parts = []
    for part in key.split("."):
        m = _INDEX.match(part)
        parts.append(m.group(1) if m else part)
        if m:
            break  # an item of a list: the whole list
    node: Any = cfg
    for part in parts[:-1]:
        child = node.get(part) if isinstance(node, Mapping) else None
        if not isinstance(child, Mapping):
            return False
        node[part] = copy.copy(dict(child))
        node = node[part]
    if not isinstance(node, MutableMapping) or parts[-1] not in node:
        return False
    del node[parts[-1]]
    return True


def stand_in(cfg: MutableMapping[str, Any], key: str, standard: Mapping[str, Any]) -> bool:
    """Set a required number left out (``simulation.dt``) to the default config's value.

    Only so that the keys read after it are checked too; nothing is reported about it.

    Returns:
        Whether the default config has a number there (else nothing is set).
    """
    if "[" in key:
        return False
    *sections, last = key.split(".")
    value: Any = standard
    for part in [*sections, last]:
        value = value.get(part) if isinstance(value, Mapping) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    node: Any = cfg
    for part in sections:
        child = node.get(part) if isinstance(node, Mapping) else None
        if not isinstance(child, Mapping):
            return False
        node[part] = dict(child)
        node = node[part]
    node[last] = value
    return True


def plugin_modules(s: Any, before: set[str]) -> list[tuple[str, str]]:
    """The users' modules a config made pinfollow import: (name, file), by name.

    The modules of its ``module:Class`` agents, and every module first imported while it
    was checked that is neither pinfollow's nor an installed package's nor the standard
    library's.
    """
    names = set(sys.modules) - before
    if s is not None:
        for agent in (s.follower, s.leader):
            module = type(agent).__module__
            if module.split(".")[0] != "pinfollow":
                names.add(module)
    own = Path(__file__).resolve().parents[1]
    paths = sysconfig.get_paths()
    installed = {Path(paths[k]).resolve() for k in ("stdlib", "platstdlib", "purelib", "platlib")}
    out = []
    for name in sorted(names):
        file = getattr(sys.modules.get(name), "__file__", None)
        if not file:
            continue
        where = Path(file).resolve()
        if where.is_relative_to(own) or any(where.is_relative_to(p) for p in installed):
            continue
        out.append((name, str(where)))
    return out


def _print_plugins(imported: list[tuple[str, str]], stream: Any) -> None:
    if imported:
        shown = ", ".join(f"{name} ({file})" for name, file in imported)
        print(f"  plug-ins   imported {shown}: their top-level code ran", file=stream)


def _print_summary(s: Any, path: Path) -> None:
    from ..errors import listing, shown
    from ..law.reach import reach_bound

    model = s.robot.model
    print(f"{path}: valid")
    robot = s.robot
    coupled = f", {len(robot.couplings)} of them coupled" if robot.couplings else ""
    print(
        f"  model      {robot.model_spec or robot.urdf_path} (nq={model.nq}, nv={model.nv}, "
        f"{model.njoints - 1} joints{coupled})"
    )
    print(f"  leader     {listing(s.partition.leader_names)}")
    print(f"  follower   {listing(s.partition.follower_names)} ({s.config['follower']['type']})")
    print(
        f"  task       frame {shown(s.task.frame)} on axes {', '.join(s.task.axes)}; "
        f"{len(s.targets)} target(s)"
    )
    print(f"  run        {s.n_steps} steps of {s.dt:g} s")
    bound = reach_bound(
        model, s.task.frame_id, s.partition.leader_names + s.partition.follower_names, s.q0
    )
    if math.isfinite(bound.radius) and bound.first_joint is not None:
        n = len(s.targets)
        far = ", ".join(f"target {i} of {n} (task.targets[{i}])" for i in s.out_of_reach)
        print(
            f"  reach      frame {shown(s.task.frame)} within {bound.radius:.4g} m of joint "
            f"{shown(bound.first_joint)}; targets out of reach: {far or 'none'}"
        )
    limits = s.controller.limits
    if limits is not None:
        text = ", ".join(
            f"{shown(n, quoted=False)} [{lo:g}, {hi:g}] at {v:g}/s"
            for n, lo, hi, v in zip(
                limits.names, limits.lower, limits.upper, limits.velocity, strict=True
            )
        )
        print(f"  limits     {text}; saturation {s.config['limits']['saturation']}")
    guard = s.config.get("guard")
    if guard and guard.get("enabled"):
        n_faults = guard["max_consecutive_faults"]
        print(
            "  guard      "
            + (
                "the first faulty measurement raises"
                if n_faults == 0
                else f"rides out {n_faults} faulty ticks"
            )
            + f"; near-singular below sigma = {guard['singular_threshold']:g}"
        )
