"""A config's scenario as the bridge uses it: the tick rate, the controller, the layout.

The device's rate replaces ``simulation.dt`` on both sides (``dt = 1/rate``), so the
leader, the guard's nominal tick and the follower all run at the device's tick. Every
access to the guarded follower goes through :func:`controller_of`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..config import load_config
from ..control.controller import Controller
from ..errors import ConfigError
from ..sim.scenario import Scenario
from .protocol import Layout

#: Rates a session may run at [Hz].
MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 10_000.0


def controller_of(scenario: Scenario) -> Controller:
    """The scenario's guarded follower (``scenario.controller``), the one object serve drives."""
    return scenario.controller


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

    Raises:
        ConfigError: An invalid config, or one the bridge cannot run (a centralized
            follower, which needs the target; the guard disabled).
    """
    extra = [] if rate_hz is None else [f"simulation.dt={1.0 / rate_hz!r}"]
    scenario = load_config(path, [*overrides, *extra])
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


def layout_of(scenario: Scenario) -> Layout:
    """The wire layout of a scenario's model, leader and follower joints and task."""
    part = scenario.partition
    return Layout.from_model(
        scenario.robot.model, part.leader_names, part.follower_names, scenario.task.dim
    )
