"""The follower types: built-in ones by name (found in this package), a user's by import path."""

from __future__ import annotations

from ..agents.registry import TypeRegistry, type_name
from .base import CONDITIONS, Follower

#: Keys every ``follower:`` section has, whatever the type.
FOLLOWER_KEYS = ("type", "weights", "module_path")


def _order(cls: type[Follower]) -> tuple[int, str]:
    """The paper's conditions first, in the order of its figures; then by name."""
    cond = cls.condition
    return (CONDITIONS.index(cond) if cond in CONDITIONS else len(CONDITIONS), type_name(cls))


#: The follower types (:class:`~pinfollow.agents.registry.TypeRegistry`): every class of a module
#: of :mod:`pinfollow.followers` that sets its own ``type_name``.
FOLLOWERS: TypeRegistry[Follower] = TypeRegistry(
    Follower,  # type: ignore[type-abstract]  # the abstract base is the point
    "pinfollow.followers",
    "follower",
    FOLLOWER_KEYS,
    order=_order,
)
