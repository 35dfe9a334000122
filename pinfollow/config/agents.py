"""``follower:`` and ``leader:`` → the two agents, from their classes' declarations.

An agent section has the keys every agent has (``type``, ``weights``, ``module_path``)
and the parameters its type declares (:attr:`pinfollow.Follower.parameters`); the keys of
the other built-in types are accepted and kept (for a later change of type), anything
else is an unknown key with a suggestion. ``type`` is a built-in name
(:data:`pinfollow.followers.FOLLOWERS`, :data:`pinfollow.leaders.LEADERS`) or the import
path ``package.module:Class`` of a user's subclass of :class:`pinfollow.Follower`
(:class:`pinfollow.Leader`), whose module is imported from ``sys.path`` or else from the
folders of ``module_path`` (default: the config's folder).
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ..agents.base import AgentContext
from ..agents.parameters import Parameter
from ..agents.registry import TypeRegistry, declared_parameters, is_import_path
from ..errors import AgentTypeError, ConfigError, PinfollowError, PinfollowWarning, suggest
from ..followers.base import Follower
from ..followers.registry import FOLLOWERS
from ..law.inverse import Damping
from ..leaders.base import Leader
from ..leaders.registry import LEADERS
from .problem import Problem, joint_weights
from .reader import Reader, kind, located

#: The built-in leader types, in order.
LEADER_TYPES = tuple(LEADERS.names())
#: The built-in follower types, in order.
FOLLOWER_TYPES = tuple(FOLLOWERS.names())
#: The default types of a section without ``type``.
DEFAULT_FOLLOWER, DEFAULT_LEADER = "intent-filter", "paper"

A = TypeVar("A", Follower, Leader)


@dataclass
class AgentSection:
    """An agent section read against its type's declaration.

    Attributes:
        cls: The agent's class.
        params: Its declared parameters, validated, defaults filled in.
        resolved: The resolved section (what ``config.yaml`` of a run holds).
        registry: The registry of this kind of agent.
        search: Folders a user's module is imported from (``module_path``).
        plugin: Whether the type is a user's import path.
    """

    cls: Any
    params: dict[str, Any]
    resolved: dict[str, Any]
    registry: TypeRegistry[Any]
    search: list[Path] = field(default_factory=list)
    plugin: bool = False


def agent_type(
    r: Reader,
    section: str,
    sec: Mapping[str, Any],
    registry: TypeRegistry[Any],
    default_type: str,
    base: Path,
) -> AgentSection:
    """Resolve a section's type and check its keys against the type's declaration.

    Returns:
        The section with its class; :func:`read_parameters` then reads the values.

    Raises:
        ConfigError: At ``<section>.type`` for an unknown type or an import path that
            cannot be used; at ``<section>.<key>`` for an unknown key.
    """
    spec = r.string(f"{section}.type", r.get(section, "type", default_type, cfg=sec))
    plugin = is_import_path(spec)
    search = _module_path(r, section, sec, base)
    try:
        cls = registry.resolve(spec, search)
    except AgentTypeError as exc:
        raise r.error(f"{section}.type", str(exc)) from exc
    params_decl = declared_parameters(cls)
    common = registry.common_keys
    own = [p.name for p in params_decl]
    kept = [k for k in registry.parameter_names() if k not in own]
    for key in sec:
        if key not in (*common, *own, *kept):
            allowed = [*common, *own]
            raise r.error(
                f"{section}.{key}",
                f"unknown key of a {spec} {section}.{suggest(str(key), allowed)} "
                f"Its keys: {', '.join(allowed)}",
            )
    return AgentSection(cls, {}, {"type": spec}, registry, search, plugin)


def read_parameters(
    r: Reader, section: str, sec: Mapping[str, Any], agent: AgentSection, base: Path
) -> None:
    """Read the declared parameters of ``agent`` (its ``params``; ``resolved`` too).

    Raises:
        ConfigError: At ``<section>.<name>`` for a missing or bad value.
    """
    spec = agent.resolved["type"]
    params_decl = declared_parameters(agent.cls)
    for p in params_decl:
        agent.params[p.name] = read_parameter(r, section, p, sec.get(p.name), base, spec)
    agent.resolved.update((k, copy.deepcopy(v)) for k, v in agent.params.items() if v is not None)
    own = [p.name for p in params_decl]
    # the other types' parameters: kept as given, for a later change of type
    for key in agent.registry.parameter_names():
        if key not in own and sec.get(key) is not None:
            agent.resolved[key] = copy.deepcopy(sec[key])
    if agent.plugin:
        agent.resolved["module_path"] = [str(f) for f in agent.search]


def _module_path(r: Reader, section: str, sec: Mapping[str, Any], base: Path) -> list[Path]:
    """``<section>.module_path``: folders of a user's module (default: the config's folder)."""
    key = f"{section}.module_path"
    value = sec.get("module_path")
    if value is None:
        return [base.resolve()]
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise r.error(key, f"expected a list of folders, got {kind(value)}")
    folders = [(base / v).resolve() for v in value]
    for folder in folders:
        if not folder.is_dir():
            raise r.error(key, f"not a folder: {folder}")
    return folders


def read_parameter(r: Reader, section: str, p: Parameter, value: Any, base: Path, spec: str) -> Any:
    """A declared parameter's value, validated against its declaration.

    Raises:
        ConfigError: At ``<section>.<name>``: a required key missing, a value of the
            wrong kind or out of range, or what its ``resolve`` refused.
    """
    key = f"{section}.{p.name}"
    if value is None:
        if p.required:
            raise r.error(key, f"missing key ({section} type {spec!r} needs it)")
        value = copy.deepcopy(p.default)
        if value is None:
            return None
    elif p.kind == "number":
        value = r.number(key, value, positive=p.positive, minimum=p.minimum, allow_inf=p.allow_inf)
    elif p.kind == "integer":
        value = r.count(key, value)
    elif p.kind == "flag":
        value = r.flag(key, value)
    elif p.kind == "string":
        value = r.string(key, value)
    elif p.kind == "choice":
        value = r.string(key, value, p.choices)
    elif p.kind == "mapping":
        if not isinstance(value, Mapping):
            raise r.error(key, f"expected a mapping, got {kind(value)}")
        value = {str(k): copy.deepcopy(v) for k, v in value.items()}
    elif p.kind == "numbers":
        if not isinstance(value, list):
            raise r.error(key, f"expected a list of numbers, got {kind(value)}")
        value = [r.number(key, v, allow_inf=p.allow_inf) for v in value]
    elif p.kind == "path":
        value = str((base / r.string(key, value)).resolve())
    if p.resolve is not None:
        with located(r, key):
            value = p.resolve(value)
    return value


def build_agent(section: AgentSection, ctx: AgentContext, r: Reader, what: str) -> Any:
    """``cls.from_config(ctx, params)``; a user's class failing is reported at ``<what>.type``.

    Raises:
        ConfigError: What ``from_config`` raised on purpose (already located), a
            PinfollowError (at ``<what>.type``), or for a user's class any exception.
    """
    cls = section.cls
    try:
        agent = cls.from_config(ctx, section.params)
    except ConfigError:
        raise
    except PinfollowError as exc:
        raise r.error(f"{what}.type", f"{section.resolved['type']}: {exc}") from exc
    except Exception as exc:
        if not section.plugin:
            raise
        raise r.error(
            f"{what}.type",
            f"building {section.resolved['type']} failed: {type(exc).__name__}: {exc}",
        ) from exc
    return agent


def _context(
    r: Reader,
    problem: Problem,
    damping: Damping,
    dt: float,
    base: Path,
    section: str,
    sec: Mapping[str, Any],
    follower: Follower | None = None,
    duration: float = math.inf,
) -> tuple[AgentContext, dict[str, Any]]:
    """The build context of an agent section, and its ``weights`` by joint name."""
    over = joint_weights(r, f"{section}.weights", sec.get("weights"), problem.active)
    weights = problem.weight_vector(r, f"{section}.weights", over)
    ctx = AgentContext(
        model=problem.model,
        partition=problem.partition,
        task=problem.task,
        posture=problem.posture,
        weights=weights,
        weights_by_name={**problem.weights, **over},
        reference=problem.reference,
        posture_gains=problem.posture_gains,
        gain=problem.gain,
        damping=damping,
        dt=dt,
        duration=duration,
        base_dir=base,
        file=r.file,
        section=section,
        follower=follower,
    )
    return ctx, over


def build_follower(
    r: Reader, problem: Problem, damping: Damping, *, dt: float, base: Path
) -> tuple[Follower, dict[str, Any]]:
    """``follower:`` → the follower agent and its resolved section.

    Raises:
        ConfigError: An unknown type or key, an import path that cannot be used, a
            value its declaration refuses, invalid weights.
    """
    sec = r.section("follower")
    agent = agent_type(r, "follower", sec, FOLLOWERS, DEFAULT_FOLLOWER, base)
    ctx, over = _context(r, problem, damping, dt, base, "follower", sec)
    read_parameters(r, "follower", sec, agent, base)
    follower = build_agent(agent, ctx, r, "follower")
    if not isinstance(follower, Follower):
        raise r.error("follower.type", f"from_config returned {type(follower).__name__}")
    resolved = {**agent.resolved, "weights": over}
    return follower, resolved


@dataclass
class LeaderSection:
    """The leader of ``leader:`` and what it changes in the scenario.

    Attributes:
        leader: The leader agent.
        follower: The follower (a simulated participant with a centralized follower
            moves the follower joints itself, so this may replace the configured one).
        resolved: The resolved ``leader`` section.
        initial: Initial values by joint name the leader imposes (a recording's start).
    """

    leader: Leader
    follower: Follower
    resolved: dict[str, Any]
    initial: dict[str, float] = field(default_factory=dict)


def build_leader(
    r: Reader,
    problem: Problem,
    damping: Damping,
    follower: Follower,
    *,
    base: Path,
    dt: float,
    duration: float = np.inf,
) -> LeaderSection:
    """``leader:`` → the leader agent (``paper``, ``simulated-human``, ``recorded`` …).

    Args:
        r: The config's reader.
        problem: Partition, task, posture and weights.
        damping: Damping of the inverses near singularities.
        follower: The configured follower (an ``aware`` leader plans with its synergy).
        base: Folder that relative paths (``leader.recording``) start from.
        dt: The simulation's time step [s].
        duration: The simulation's length [s] (a recording is read up to its end).

    Raises:
        ConfigError: An unknown type or key, invalid weights, participant or recording.
    """
    sec = r.section("leader", required=False)
    agent = agent_type(r, "leader", sec, LEADERS, DEFAULT_LEADER, base)
    ctx, over = _context(r, problem, damping, dt, base, "leader", sec, follower, duration)
    read_parameters(r, "leader", sec, agent, base)
    leader = build_agent(agent, ctx, r, "leader")
    if not isinstance(leader, Leader):
        raise r.error("leader.type", f"from_config returned {type(leader).__name__}")
    resolved: dict[str, Any] = {**agent.resolved, "weights": over}
    return LeaderSection(
        leader, leader.follower_for(follower), resolved, dict(leader.initial_positions())
    )


def warn_conditions(follower: Follower, gain: float, gains: np.ndarray, file: str | None) -> None:
    """Warn where the follower breaks an assumption of the paper's analysis.

    For the intent filter: α ≤ γ or α ≤ max(K), the paper's sufficient condition for
    convergence fails (:meth:`pinfollow.Follower.assumption_warnings`). Called by the
    scenario builder, so that the warning points at its caller.

    Args:
        follower: The configured follower.
        gain: γ of the task [1/s].
        gains: K of the active joints [1/s].
        file: The config file, named in the message.
    """
    where = f"{file}: " if file else ""
    for message in follower.assumption_warnings(gain, gains):
        warnings.warn(f"{where}{message}", PinfollowWarning, stacklevel=3)


def follower_class(
    cfg: Mapping[str, Any], base_dir: str | Path, file: str | None = None
) -> type[Follower]:
    """The follower class a config names in ``follower.type`` (built-in or import path).

    Raises:
        ConfigError: An unknown type, or an import path that cannot be used.
    """
    r = Reader(cfg, file)
    sec = r.section("follower")
    return agent_type(r, "follower", sec, FOLLOWERS, DEFAULT_FOLLOWER, Path(base_dir)).cls


def agent_classes(
    cfg: Mapping[str, Any], base_dir: str | Path, file: str | None = None
) -> list[type]:
    """The follower and leader classes a config names (built-in or import paths).

    Raises:
        ConfigError: An unknown type, or an import path that cannot be used.
    """
    r = Reader(cfg, file)
    leader = r.section("leader", required=False)
    base = Path(base_dir)
    return [
        follower_class(cfg, base_dir, file),
        agent_type(r, "leader", leader, LEADERS, DEFAULT_LEADER, base).cls,
    ]
