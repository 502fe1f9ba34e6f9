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
    "Gains": ".control.controller",
    "ICLController": ".control.controller",
    "HistoryStack": ".control.icl",
    "ICLEstimator": ".control.icl",
    "IntegralWindow": ".control.icl",
    "StackPolicy": ".control.icl",
    "CosineTrajectory": ".control.trajectory",
    "JointCosines": ".control.trajectory",
    "paper_trajectory": ".control.trajectory",
    "Regressor": ".dynamics.regressor",
    "RegressorBasis": ".dynamics.regressor",
    "DEFAULT_ESTIMATOR": ".estimation.payload",
    "ESTIMATORS": ".estimation.payload",
    "MassEstimate": ".estimation.payload",
    "estimate_all": ".estimation.payload",
    "AxisError": ".exceptions",
    "GravityPlaneError": ".exceptions",
    "JointStructureError": ".exceptions",
    "LogError": ".exceptions",
    "MissingInertiaError": ".exceptions",
    "NonPhysicalParameterError": ".exceptions",
    "OffAxisMassError": ".exceptions",
    "OutputExistsError": ".exceptions",
    "RassorError": ".exceptions",
    "ScenarioError": ".exceptions",
    "SimulationDivergedError": ".exceptions",
    "UrdfError": ".exceptions",
    "UrdfParseError": ".exceptions",
    "EARTH_GRAVITY": ".model.loading",
    "LUNAR_GRAVITY": ".model.loading",
    "MARS_GRAVITY": ".model.loading",
    "KnownConstants": ".model.loading",
    "RobotModel": ".model.loading",
    "describe": ".model.loading",
    "example_robot_urdf": ".model.loading",
    "load_model": ".model.loading",
    "urdf_path": ".model.loading",
    "THETA_NAMES": ".params",
    "THETA_UNITS": ".params",
    "theta_from_physical": ".params",
    "theta_to_dict": ".params",
    "Scenario": ".sim.scenario",
    "default_scenario": ".sim.scenario",
    "load_scenario": ".sim.scenario",
    "run_scenario": ".sim.scenario",
    "ActuatorModel": ".sim.simulation",
    "SensorModel": ".sim.simulation",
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
