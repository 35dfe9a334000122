"""PC-N: the intent filter without its synergy term (``v_F = 0``)."""

from __future__ import annotations

from .intent_filter import IntentFilterFollower


class NullspaceOnlyFollower(IntentFilterFollower):
    """Eq. 6 line 2 without the synergy term: ``q̇_F = N_F q̂̇`` (``v_F`` held at zero).

    The same arguments as :class:`IntentFilterFollower`, the synergy term off
    (``alpha`` is accepted and kept, and has no effect; so is ``v_F0``).
    """

    type_name = "nullspace-only"
    condition = "PC-N"
    synergy_term = False
