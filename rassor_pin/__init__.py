"""rassor-pin: adaptive control and online payload-mass estimation for excavator arms.

Implements Greene, DuPuis, Cloud & Dixon, "Simultaneous trajectory tracking control and
online mass estimation for a regolith excavating robot via integral concurrent learning",
on Pinocchio.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# Public name → defining module. The names resolve on first use (PEP 562), so that
# ``import rassor_pin`` (and ``rassor-pin --help``) does not load numba, the simulator or the
# estimators until one of them is asked for.
_LAZY: dict[str, str] = {
    "ICLController": ".control.controller",
    "Gains": ".control.gains",
    "HistoryStack": ".control.icl",
    "ICLEstimator": ".control.icl",
    "IntegralWindow": ".control.icl",
    "StackPolicy": ".control.icl",
    "CosineTrajectory": ".control.trajectory",
    "JointCosines": ".control.trajectory",
    "Trajectory": ".control.trajectory",
    "paper_trajectory": ".control.trajectory",
    "DesignLimits": ".design.limits",
    "design_limits": ".design.limits",
    "DesignResult": ".design.pipeline",
    "DesignSettings": ".design.pipeline",
    "design_excitation": ".design.pipeline",
    "Parameterization": ".dynamics.parameterization",
    "base_parameterization": ".dynamics.parameterization",
    "parameterization": ".dynamics.parameterization",
    "Regressor": ".dynamics.regressor",
    "DEFAULT_ESTIMATOR": ".estimation.estimators",
    "estimate_all": ".estimation.estimators",
    "estimate_log": ".estimation.log",
    "MassTracker": ".estimation.online",
    "PayloadModel": ".estimation.payload_model",
    "MassEstimate": ".estimation.physical",
    "track_log": ".estimation.track",
    "AxisError": ".exceptions",
    "GravityPlaneError": ".exceptions",
    "JointStructureError": ".exceptions",
    "LogError": ".exceptions",
    "MissingInertiaError": ".exceptions",
    "NonPhysicalParameterError": ".exceptions",
    "OffAxisMassError": ".exceptions",
    "OutputExistsError": ".exceptions",
    "OutputWriteError": ".exceptions",
    "RassorError": ".exceptions",
    "ScenarioError": ".exceptions",
    "SimulationDivergedError": ".exceptions",
    "UrdfError": ".exceptions",
    "UrdfParseError": ".exceptions",
    "BagLog": ".io.bag_reading",
    "read_bag": ".io.bag_reading",
    "write_estimate_bag": ".io.bag_writing",
    "write_run_bag": ".io.bag_writing",
    "eq17_series": ".estimation.paper_estimators",
    "RobotLog": ".io.log_format",
    "read_log": ".io.log_reading",
    "write_log": ".io.log_writing",
    "example_robot_urdf": ".model.files",
    "urdf_path": ".model.files",
    "EARTH_GRAVITY": ".model.loading",
    "LUNAR_GRAVITY": ".model.loading",
    "MARS_GRAVITY": ".model.loading",
    "load_model": ".model.loading",
    "RobotModel": ".model.robot",
    "KnownConstants": ".params",
    "THETA_NAMES": ".params",
    "THETA_UNITS": ".params",
    "theta_from_physical": ".params",
    "theta_to_dict": ".params",
    "Excavation": ".sim.excavation",
    "PayloadSchedule": ".sim.excavation",
    "Scenario": ".sim.scenario",
    "default_scenario": ".sim.scenario",
    "load_scenario": ".sim.scenario",
    "run_scenario": ".sim.scenario",
    "ActuatorModel": ".sim.sensors",
    "SensorModel": ".sim.sensors",
    "SimulationResult": ".sim.simulation",
    "simulate": ".sim.simulation",
    "RunSummary": ".sim.summary",
    "summarize": ".sim.summary",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # the same names for type checkers and IDEs
    from .control.controller import ICLController
    from .control.gains import Gains
    from .control.icl import HistoryStack, ICLEstimator, IntegralWindow, StackPolicy
    from .control.trajectory import CosineTrajectory, JointCosines, Trajectory, paper_trajectory
    from .design.limits import DesignLimits, design_limits
    from .design.pipeline import DesignResult, DesignSettings, design_excitation
    from .dynamics.parameterization import Parameterization, base_parameterization, parameterization
    from .dynamics.regressor import Regressor
    from .estimation.estimators import DEFAULT_ESTIMATOR, estimate_all
    from .estimation.log import estimate_log
    from .estimation.online import MassTracker
    from .estimation.paper_estimators import eq17_series
    from .estimation.payload_model import PayloadModel
    from .estimation.physical import MassEstimate
    from .estimation.track import track_log
    from .exceptions import (
        AxisError,
        GravityPlaneError,
        JointStructureError,
        LogError,
        MissingInertiaError,
        NonPhysicalParameterError,
        OffAxisMassError,
        OutputExistsError,
        OutputWriteError,
        RassorError,
        ScenarioError,
        SimulationDivergedError,
        UrdfError,
        UrdfParseError,
    )
    from .io.bag_reading import BagLog, read_bag
    from .io.bag_writing import write_estimate_bag, write_run_bag
    from .io.log_format import RobotLog
    from .io.log_reading import read_log
    from .io.log_writing import write_log
    from .model.files import example_robot_urdf, urdf_path
    from .model.loading import EARTH_GRAVITY, LUNAR_GRAVITY, MARS_GRAVITY, load_model
    from .model.robot import RobotModel
    from .params import THETA_NAMES, THETA_UNITS, KnownConstants, theta_from_physical, theta_to_dict
    from .sim.excavation import Excavation, PayloadSchedule
    from .sim.scenario import Scenario, default_scenario, load_scenario, run_scenario
    from .sim.sensors import ActuatorModel, SensorModel
    from .sim.simulation import SimulationResult, simulate
    from .sim.summary import RunSummary, summarize


__all__ = [
    "DEFAULT_ESTIMATOR",
    "EARTH_GRAVITY",
    "LUNAR_GRAVITY",
    "MARS_GRAVITY",
    "THETA_NAMES",
    "THETA_UNITS",
    "ActuatorModel",
    "AxisError",
    "BagLog",
    "CosineTrajectory",
    "DesignLimits",
    "DesignResult",
    "DesignSettings",
    "Excavation",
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
    "MassTracker",
    "MissingInertiaError",
    "NonPhysicalParameterError",
    "OffAxisMassError",
    "OutputExistsError",
    "OutputWriteError",
    "Parameterization",
    "PayloadModel",
    "PayloadSchedule",
    "RassorError",
    "Regressor",
    "RobotLog",
    "RobotModel",
    "RunSummary",
    "Scenario",
    "ScenarioError",
    "SensorModel",
    "SimulationDivergedError",
    "SimulationResult",
    "StackPolicy",
    "Trajectory",
    "UrdfError",
    "UrdfParseError",
    "__version__",
    "base_parameterization",
    "default_scenario",
    "design_excitation",
    "design_limits",
    "eq17_series",
    "estimate_all",
    "estimate_log",
    "example_robot_urdf",
    "load_model",
    "load_scenario",
    "paper_trajectory",
    "parameterization",
    "read_bag",
    "read_log",
    "run_scenario",
    "simulate",
    "summarize",
    "theta_from_physical",
    "theta_to_dict",
    "track_log",
    "urdf_path",
    "write_estimate_bag",
    "write_log",
    "write_run_bag",
]
