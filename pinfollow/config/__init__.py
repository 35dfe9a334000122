"""YAML configuration → a validated :class:`~pinfollow.sim.scenario.Scenario`.

Every problem is a :class:`~pinfollow.errors.ConfigError` that names the file, the
dotted key and what was expected (``paper.yaml: follower.alpha: expected a positive
number, got -3``). Files are read with ``yaml.safe_load`` only. Paths are relative to
the config file. Unknown keys are rejected with a suggestion. An explicit ``null`` is
the same as leaving a key out. Every key is described in ``docs/config.md``.

One module per part of a config: :mod:`.schema` (allowed keys), :mod:`.reader` (typed
reads), :mod:`.yaml_io` (files and overrides), :mod:`.model`, :mod:`.problem`
(partition, task, posture, weights), :mod:`.simulation`, :mod:`.agents` (leader and
follower), :mod:`.safety` (limits, guard, sensor model) and :mod:`.markers` (the marker
set of ``pinfollow ik``).

Layer: imports :mod:`pinfollow.sim`, :mod:`pinfollow.control`, the agents and everything
below them; nothing of batches, the viewer or the bridge.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..models.bundled import default_config, resolve_config
from ..sim.memory import memory_problem, row_floats
from ..sim.scenario import Scenario
from .agents import (
    FOLLOWER_TYPES,
    LEADER_TYPES,
    PinfollowWarning,
    agent_classes,
    build_follower,
    build_leader,
    follower_class,
    warn_conditions,
)
from .markers import build_markers
from .model import build_robot
from .problem import WEIGHT_MAX, WEIGHT_MIN, build_problem, check_reach
from .reader import Reader
from .safety import (
    DEFAULT_MAX_FAULTS,
    MEASUREMENT_KEYS,
    build_guard,
    build_limits,
    build_measurement,
    check_initial,
)
from .schema import SCHEMA, check_keys
from .simulation import MAX_STEPS, build_simulation
from .yaml_io import apply_overrides, dump_config, read_yaml

__all__ = [
    "DEFAULT_CONFIG",
    "DEFAULT_MAX_FAULTS",
    "FOLLOWER_TYPES",
    "LEADER_TYPES",
    "MAX_STEPS",
    "MEASUREMENT_KEYS",
    "SCHEMA",
    "WEIGHT_MAX",
    "WEIGHT_MIN",
    "PinfollowWarning",
    "agent_classes",
    "apply_overrides",
    "build_scenario",
    "check_keys",
    "follower_class",
    "dump_config",
    "load_config",
    "read_yaml",
]

#: The default scenario of ``pinfollow run`` without a config: the 3-D human reaching with
#: a prosthetic elbow (a bundled config, :mod:`pinfollow.models.bundled`).
DEFAULT_CONFIG = default_config()


def load_config(
    path: str | os.PathLike[str],
    overrides: Mapping[str, Any] | Sequence[str] | None = None,
    *,
    with_visuals: bool = False,
) -> Scenario:
    """Read a YAML config and build its scenario.

    Args:
        path: The config file, or the name of a bundled config (``"paper_3link"``:
            :func:`pinfollow.models.bundled.resolve_config`).
        overrides: Dotted-key overrides (``{"follower.alpha": 20}`` or ``["follower.alpha=20"]``).
        with_visuals: Also load the visual model (for the viewer).

    Raises:
        ConfigError: The file cannot be read (or is no file and no bundled config), or
            any invalid value.
    """
    path = resolve_config(path)
    cfg = apply_overrides(read_yaml(path), overrides, file=str(path))
    return build_scenario(cfg, base_dir=path.parent, source=path, with_visuals=with_visuals)


def build_scenario(
    cfg: Mapping[str, Any],
    *,
    base_dir: str | os.PathLike[str] | None = None,
    source: str | os.PathLike[str] | None = None,
    with_visuals: bool = False,
) -> Scenario:
    """Build a scenario from a config mapping (the content of a YAML file).

    Sections are read in a fixed order (model, partition, task, posture, weights,
    simulation, follower, leader, limits, guard, measurement, markers), so the first error
    reported is always the same; ``Scenario.config`` is the resolved config in that order.

    Args:
        cfg: The config.
        base_dir: Folder that relative paths start from (default: the working folder).
        source: The config's file, named in errors.
        with_visuals: Also load the visual model (for the viewer).

    Raises:
        ConfigError: Any invalid value, located by file and dotted key.
        ModelError: The model cannot be loaded.
    """
    file = str(source) if source is not None else None
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    check_keys(cfg, file)
    r = Reader(cfg, file)
    resolved: dict[str, Any] = {
        k: copy.deepcopy(cfg[k]) for k in ("name", "description") if k in cfg
    }

    robot, resolved["model"] = build_robot(r, base, with_visuals)
    model = robot.model
    problem = build_problem(r, model)
    resolved.update(problem.resolved())
    sim = build_simulation(r, model, len(problem.targets) * problem.target_duration)
    resolved["simulation"] = sim.resolved()

    follower, resolved["follower"] = build_follower(r, problem, sim.damping, dt=sim.dt, base=base)
    lead = build_leader(
        r, problem, sim.damping, follower, base=base, dt=sim.dt, duration=sim.duration
    )
    resolved["leader"] = lead.resolved
    sim.set_initial(model, lead.initial)
    gains = problem.posture.gains[problem.partition.active_idx]
    warn_conditions(follower, problem.gain, gains, file)

    observed, resolved["limits"] = build_limits(r, model, problem.partition)
    if observed is not None:
        check_initial(r, sim.q0, observed, sim.initial)
    saturation = resolved["limits"]["saturation"]
    controller, resolved["guard"] = build_guard(
        r, lead.follower, observed, problem.partition, sim.dt, saturation
    )
    sensor = r.section("simulation").get("measurement")
    measurement = build_measurement(r, sensor, problem.task.dim, sim.dt)
    if measurement is not None and sensor is not None:
        resolved["simulation"]["measurement"] = copy.deepcopy(dict(sensor))
    n_diag = len(controller.diagnostic_names)
    floats = row_floats(model.nq, model.nv, problem.task.dim, n_diag, measurement is not None)
    too_big = memory_problem(round(sim.duration / sim.dt) + 1, floats)
    if too_big:
        raise r.error("simulation.duration", too_big)
    markers = build_markers(r, model)
    if markers is not None:
        resolved["markers"] = markers
    out_of_reach = check_reach(problem, sim.q0, file)
    speed_limit = None
    if observed is not None and lead.leader.keeps_speed_limits:
        speed_limit = observed.velocity[: problem.partition.n_leader].copy()

    return Scenario(
        robot=robot,
        partition=problem.partition,
        task=problem.task,
        posture=problem.posture,
        leader=lead.leader,
        follower=lead.follower,
        targets=problem.targets,
        target_duration=problem.target_duration,
        dt=sim.dt,
        duration=sim.duration,
        q0=sim.q0,
        measurement=measurement,
        config=resolved,
        source=Path(source) if source else None,
        controller=controller,
        leader_speed_limit=speed_limit,
        out_of_reach=out_of_reach,
    )
