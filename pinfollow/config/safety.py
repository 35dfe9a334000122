"""Safety settings: ``limits:``, ``guard:`` and the simulated sensor ``simulation.measurement``."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..control.controller import Controller
from ..control.guard import DEFAULT_MAX_FAULTS, SATURATION_STRATEGIES, Guard, GuardSettings
from ..errors import PinfollowError
from ..followers.base import Follower
from ..law.limits import JointLimits, joint_limits
from ..law.partition import JointPartition
from ..sim.noise import MeasurementModel
from .reader import Reader, kind

#: The defaults of ``guard:`` and ``limits.saturation``: those of :class:`GuardSettings`.
GUARD_DEFAULTS: dict[str, Any] = {
    f.name: f.default for f in dataclasses.fields(GuardSettings) if f.name != "nominal_dt"
}
__all__ = ["DEFAULT_MAX_FAULTS", "GUARD_DEFAULTS", "MEASUREMENT_KEYS"]
#: Keys of ``simulation.measurement`` (the simulated task-velocity sensor).
MEASUREMENT_KEYS = ("noise", "bias", "delay", "dropout", "seed")


def build_limits(
    r: Reader, model: Any, partition: JointPartition
) -> tuple[JointLimits | None, dict[str, Any]]:
    """``limits:``: the URDF's limits of the active joints with overrides.

    Returns:
        The limits of the leader then follower joints (``None`` when disabled), and the
        resolved section (with the validated ``saturation`` the guard applies).

    Raises:
        ConfigError: An invalid key, a joint that is not active, lower > upper.
    """
    sec = r.section("limits", required=False)
    enabled = r.flag("limits.enabled", r.get("limits", "enabled", True, cfg=sec))
    saturation = r.string(
        "limits.saturation",
        r.get("limits", "saturation", GUARD_DEFAULTS["saturation"], cfg=sec),
        SATURATION_STRATEGIES,
    )
    active = partition.leader_names + partition.follower_names
    position: dict[str, list[float]] = {}
    for name, value in r.mapping("limits.position", sec.get("position") or {}).items():
        key = f"limits.position.{name}"
        r.only_active("limits.position", {name: value}, active)
        if not isinstance(value, list) or len(value) != 2:
            raise r.error(key, f"expected [lower, upper] (two numbers), got {kind(value)}")
        lo, hi = (r.number(key, v, allow_inf=True) for v in value)
        if not lo <= hi:
            raise r.error(key, f"expected lower <= upper, got [{lo:g}, {hi:g}]")
        position[name] = [lo, hi]
    velocity: dict[str, float] = {}
    for name, value in r.mapping("limits.velocity", sec.get("velocity") or {}).items():
        r.only_active("limits.velocity", {name: value}, active)
        velocity[name] = r.number(f"limits.velocity.{name}", value, positive=True, allow_inf=True)
    margin = r.number("limits.margin", r.get("limits", "margin", 0.0, cfg=sec), minimum=0.0)
    resolved = {
        "enabled": enabled,
        "position": position,
        "velocity": velocity,
        "margin": margin,
        "saturation": saturation,
    }
    if not enabled:
        return None, resolved
    try:
        return joint_limits(model, active, position, velocity, margin), resolved
    except PinfollowError as exc:
        raise r.error("limits", str(exc)) from None


def check_initial(
    r: Reader, q0: np.ndarray, limits: JointLimits, initial: Mapping[str, Any]
) -> None:
    """The initial configuration must lie inside the position limits.

    Raises:
        ConfigError: At ``simulation.initial.<joint>`` (or ``simulation.initial`` for a
            joint left at its neutral value) for the first joint outside its limits.
    """
    for name in limits.violations(q0):
        i = limits.names.index(name)
        value = q0[limits.q_index[i]]
        where = "simulation.initial." + name if name in initial else "simulation.initial"
        raise r.error(
            where,
            f"expected {name} within its position limits [{limits.lower[i]:g}, "
            f"{limits.upper[i]:g}] (URDF or limits.position), got {value:g}"
            + ("" if name in initial else " (its neutral value; give an initial value)"),
        )


def build_guard(
    r: Reader,
    follower: Follower,
    observed: JointLimits | None,
    partition: JointPartition,
    dt: float,
    saturation: str,
) -> tuple[Controller, dict[str, Any]]:
    """``guard:`` → the follower's controller: behind a :class:`Guard` unless disabled.

    Args:
        r: The config's reader.
        follower: The follower to guard.
        observed: Limits of the leader then follower joints (``None``: no limits).
        partition: Leader and follower joints.
        dt: The nominal time step [s].
        saturation: ``limits.saturation``, validated.

    Returns:
        The controller (a :class:`Guard`, or a plain :class:`Controller` with the guard
        disabled) and the resolved ``guard`` section.
    """
    sec = r.section("guard", required=False)

    def value(key: str) -> Any:
        return r.get("guard", key, GUARD_DEFAULTS.get(key, True), cfg=sec)

    enabled = r.flag("guard.enabled", value("enabled"))
    n_faults = r.count("guard.max_consecutive_faults", value("max_consecutive_faults"))
    speed = sec.get("max_task_speed")
    settings = GuardSettings(
        nominal_dt=dt,
        max_dt_factor=r.number("guard.max_dt_factor", value("max_dt_factor"), minimum=1.0),
        max_consecutive_faults=n_faults,
        range_tolerance=r.number(
            "guard.range_tolerance", value("range_tolerance"), minimum=0.0, allow_inf=True
        ),
        max_task_speed=None
        if speed is None
        else r.number("guard.max_task_speed", speed, positive=True, allow_inf=True),
        task_speed_factor=r.number(
            "guard.task_speed_factor", value("task_speed_factor"), minimum=1.0
        ),
        singular_threshold=r.number(
            "guard.singular_threshold", value("singular_threshold"), minimum=0.0
        ),
        saturation=saturation,
        stall_window=r.number("guard.stall_window", value("stall_window"), positive=True),
    )
    resolved = {
        "enabled": enabled,
        "max_consecutive_faults": n_faults,
        "max_dt_factor": settings.max_dt_factor,
        "range_tolerance": settings.range_tolerance,
        "max_task_speed": settings.max_task_speed,
        "task_speed_factor": settings.task_speed_factor,
        "singular_threshold": settings.singular_threshold,
        "stall_window": settings.stall_window,
    }
    if not enabled:
        return Controller(follower), resolved
    limits = None if observed is None else _follower_limits(observed, partition.n_leader)
    return Guard(follower, settings, limits=limits, observed=observed), resolved


def _follower_limits(observed: JointLimits, n_leader: int) -> JointLimits:
    """The follower joints' part of the limits of the leader then follower joints."""
    return JointLimits(
        names=observed.names[n_leader:],
        q_index=observed.q_index[n_leader:].copy(),
        lower=observed.lower[n_leader:].copy(),
        upper=observed.upper[n_leader:].copy(),
        velocity=observed.velocity[n_leader:].copy(),
        margin=observed.margin,
    )


