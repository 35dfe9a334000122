"""The leader contract: what the loop and the config use of a leader.

A leader maps the state and its target to its own joint velocities::

    leader.reset()
    qdot_L = leader.command(q, x_d, t)

A leader type is one class in one file of :mod:`pinfollow.leaders` (or of a user's own
module, named in a config by its import path ``package.module:Class``). Like a follower
(:mod:`pinfollow.followers.base`) it declares its config name, its parameters and how it
is built from a config; everything else has a default that suits a leader that only
overrides :meth:`Leader.command`.
"""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..agents.base import Agent
from ..agents.parameters import Parameter

if TYPE_CHECKING:
    from ..followers.base import Follower

#: What a leader may assume about the follower (``leader.assumes``).
LEADER_ASSUMPTIONS = ("paper", "aware")

#: ``leader.assumes``, a parameter of the leaders that plan with a model of the follower.
ASSUMES = Parameter(
    "assumes",
    "choice",
    "`paper`: the leader keeps its rows of the centralized solution, "
    "`q̇_L = J_L# v_L + N_L q̂̇`. `aware`: it plans with what the follower really does when "
    "that is a linear map `q̇_F = S q̇_L` (`fixed`: S = 0, `linear-synergy`), solving eq. 4 "
    "with `J_L + J_F S`; with other followers it is `paper`.",
    default="paper",
    choices=LEADER_ASSUMPTIONS,
)


class Leader(Agent, abc.ABC):
    """A leader agent: commands the leader joints from the state and the target.

    Subclasses override :meth:`command` (the only abstract method). A class that is a
    config type sets :attr:`~pinfollow.agents.base.Agent.type_name`; the constructor
    ``(model, partition, task, posture)``, the parameters, ``from_config`` (the configured
    follower is ``ctx.follower``) and ``description`` come from the common base,
    :class:`~pinfollow.agents.base.Agent`.
    """

    #: Whether the leader models a person, who cannot move a joint faster than its
    #: velocity limit: the loop then scales a command beyond the limits down, direction
    #: kept (:attr:`pinfollow.Scenario.leader_speed_limit`). A replayed recording is not.
    keeps_speed_limits: ClassVar[bool] = False

    def reset(self) -> None:  # noqa: B027 (a hook: a leader without state keeps it)
        """Forget the state of a run (the default leader has none)."""

    @abc.abstractmethod
    def command(self, q: np.ndarray, x_d: np.ndarray, t: float) -> np.ndarray:
        """The leader's tangent velocity (l,) at ``q`` reaching for ``x_d`` at time ``t`` [s]."""

    def follower_for(self, follower: Follower) -> Follower:
        """The follower that runs with this leader.

        ``follower`` itself, unless the leader moves the follower joints itself (a
        simulated participant in condition HC).
        """
        return follower

    def initial_positions(self) -> dict[str, float]:
        """Initial values by joint name the leader imposes (a recording's start): none."""
        return {}
