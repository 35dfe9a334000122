"""pinfollow: intent-aware leader-follower control of kinematically redundant chains.

The controller of Khoramshahi, Morel and Jarrassé, "Intent-aware control in kinematically
redundant systems: Towards collaborative wearable robots" (ICRA 2021), on Pinocchio.
"""

from .config import PinfollowWarning, build_scenario, load_config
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
)
from .inverse import Damping, WeightedInverse, weighted_pseudoinverse
from .leaders import PaperLeader
from .loop import simulate
from .metrics import compute_metrics
from .partition import JointPartition, tangent_vector
from .posture import Posture, posture_from_names
from .robot import Robot, load_robot
from .scenario import Scenario
from .task import FrameTask
from .trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "CentralizedFollower",
    "ConfigError",
    "Damping",
    "FixedFollower",
    "Follower",
    "FrameTask",
    "IncompleteRunError",
    "IntentFilterFollower",
    "JointPartition",
    "LinearSynergyFollower",
    "MeasurementError",
    "ModelError",
    "OutputError",
    "PaperLeader",
    "PartitionError",
    "PinfollowError",
    "PinfollowWarning",
    "Posture",
    "Robot",
    "Scenario",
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
