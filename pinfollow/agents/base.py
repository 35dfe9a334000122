"""The common base of every agent, follower or leader: the chain it acts on and how it is built.

A follower (:class:`~pinfollow.followers.base.Follower`) and a leader
(:class:`~pinfollow.leaders.base.Leader`) both act on one chain: the Pinocchio model, the
joint partition, the task and the posture of eq. 3. Each agent type declares, once, its
config name (:attr:`Agent.type_name`) and its parameters (:attr:`Agent.parameters`), and is
built from an :class:`AgentContext` (what a config gives) by :meth:`Agent.from_config`.
"""

from __future__ import annotations

import contextlib
import inspect
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pinocchio as pin

from ..errors import ConfigError, PinfollowError
from ..law.inverse import Damping
from ..law.kinematics import TaskKinematics
from ..law.partition import JointPartition
from ..law.posture import Posture
from ..law.task import FrameTask
from .parameters import Parameter

if TYPE_CHECKING:
    from typing_extensions import Self


class Agent:
    """An agent acting on one chain: the model, the partition, the task and the posture.

    Args:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task frame and axes.
        posture: q̂ and K (eq. 3).

    Attributes:
        kinematics: The agent's own view of the chain (its ``pin.Data``): task position
            and ``J = [J_L J_F]`` at a configuration.
    """

    #: The name of this class as ``follower.type`` / ``leader.type`` in a config;
    #: ``None``: not a config type.
    type_name: ClassVar[str | None] = None
    #: Its config parameters, besides ``type`` and ``weights`` (which every agent has).
    parameters: ClassVar[tuple[Parameter, ...]] = ()

    def __init__(
        self, model: pin.Model, partition: JointPartition, task: FrameTask, posture: Posture
    ):
        self.model = model
        self.partition = partition
        self.task = task
        self.posture = posture
        self.kinematics = TaskKinematics(model, partition, task)

    @classmethod
    def from_config(cls, ctx: AgentContext, params: Mapping[str, Any]) -> Self:
        """Build the agent of a config: ``cls(model, partition, task, posture, **params)``.

        Override it when the constructor needs more of the config (the weights, the task
        gain, the damping, a leader's configured follower: all in ``ctx``) or when a
        parameter needs the model to be checked (raise ``ctx.error(name, problem)``).

        Args:
            ctx: The model, the task, this agent's weights and the rest of the config.
            params: The declared :attr:`parameters`, validated, defaults filled in.
        """
        return cls(ctx.model, ctx.partition, ctx.task, ctx.posture, **params)

    @classmethod
    def description(cls) -> str:
        """One line on what the agent does: the first line of its docstring."""
        doc = inspect.getdoc(cls) or ""
        return doc.strip().splitlines()[0] if doc.strip() else ""


@dataclass(frozen=True)
class AgentContext:
    """What a config gives an agent to be built from (``from_config`` of its class).

    Attributes:
        model: The Pinocchio model.
        partition: Leader and follower joints.
        task: The task frame and axes.
        posture: q̂ and K of the config (eq. 3).
        weights: This agent's W over the active joints (n,): ``weights`` with the
            section's own ``weights`` over it.
        weights_by_name: The same by joint name, as configured (missing joints: 1).
        reference: q̂ by joint name, as configured.
        posture_gains: K by joint name, as configured [1/s].
        gain: γ of the task feedback ``v_L = −γ (x − x_d)`` [1/s].
        damping: Damping of the inverses near singularities.
        dt: The loop's nominal tick [s].
        duration: The run's length [s] (``inf`` when not known, e.g. on a device).
        base_dir: The folder relative paths of the config resolve against.
        file: The config file (named in errors), or ``None``.
        section: ``"follower"`` or ``"leader"``: the start of every key in errors.
        follower: For a leader: the configured follower (``None`` when building one).
    """

    model: pin.Model
    partition: JointPartition
    task: FrameTask
    posture: Posture
    weights: np.ndarray
    weights_by_name: Mapping[str, Any]
    reference: Mapping[str, Any]
    posture_gains: Mapping[str, Any]
    gain: float
    damping: Damping
    dt: float
    base_dir: Path
    file: str | None = None
    duration: float = math.inf
    section: str = "follower"
    follower: Agent | None = None

    def key(self, name: str) -> str:
        """The dotted key of a parameter: ``follower.alpha``."""
        return f"{self.section}.{name}"

    def error(self, name: str, problem: str) -> ConfigError:
        """A :class:`~pinfollow.errors.ConfigError` at ``<section>.<name>`` of the config."""
        return ConfigError(problem, key=self.key(name), file=self.file)

    @contextlib.contextmanager
    def located(self, name: str) -> Iterator[None]:
        """Report a PinfollowError raised inside as a ConfigError at ``<section>.<name>``."""
        try:
            yield
        except ConfigError:
            raise
        except PinfollowError as exc:
            raise self.error(name, str(exc)) from exc
