"""The sections and keys a config may have; anything else is rejected with a suggestion.

The keys of ``follower:`` and ``leader:`` come from the agent classes' declarations: the
keys every agent has, then every parameter a built-in type declares. A section whose
``type`` is an import path (a user's class) is checked by the agent builder instead,
against that class's own declaration.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..agents.parameters import SCHEMA_TYPES
from ..agents.registry import TypeRegistry, declared_parameters, is_import_path
from ..errors import ConfigError, suggest
from ..followers.registry import FOLLOWER_KEYS, FOLLOWERS
from ..leaders.registry import LEADER_KEYS, LEADERS

_COMMON_TYPES = {"type": str, "weights": dict, "module_path": list}


def agent_keys(registry: TypeRegistry[Any], common: tuple[str, ...]) -> dict[str, Any]:
    """The keys of an agent section and their YAML types, from the declarations."""
    keys: dict[str, Any] = {k: _COMMON_TYPES[k] for k in common}
    for cls in registry.types().values():
        for p in declared_parameters(cls):
            keys.setdefault(p.name, SCHEMA_TYPES[p.kind])
    return keys


#: Allowed keys per section (None: the section is a free mapping by joint name).
SCHEMA: dict[str, dict[str, Any] | None] = {
    "name": None,
    "description": None,
    "model": {
        "urdf": str,
        "mjcf": str,
        "osim": str,
        "nonlinear_couplings": str,
        "package_dirs": list,
        "locked": dict,
        "free_flyer": bool,
        "base_placement": dict,
        "attach": list,
    },
    "partition": {"leader": list, "follower": list},
    "task": {"frame": str, "axes": list, "gain": float, "targets": list, "target_duration": float},
    "posture": {"reference": dict, "gains": dict},
    "weights": None,
    "leader": agent_keys(LEADERS, LEADER_KEYS),
    "follower": agent_keys(FOLLOWERS, FOLLOWER_KEYS),
    "simulation": {
        "dt": float,
        "duration": float,
        "initial": dict,
        "damping": dict,
        "measurement": dict,
    },
    "limits": {
        "enabled": bool,
        "position": dict,
        "velocity": dict,
        "margin": float,
        "saturation": str,
    },
    "guard": {
        "enabled": bool,
        "max_consecutive_faults": int,
        "max_dt_factor": float,
        "range_tolerance": float,
        "max_task_speed": float,
        "task_speed_factor": float,
        "singular_threshold": float,
        "stall_window": float,
    },
    # read by `pinfollow fit` only (pinfollow/fit/personalise.py, space.py)
    "fit": {"bounds": dict, "objective": str, "margin": float, "held_out": int, "seed": int},
    # read by `pinfollow ik` and the live marker source (pinfollow/mocap; config/markers.py)
    "markers": {"set": dict, "world": dict},
}


def check_keys(cfg: Mapping[str, Any], file: str | None) -> None:
    """Reject unknown sections and keys, with a suggestion.

    Raises:
        ConfigError: At the first unknown section or key.
    """
    for sec, value in cfg.items():
        if sec not in SCHEMA:
            raise ConfigError(
                f"unknown section.{suggest(str(sec), SCHEMA)} Sections: {', '.join(SCHEMA)}",
                key=str(sec),
                file=file,
            )
        keys = SCHEMA[sec]
        if keys is None or not isinstance(value, Mapping):
            continue
        if sec in ("follower", "leader") and isinstance(value.get("type"), str):
            if is_import_path(value["type"]):  # a user's class: its builder checks the keys
                continue
        for key in value:
            if key not in keys:
                raise ConfigError(
                    f"unknown key.{suggest(str(key), keys)} Keys of {sec}: {', '.join(keys)}",
                    key=f"{sec}.{key}",
                    file=file,
                )
