"""PC-S: the intent filter without its null-space term."""

from __future__ import annotations

from .intent_filter import IntentFilterFollower


class SynergyOnlyFollower(IntentFilterFollower):
    """Eq. 6 line 2 without the null-space term: ``q̇_F = J_F# v_F``.

    The same estimate ``v_F`` as :class:`IntentFilterFollower` (and the same arguments),
    the null-space term off.
    """

    type_name = "synergy-only"
    condition = "PC-S"
    nullspace_term = False
