"""The leader types: built-in ones by name (found in this package), a user's by import path."""

from __future__ import annotations

from ..agents.registry import TypeRegistry
from .base import Leader

#: Keys every ``leader:`` section has, whatever the type.
LEADER_KEYS = ("type", "weights", "module_path")

#: The leader types (:class:`~pinfollow.agents.registry.TypeRegistry`): every class of a module of
#: :mod:`pinfollow.leaders` that sets its own ``type_name``.
LEADERS: TypeRegistry[Leader] = TypeRegistry(
    Leader,  # type: ignore[type-abstract]  # the abstract base is the point
    "pinfollow.leaders",
    "leader",
    LEADER_KEYS,
)
