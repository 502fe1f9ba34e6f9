"""rassor-pin: adaptive control and online payload-mass estimation for excavator arms.

Implements Greene, DuPuis, Cloud & Dixon, "Simultaneous trajectory tracking control and
online mass estimation for a regolith excavating robot via integral concurrent learning",
on Pinocchio.
"""

from __future__ import annotations

from .control.controller import Gains, ICLController
from .control.icl import HistoryStack, ICLEstimator, IntegralWindow, StackPolicy
from .control.trajectory import CosineTrajectory, JointCosines, paper_trajectory
from .dynamics.regressor import Regressor, RegressorBasis
from .estimation.payload import DEFAULT_ESTIMATOR, ESTIMATORS, MassEstimate, estimate_all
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
from .model.loading import (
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
from .params import THETA_NAMES, THETA_UNITS, theta_from_physical, theta_to_dict
from .sim.scenario import Scenario, default_scenario, load_scenario, run_scenario
from .sim.simulation import ActuatorModel, SensorModel, SimulationResult, simulate
from .sim.summary import RunSummary, summarize

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_ESTIMATOR",
    "EARTH_GRAVITY",
    "ESTIMATORS",
    "LUNAR_GRAVITY",
    "MARS_GRAVITY",
    "THETA_NAMES",
    "THETA_UNITS",
    "ActuatorModel",
    "AxisError",
    "CosineTrajectory",
    "Gains",
    "GravityPlaneError",
    "HistoryStack",
    "ICLController",
    "ICLEstimator",
    "IntegralWindow",
    "JointCosines",
    "JointStructureError",
    "KnownConstants",
    "LogError",
    "MassEstimate",
    "MissingInertiaError",
    "NonPhysicalParameterError",
    "OffAxisMassError",
    "OutputExistsError",
    "RassorError",
    "Regressor",
    "RegressorBasis",
    "RobotModel",
    "RunSummary",
    "Scenario",
    "ScenarioError",
    "SensorModel",
    "SimulationDivergedError",
    "SimulationResult",
    "StackPolicy",
    "UrdfError",
    "UrdfParseError",
    "__version__",
    "default_scenario",
    "describe",
    "estimate_all",
    "example_robot_urdf",
    "load_model",
    "load_scenario",
    "paper_trajectory",
    "run_scenario",
    "simulate",
    "summarize",
    "theta_from_physical",
    "theta_to_dict",
    "urdf_path",
]
