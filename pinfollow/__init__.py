"""pinfollow: intent-aware leader-follower control of kinematically redundant chains.

The controller of Khoramshahi, Morel and Jarrassé, "Intent-aware control in kinematically
redundant systems: Towards collaborative wearable robots" (ICRA 2021), on Pinocchio.
"""

from .config import PinfollowWarning, build_scenario, load_config
from .controller import Controller
from .errors import (
    ConfigError,
    IncompleteRunError,
    MeasurementError,
    ModelError,
    OutputError,
    PartitionError,
    PinfollowError,
    UnknownFrameError,
    UnknownJointError,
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
from .guard import Guard, GuardSettings
from .inverse import Damping, WeightedInverse, weighted_pseudoinverse
from .leaders import Leader, PaperLeader, RecordedLeader, SimulatedHuman
from .loop import simulate
from .metrics import compute_metrics
from .parameters import AgentContext, Parameter
from .partition import JointPartition, tangent_vector
from .posture import Posture, posture_from_names
from .robot import Robot, load_robot
from .scenario import Scenario
from .task import FrameTask
from .trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "AgentContext",
    "CentralizedFollower",
    "ConfigError",
    "Controller",
    "Damping",
    "FixedFollower",
    "Follower",
    "FrameTask",
    "Guard",
    "GuardSettings",
    "IncompleteRunError",
    "IntentFilterFollower",
    "JointPartition",
    "Leader",
    "LinearSynergyFollower",
    "MeasurementError",
    "ModelError",
    "NullspaceOnlyFollower",
    "OutputError",
    "PaperLeader",
    "Parameter",
    "PartitionError",
    "PinfollowError",
    "PinfollowWarning",
    "Posture",
    "RecordedLeader",
    "Robot",
    "Scenario",
    "SimulatedHuman",
    "SynergyOnlyFollower",
    "Trajectory",
    "UnknownFrameError",
    "UnknownJointError",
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
