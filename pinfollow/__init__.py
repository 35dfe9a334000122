"""pinfollow: intent-aware leader-follower control of kinematically redundant chains.

The controller of Khoramshahi, Morel and Jarrassé, "Intent-aware control in kinematically
redundant systems: Towards collaborative wearable robots" (ICRA 2021), on Pinocchio.
"""

from .agents.base import AgentContext
from .agents.parameters import Parameter
from .config import PinfollowWarning, build_scenario, load_config
from .control.controller import Controller
from .control.guard import Guard, GuardSettings
from .errors import (
    AgentTypeError,
    ClusterError,
    ConfigError,
    EnvironmentMismatchError,
    IncompleteRunError,
    InputChangedError,
    MeasurementError,
    ModelError,
    OutputError,
    PacketError,
    PartitionError,
    PinfollowError,
    RecordingError,
    Terminated,
    UnknownFrameError,
    UnknownJointError,
    ViewerError,
    ViewerUnavailableError,
)
from .followers import (
    CentralizedFollower,
    FixedFollower,
    Follower,
    IntentFilterFollower,
    LinearSynergyFollower,
    NullspaceOnlyFollower,
    SynergyOnlyFollower,
)
from .law.inverse import Damping, WeightedInverse, weighted_pseudoinverse
from .law.partition import JointPartition, tangent_vector
from .law.posture import Posture, posture_from_names
from .law.task import FrameTask
from .leaders import Leader, PaperLeader, RecordedLeader, SimulatedHuman
from .models.robot import Robot, load_robot
from .sim.loop import simulate
from .sim.metrics import compute_metrics
from .sim.scenario import Scenario
from .sim.trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "AgentContext",
    "AgentTypeError",
    "CentralizedFollower",
    "ClusterError",
    "ConfigError",
    "Controller",
    "Damping",
    "EnvironmentMismatchError",
    "FixedFollower",
    "Follower",
    "FrameTask",
    "Guard",
    "GuardSettings",
    "IncompleteRunError",
    "InputChangedError",
    "IntentFilterFollower",
    "JointPartition",
    "Leader",
    "LinearSynergyFollower",
    "MeasurementError",
    "ModelError",
    "NullspaceOnlyFollower",
    "OutputError",
    "PacketError",
    "PaperLeader",
    "Parameter",
    "PartitionError",
    "PinfollowError",
    "PinfollowWarning",
    "Posture",
    "RecordedLeader",
    "RecordingError",
    "Robot",
    "Scenario",
    "SimulatedHuman",
    "SynergyOnlyFollower",
    "Terminated",
    "Trajectory",
    "UnknownFrameError",
    "UnknownJointError",
    "ViewerError",
    "ViewerUnavailableError",
    "WeightedInverse",
    "build_scenario",
    "compute_metrics",
    "load_config",
    "load_robot",
    "posture_from_names",
    "simulate",
    "tangent_vector",
    "weighted_pseudoinverse",
]
