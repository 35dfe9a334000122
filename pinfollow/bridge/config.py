"""A config's scenario as the bridge uses it: the tick rate, the controller, the layout.

The device's rate replaces ``simulation.dt`` on both sides (``dt = 1/rate``), so the
leader, the guard's nominal tick and the follower all run at the device's tick. Every
access to the guarded follower goes through :func:`controller_of`.

Serve reads its config and model once, at start (:func:`load_bridge_scenario`); a session
at another rate gets its controller from that scenario (:func:`scenario_at_rate`): the same
follower, limits and guard settings with the nominal tick of the new rate, and nothing is
read from disk again.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..config import apply_overrides, build_scenario, read_yaml
from ..control.guard import Guard
from ..errors import ConfigError
from ..models.bundled import resolve_config
from ..sim.scenario import Scenario
from .protocol import Layout

#: How far a follower joint's measurement may lie outside its position limits before the
#: bridge's guard refuses it as a fault [rad or m] (``guard.range_tolerance``), unless the
#: config or ``--set`` gives another: a device's reading of 50 rad on an elbow limited to
#: −0.1…2.6 rad is a sensor fault, never a position to echo or difference. (The simulation
#: keeps the config default, ``.inf``: its measurements come from its own integration.)
BRIDGE_RANGE_TOLERANCE = 0.1

#: Rates a session may run at [Hz].
MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 10_000.0


def controller_of(scenario: Scenario) -> Guard:
    """The scenario's guarded follower (``scenario.controller``), the one object serve drives.

    Raises:
        ConfigError: The scenario's follower is not guarded (the bridge always guards it).
    """
    controller = scenario.controller
    if not isinstance(controller, Guard):
        raise ConfigError(
            "the bridge always runs the follower behind the guard; remove guard.enabled: false",
            key="guard.enabled",
        )
    return controller


def check_rate(rate: float, what: str = "--rate") -> float:
    """A tick rate within :data:`MIN_RATE_HZ` … :data:`MAX_RATE_HZ` [Hz].

    Raises:
        ConfigError: Outside the range or not a number.
    """
    if not (isinstance(rate, (int, float)) and math.isfinite(rate)):
        raise ConfigError(f"{what}: expected a rate in Hz, got {rate!r}")
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise ConfigError(
            f"{what}: expected a rate in [{MIN_RATE_HZ:g}, {MAX_RATE_HZ:g}] Hz, got {rate:g}"
        )
    return float(rate)


def load_bridge_scenario(
    path: str | Path, overrides: Sequence[str], rate_hz: float | None = None
) -> Scenario:
    """Load a config for the bridge, at ``rate_hz`` (``None``: the config's ``1/dt``).

    The guard refuses a follower joint's measurement more than
    :data:`BRIDGE_RANGE_TOLERANCE` outside its position limits, unless the config or
    ``overrides`` set ``guard.range_tolerance`` (``.inf`` turns the check off).

    Raises:
        ConfigError: An invalid config, or one the bridge cannot run (a centralized
            follower, which needs the target; the guard disabled).
    """
    extra = [] if rate_hz is None else [f"simulation.dt={1.0 / rate_hz!r}"]
    path = resolve_config(path)
    given = apply_overrides(read_yaml(path), [*overrides, *extra], file=str(path))
    guard_section = given.get("guard")
    if not (isinstance(guard_section, dict) and guard_section.get("range_tolerance") is not None):
        given = apply_overrides(
            given, [f"guard.range_tolerance={BRIDGE_RANGE_TOLERANCE!r}"], file=str(path)
        )
    scenario = build_scenario(given, base_dir=path.parent, source=path)
    cfg: dict[str, Any] = scenario.config
    if scenario.controller.knows_target:
        raise ConfigError(
            f"the {cfg['follower']['type']} follower is told the target, which a device's "
            "follower cannot know; the bridge runs followers that observe the task only",
            key="follower.type",
            file=str(path),
        )
    if not cfg["guard"]["enabled"]:
        raise ConfigError(
            "the bridge always runs the follower behind the guard (limits, measurement "
            "faults); remove guard.enabled: false",
            key="guard.enabled",
            file=str(path),
        )
    return scenario


def scenario_at_rate(start: Scenario, rate_hz: float) -> Scenario:
    """The scenario serve runs a session at ``rate_hz`` with, from the one it loaded at start.

    Its controller is a new :class:`~pinfollow.control.guard.Guard` of the start scenario's
    follower, limits and settings with the nominal tick ``1/rate_hz`` [s] (the guard's
    ``dt`` checks and its limit horizon follow the device's tick); its resolved config says
    ``simulation.dt = 1/rate_hz``. The model, the follower and the task are the start
    scenario's own objects: nothing is read from disk again, so an edited or removed config
    or URDF cannot change what serve runs (the layout hash serve printed stays true).
    The leader is the start scenario's too, at its own ``dt``: serve never drives it.

    Raises:
        ConfigError: The start scenario's controller is not a guard (the bridge always
            runs one: :func:`load_bridge_scenario`).
        PinfollowError: The rate makes invalid guard settings.
    """
    guard = controller_of(start)
    dt = 1.0 / check_rate(rate_hz, "rate")
    settings = dataclasses.replace(guard.settings, nominal_dt=dt)
    controller = Guard(guard.follower, settings, guard.limits, guard.observed)
    config = copy.deepcopy(start.config)
    config["simulation"]["dt"] = dt
    return dataclasses.replace(start, dt=dt, controller=controller, config=config)


def layout_of(scenario: Scenario) -> Layout:
    """The wire layout of a scenario's model, leader and follower joints and task."""
    part = scenario.partition
    return Layout.from_model(
        scenario.robot.model, part.leader_names, part.follower_names, scenario.task.dim
    )
