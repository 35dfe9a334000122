"""Typed reads out of a config mapping, each failure a ConfigError at its dotted key.

An explicit ``null`` is the same as leaving a key out: an optional key takes its default,
a required key is reported as missing.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

from ..errors import ConfigError, PinfollowError, suggest

#: Marks a key without a default (a required key).
REQUIRED: Any = ...


def kind(value: Any) -> str:
    """Describe a value for an error message (``"the string 'x'"``, ``"nothing"``)."""
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, Mapping):
        return "a mapping"
    return type(value).__name__


class Reader:
    """Reads values out of the config dict, raising located ConfigErrors.

    Attributes:
        cfg: The whole config mapping.
        file: The config file, or ``None`` for a config given as a mapping.
    """

    def __init__(self, cfg: Mapping[str, Any], file: str | None):
        self.cfg = cfg
        self.file = file

    def error(self, key: str, problem: str) -> ConfigError:
        """A ConfigError at ``key`` of this config's file."""
        return ConfigError(problem, key=key, file=self.file)

    def section(self, name: str, required: bool = True) -> dict[str, Any]:
        """The mapping of a top-level section (``{}`` for an absent optional one)."""
        value = self.cfg.get(name)
        if value is None:
            if required:
                raise self.error(name, "missing section")
            return {}
        if not isinstance(value, Mapping):
            raise self.error(name, f"expected a mapping, got {kind(value)}")
        return dict(value)

    def get(
        self, sec: str, key: str, default: Any = REQUIRED, *, cfg: Mapping | None = None
    ) -> Any:
        """The raw value of ``sec.key``, or ``default`` when it is absent or null.

        Args:
            sec: The section's name (also the start of the dotted key).
            key: The key inside the section.
            default: The value of an absent key; without it the key is required (and
                so is the section).
            cfg: The section's mapping, when already read (else it is looked up).

        Raises:
            ConfigError: A required key (or section) is absent or null.
        """
        section = self.section(sec, required=default is REQUIRED) if cfg is None else cfg
        value = section.get(key)
        if value is None:
            if default is REQUIRED:
                raise self.error(f"{sec}.{key}", "missing key")
            return default
        return value

    def number(
        self,
        key: str,
        value: Any,
        *,
        positive: bool = False,
        minimum: float | None = None,
        allow_inf: bool = False,
    ) -> float:
        """A finite number (or ``inf`` with ``allow_inf``; YAML ``.inf`` or ``"inf"``)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            if (
                isinstance(value, str)
                and value.strip().lower() in ("inf", ".inf", "infinity")
                and allow_inf
            ):
                return math.inf
            raise self.error(key, f"expected a number, got {kind(value)}")
        try:
            v = float(value)
        except OverflowError:  # an integer beyond the float range
            digits = int(int(value).bit_length() * 0.30103) + 1
            raise self.error(
                key, f"expected a finite number, got an integer of about {digits} digits"
            ) from None
        if math.isnan(v) or (math.isinf(v) and not allow_inf):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if positive and not v > 0:
            raise self.error(key, f"expected a positive number, got {value!r}")
        if minimum is not None and v < minimum:
            raise self.error(key, f"expected a number >= {minimum:g}, got {value!r}")
        return v

    def count(self, key: str, value: Any) -> int:
        """An integer >= 0 (booleans are not integers here)."""
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise self.error(key, f"expected an integer >= 0, got {kind(value)}")
        return value

    def flag(self, key: str, value: Any) -> bool:
        """``true`` or ``false``."""
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {kind(value)}")
        return value

    def string(self, key: str, value: Any, choices: Sequence[str] | None = None) -> str:
        """A string, one of ``choices`` if given (with a suggestion when it is not)."""
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {kind(value)}")
        if choices is not None and value not in choices:
            raise self.error(
                key,
                f"expected one of {', '.join(choices)}; got {value!r}.{suggest(value, choices)}",
            )
        return value

    def names(self, key: str, value: Any) -> list[str]:
        """A list of joint names (a single name counts as a list of one)."""
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.error(key, f"expected a list of joint names, got {kind(value)}")
        return list(value)

    def mapping(self, key: str, value: Any) -> dict[str, Any]:
        """A mapping, its keys as strings."""
        if not isinstance(value, Mapping):
            raise self.error(key, f"expected a mapping of joint name to value, got {kind(value)}")
        return {str(k): v for k, v in value.items()}

    def known_keys(self, key: str, value: Mapping[str, Any], keys: Sequence[str]) -> None:
        """Reject a key of the mapping at ``key`` that is not in ``keys``, with a suggestion."""
        for k in value:
            if k not in keys:
                raise self.error(
                    f"{key}.{k}", f"unknown key.{suggest(k, keys)} Keys: {', '.join(keys)}"
                )

    def joint_numbers(
        self, key: str, value: Any, *, minimum: float | None = None, allow_inf: bool = False
    ) -> dict[str, float | list[float]]:
        """Joint name → a number, or a list of numbers (one per coordinate of the joint)."""
        out: dict[str, float | list[float]] = {}
        for name, v in self.mapping(key, value).items():
            if isinstance(v, list):
                out[name] = [
                    self.number(f"{key}.{name}", x, minimum=minimum, allow_inf=allow_inf) for x in v
                ]
            else:
                out[name] = self.number(f"{key}.{name}", v, minimum=minimum, allow_inf=allow_inf)
        return out

    def only_active(self, key: str, values: Mapping[str, Any], active: Sequence[str]) -> None:
        """Every joint named in ``values`` must be a leader or follower joint."""
        for name in values:
            if name not in active:
                raise self.error(
                    f"{key}.{name}",
                    "weights are for the leader and follower joints only; "
                    f"{name!r} is neither.{suggest(name, active)} "
                    f"Active joints: {', '.join(active)}",
                )


@contextmanager
def located(reader: Reader, key: str) -> Iterator[None]:
    """Turn a PinfollowError raised inside into a ConfigError at ``key``.

    ConfigErrors (already located) and other exceptions pass through unchanged.
    """
    try:
        yield
    except ConfigError:
        raise
    except PinfollowError as exc:
        raise reader.error(key, str(exc)) from exc
