"""rassor-pin: adaptive control and online payload-mass estimation for excavator arms.

Implements Greene, DuPuis, Cloud & Dixon, "Simultaneous trajectory tracking control and
online mass estimation for a regolith excavating robot via integral concurrent learning",
on Pinocchio.
"""

from __future__ import annotations

from .exceptions import (
    AxisError,
    GravityPlaneError,
    JointStructureError,
    LogError,
    MissingInertiaError,
    NonPhysicalParameterError,
    OffAxisMassError,
    OutputExistsError,
    RassorError,
    ScenarioError,
    SimulationDivergedError,
    UrdfError,
    UrdfParseError,
)
from .model import (
    EARTH_GRAVITY,
    LUNAR_GRAVITY,
    MARS_GRAVITY,
    KnownConstants,
    RobotModel,
    describe,
    example_robot_urdf,
    load_model,
    urdf_path,
)
from .regressor import Regressor, RegressorBasis
from .theta import THETA_NAMES, THETA_UNITS, theta_from_physical, theta_to_dict

__version__ = "0.1.0"

__all__ = [
    "EARTH_GRAVITY",
    "LUNAR_GRAVITY",
    "MARS_GRAVITY",
    "THETA_NAMES",
    "THETA_UNITS",
    "AxisError",
    "GravityPlaneError",
    "JointStructureError",
    "KnownConstants",
    "LogError",
    "MissingInertiaError",
    "NonPhysicalParameterError",
    "OffAxisMassError",
    "OutputExistsError",
    "RassorError",
    "Regressor",
    "RegressorBasis",
    "RobotModel",
    "ScenarioError",
    "SimulationDivergedError",
    "UrdfError",
    "UrdfParseError",
    "__version__",
    "describe",
    "example_robot_urdf",
    "load_model",
    "theta_from_physical",
    "theta_to_dict",
    "urdf_path",
]
