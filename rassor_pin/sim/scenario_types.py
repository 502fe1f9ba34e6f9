"""The types of a simulation scenario (read by :mod:`rassor_pin.sim.scenario_parse`, loaded
and run by :mod:`rassor_pin.sim.scenario`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..control.gains import Gains
from ..control.trajectory import CosineTrajectory
from ..dynamics.parameterization import Parameterization
from ..model.loading import LUNAR_GRAVITY
from ..model.robot import RobotModel
from .excavation import Excavation, PayloadSchedule
from .sensors import ActuatorModel, SensorModel

if TYPE_CHECKING:
    from ..estimation.online import TrackerSettings

__all__ = ["SAMPLINGS", "InitialSettings", "RobotSettings", "RunSettings", "Scenario",
           "TrackerChoice"]  # fmt: skip

SAMPLINGS = ("sampled", "continuous")
"""Values of ``[run] sampling``."""


@dataclass(frozen=True)
class RobotSettings:
    """``[robot]`` as given: URDF (``None``: shipped), gravity [m/s²], payload links
    (``None``: the URDF's named ones), q_offset, payload masses [kg], parameterization."""

    urdf: str | None = None
    gravity: float = LUNAR_GRAVITY
    payload_links: tuple[str, ...] | None = None
    q_offset: tuple[float, ...] | None = None
    payload_masses: tuple[tuple[str, float], ...] = ()
    parameterization: str | None = None


@dataclass(frozen=True)
class InitialSettings:
    """Initial state: q(0), q̇(0) (``None``: the robot's default), θ̂(0) (``None``: zeros)."""

    q: tuple[float, ...] | None = None
    dq: tuple[float, ...] | None = None
    theta_hat: tuple[float, ...] | None = None


@dataclass(frozen=True)
class RunSettings:
    """Duration [s], control rate [Hz], RK4 steps per control period, and the sampling."""

    duration: float = 20.0
    rate: float = 1000.0
    substeps: int = 1
    sampling: str = "sampled"


@dataclass(frozen=True)
class TrackerChoice:
    """``[tracker]``: run the online mass tracker (``None``: when a payload changes), whether
    it is told the excavation intervals, and its tuning ((field, value) of TrackerSettings)."""

    enabled: bool | None = None
    flags: bool = True
    settings: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything a simulation needs, validated against its robot.

    Attributes:
        robot: The plant (URDF loaded, payload masses set).
        param: The controller's parameterization.
        gains: The gains (the robot's defaults where the file gives none).
        trajectory: q_d(t) of the robot's N joints.
        data: The TOML mapping it was parsed from (paths made absolute), for overrides.
    """

    robot: RobotModel
    param: Parameterization
    settings: RobotSettings
    gains: Gains
    initial: InitialSettings
    trajectory: CosineTrajectory
    run: RunSettings = field(default_factory=RunSettings)
    sensors: SensorModel = field(default_factory=SensorModel)
    actuators: ActuatorModel = field(default_factory=ActuatorModel)
    payloads: Mapping[str, PayloadSchedule] = field(default_factory=dict)
    excavation: Mapping[str, Excavation] = field(default_factory=dict)
    tracker: TrackerChoice = field(default_factory=TrackerChoice)
    source: Path | None = None
    data: Mapping[str, Any] = field(default_factory=dict, repr=False)

    def simulate_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`rassor_pin.sim.simulation.simulate` (all but the
        robot, trajectory, gains and progress callback)."""
        i = self.initial
        return {
            "parameterization": self.param,
            "duration": self.run.duration,
            "rate": self.run.rate,
            "q0": None if i.q is None else np.asarray(i.q),
            "dq0": None if i.dq is None else np.asarray(i.dq),
            "theta_hat0": None if i.theta_hat is None else np.asarray(i.theta_hat),
            "sensors": self.sensors,
            "actuators": self.actuators,
            "substeps": self.run.substeps,
            "payloads": dict(self.payloads) or None,
            "excavation": dict(self.excavation) or None,
            "tracker": self.tracker_settings(),
            "tracker_flags": self.tracker.flags,
        }

    def tracker_settings(self) -> TrackerSettings | None:
        """The tracker to run: on when asked, or by default when a payload changes."""
        on = self.tracker.enabled
        if not (bool(self.payloads or self.excavation) if on is None else on):
            return None
        from ..estimation.online import TrackerSettings

        return TrackerSettings(window=self.gains.window, **dict(self.tracker.settings))

    def masses_true_final(self) -> dict[str, float]:
        """Each payload link's true mass at the end of the run [kg]."""
        end = {k: float(s.mass(self.run.duration)) for k, s in self.payloads.items()}
        return {**self.robot.payload_masses(), **end}

    def to_dict(self) -> dict[str, Any]:
        """The TOML-file form (what it was read from, paths absolute)."""
        return {k: dict(v) if isinstance(v, Mapping) else v for k, v in self.data.items()}

    def to_toml(self) -> str:
        """The scenario as TOML text (round-trips through :func:`load_scenario`)."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())