def build_measurement(r: Reader, value: Any, dim: int, dt: float) -> MeasurementModel | None:
    """``simulation.measurement``: noise, bias, delay, dropout and seed of the ẋ sensor.

    Returns:
        The sensor model, or ``None`` for a perfect sensor (none configured, or all zero).
    """
    if value is None:
        return None
    key = "simulation.measurement"
    spec = r.mapping(key, value)
    r.known_keys(key, spec, MEASUREMENT_KEYS)

    def setting(name: str, default: Any) -> Any:
        return r.get(key, name, default, cfg=spec)

    def per_axis(name: str, minimum: float | None) -> list[float]:
        v = setting(name, 0.0)
        full = f"{key}.{name}"
        values = v if isinstance(v, list) else [v]
        if len(values) not in (1, dim):
            raise r.error(full, f"expected a number or {dim} numbers (one per task axis)")
        return [r.number(full, x, minimum=minimum) for x in values]

    seed = r.count(f"{key}.seed", setting("seed", 0))
    dropout = r.number(f"{key}.dropout", setting("dropout", 0.0), minimum=0.0)
    if dropout >= 1:
        raise r.error(f"{key}.dropout", f"expected a probability below 1, got {dropout:g}")
    delay = r.number(f"{key}.delay", setting("delay", 0.0), minimum=0.0)
    try:
        model = MeasurementModel(
            dim,
            dt,
            noise=per_axis("noise", 0.0),
            bias=per_axis("bias", None),
            delay=delay,
            dropout=dropout,
            seed=seed,
        )
    except PinfollowError as exc:
        raise r.error(key, str(exc)) from None
    return None if model.is_identity else model
