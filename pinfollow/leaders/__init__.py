"""Leader agents: the model-based leader of eq. 6 line 1, a simulated participant, a recording.

One class a file; each declares its config name and parameters
(:mod:`pinfollow.leaders.base` holds the contract). :data:`LEADERS` finds every type of
this package by itself.

Layer: imports :mod:`pinfollow.followers` (a leader may plan with what its follower
does), :mod:`pinfollow.agents`, :mod:`pinfollow.law` and below.
"""

from .base import LEADER_ASSUMPTIONS, Leader
from .paper import PaperLeader
from .recorded import RecordedLeader
from .registry import LEADER_KEYS, LEADERS
from .simulated_human import SimulatedHuman

__all__ = [
    "LEADERS",
    "LEADER_ASSUMPTIONS",
    "LEADER_KEYS",
    "Leader",
    "PaperLeader",
    "RecordedLeader",
    "SimulatedHuman",
]
