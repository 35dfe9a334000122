"""The sections and keys a config may have; anything else is rejected with a suggestion."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError, suggest

#: Allowed keys per section (None: the section is a free mapping by joint name).
SCHEMA: dict[str, dict[str, Any] | None] = {
    "name": None,
    "description": None,
    "model": {
        "urdf": str,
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
    "leader": {
        "type": str,
        "assumes": str,
        "weights": dict,
        "participant": dict,
        "recording": str,
    },
    "follower": {
        "type": str,
        "alpha": float,
        "weights": dict,
        "synergy": dict,
        "initial_estimate": list,
    },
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
        for key in value:
            if key not in keys:
                raise ConfigError(
                    f"unknown key.{suggest(str(key), keys)} Keys of {sec}: {', '.join(keys)}",
                    key=f"{sec}.{key}",
                    file=file,
                )
