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
import inspect
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pinocchio as pin

from ..kinematics import TaskKinematics
from ..parameters import AgentContext, Parameter
from ..partition import JointPartition
from ..posture import Posture
from ..task import FrameTask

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


class Leader(abc.ABC):
    """A leader agent: commands the leader joints from the state and the target.

    Subclasses override :meth:`command` (the only abstract method). A class that is a
    config type sets :attr:`type_name`.

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task frame and axes.
        posture: q̂ and K (eq. 3).

    Attributes:
        kinematics: The leader's own view of the chain (its ``pin.Data``).
    """

    #: The name of this class as ``leader.type`` in a config; ``None``: not a config type.
    type_name: ClassVar[str | None] = None
    #: Its config parameters, besides ``type`` and ``weights`` (which every leader has).
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    #: Whether the leader models a person, who cannot move a joint faster than its
    #: velocity limit: the loop then scales a command beyond the limits down, direction
    #: kept (:attr:`pinfollow.Scenario.leader_speed_limit`). A replayed recording is not.
    keeps_speed_limits: ClassVar[bool] = False

    def __init__(
        self, model: pin.Model, partition: JointPartition, task: FrameTask, posture: Posture
    ):
        self.model = model
        self.partition = partition
        self.task = task
        self.posture = posture
        self.kinematics = TaskKinematics(model, partition, task)

    @classmethod
    def from_config(cls, ctx: AgentContext, params: Mapping[str, Any]) -> Leader:
        """Build the leader of a config: ``cls(model, partition, task, posture, **params)``.

        Override it when the constructor needs more of the config (the weights, the task
        gain, the configured follower: all in ``ctx``).

        Args:
            ctx: The model, the task, this leader's weights, the configured follower.
            params: The declared :attr:`parameters`, validated, defaults filled in.
        """
        return cls(ctx.model, ctx.partition, ctx.task, ctx.posture, **params)

    @classmethod
    def description(cls) -> str:
        """One line on what the leader does: the first line of its docstring."""
        doc = inspect.getdoc(cls) or ""
        return doc.strip().splitlines()[0] if doc.strip() else ""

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
