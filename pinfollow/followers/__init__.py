"""Follower agents: the intent filter of eq. 6 and the paper's comparison conditions.

One class a file; each declares its config name, the paper's condition it is and its
parameters (:mod:`pinfollow.followers.base` holds the contract). The paper's conditions
(section V): PC = :class:`IntentFilterFollower` (eq. 6), PC-S =
:class:`SynergyOnlyFollower` (no null-space term), PC-N = :class:`NullspaceOnlyFollower`
(``v_F = 0``), FE = :class:`FixedFollower`, SS = :class:`LinearSynergyFollower`, HC =
:class:`CentralizedFollower` (knows ``v_L``, eq. 4). :data:`FOLLOWERS` finds every type of
this package by itself.

Layer: imports :mod:`pinfollow.agents`, :mod:`pinfollow.law`, :mod:`pinfollow.fast` and
:mod:`pinfollow.errors`.
"""

from .base import CONDITIONS, Follower
from .centralized import CentralizedFollower
from .fixed import FixedFollower
from .intent_filter import IntentFilterFollower
from .linear_synergy import LinearSynergyFollower
from .nullspace_only import NullspaceOnlyFollower
from .registry import FOLLOWER_KEYS, FOLLOWERS
from .synergy_only import SynergyOnlyFollower

__all__ = [
    "CONDITIONS",
    "FOLLOWERS",
    "FOLLOWER_KEYS",
    "CentralizedFollower",
    "FixedFollower",
    "Follower",
    "IntentFilterFollower",
    "LinearSynergyFollower",
    "NullspaceOnlyFollower",
    "SynergyOnlyFollower",
]
