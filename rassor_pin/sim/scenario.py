"""A simulation scenario: robot, gains, initial state, trajectory, run, sensors, actuators,
payload schedules and excavation — one schema for every robot.

Read from TOML (:func:`load_scenario`, parsed by :mod:`rassor_pin.sim.scenario_parse`); every
key is optional and falls back on the robot's defaults — for the paper's robot its Table 1
and §V set-up (:func:`default_scenario`). Unknown keys and bad values raise
:class:`~rassor_pin.exceptions.ScenarioError` naming the key. Sections and keys (SI units;
"per joint" lists have one entry per joint in Pinocchio's order, or one for all):

.. code-block:: toml

    [robot]       # urdf = "rassor_full.urdf" (a shipped name, or a path relative to this
                  # file), gravity [m/s²], payload_links = ["front_regolith", …] (default:
                  # the links named regolith/payload), q_offset [per joint],
                  # payload_masses = {front_regolith = 2.0} [kg] (regolith_mass [kg]: the
                  # one payload's), parameterization = "paper" | "base" | "split"
    [gains]       # k [per joint or one], alpha [1/s], gamma (one, p or p×p), k_icl,
                  # window [s], lambda_stop, policy ("cumulative" | "paper"), data_gain
                  # [1/s], skip_reversals (bool); missing keys: the robot's defaults
    [initial]     # q, dq [per joint], theta_hat (p numbers)
    [trajectory]  # q1 = {offset = 1.0, cos = [[0.1, 1.0, 0.0]]}, … qN
                  # (q_i(t) = offset + Σ A cos(ω t + φ); A rad or m, ω rad/s, φ rad)
    [run]         # duration [s], rate [Hz], substeps, sampling = "sampled" (the digital
                  # controller at `rate`, default) | "continuous" (the paper's own
                  # simulation, see rassor_pin.sim.continuous)
    [sensors]     # q_noise_std, dq_noise_std, tau_noise_std, tau_bias [per joint],
                  # tau_drift [per joint, N·m/s], encoder_counts_per_rev, rate_sensor (bool),
                  # velocity_filter_hz [Hz], seed
    [actuators]   # saturate (bool), effort_scale, tau_limit [per joint]
    [payload.<link>]     # schedule = [[t_s, kg], …] (piecewise linear); [payload] for the
                         # robot's one payload link
    [excavation.<link>]  # intervals = [[t0_s, t1_s], …], arm_torque and drum_torque =
                         # [mean, std] [N·m] (the link's joint and its parent joint),
                         # correlation_time_s, seed; [excavation] for the one payload link
    [tracker]     # enabled (bool; default on with a schedule or intervals), flags (bool:
                  # tell it the intervals; false: it detects them)

The two-drum RASSOR, digging different masses with each drum:

.. code-block:: toml

    [robot]
    urdf = "rassor_full.urdf"
    payload_links = ["front_regolith", "rear_regolith"]
    [payload.front_regolith]
    schedule = [[0.0, 0.0], [12.0, 0.0], [20.0, 2.6], [40.0, 2.6], [41.0, 0.2]]
    [excavation.front_regolith]
    intervals = [[12.0, 20.0], [40.0, 41.0]]
    arm_torque = [1.5, 2.0]
    drum_torque = [-3.0, 3.0]
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._files import not_a_regular_file
from ..control.gains import Gains
from ..control.trajectory import CosineTrajectory
from ..dynamics.parameterization import Parameterization
from ..exceptions import ScenarioError
from ..model.loading import LUNAR_GRAVITY
from ..model.robot import RobotModel
from .excavation import Excavation, PayloadSchedule
from .sensors import ActuatorModel, SensorModel
from .simulation import SimulationResult, simulate

if TYPE_CHECKING:
    from ..estimation.online import TrackerSettings

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "SAMPLINGS",
    "InitialSettings",
    "RobotSettings",
    "RunSettings",
    "Scenario",
    "TrackerChoice",
    "apply_overrides",
    "default_scenario",
    "load_scenario",
    "read_scenario_data",
    "run_scenario",
]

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
    """``[tracker]``: run the online mass tracker (``None``: when a payload changes) and
    whether it is told the excavation intervals."""

    enabled: bool | None = None
    flags: bool = True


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
        if on is None:
            on = bool(self.payloads) or bool(self.excavation)
        if not on:
            return None
        from ..estimation.online import TrackerSettings

        return TrackerSettings(window=self.gains.window)

    def masses_true_final(self) -> dict[str, float]:
        """Each payload link's true mass at the end of the run [kg]."""
        out = self.robot.payload_masses()
        for link, sched in self.payloads.items():
            out[link] = float(sched.mass(self.run.duration))
        return out

    def to_dict(self) -> dict[str, Any]:
        """The TOML-file form (what it was read from, paths absolute)."""
        return {k: dict(v) if isinstance(v, Mapping) else v for k, v in self.data.items()}

    def to_toml(self) -> str:
        """The scenario as TOML text (round-trips through :func:`load_scenario`)."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())


def default_scenario() -> Scenario:
    """The paper's simulation (Table 1, §V): 3 kg regolith, lunar gravity, 20 s at 1 kHz."""
    from .scenario_parse import parse_scenario

    return parse_scenario({})


def read_scenario_data(path: str | Path) -> dict[str, Any]:
    """The TOML mapping of a scenario file (UTF-8; a byte-order mark is skipped).

    Raises:
        ScenarioError: missing file, not a regular file, not UTF-8, bad TOML.
    """
    p = Path(path)
    problem = not_a_regular_file(p)
    if problem is not None:
        raise ScenarioError(f"cannot be read: {problem}", "file", str(p), p)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"cannot be read ({exc.strerror})", "file", str(p), p) from exc
    try:
        text = raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"is not UTF-8 text (byte {exc.start} is 0x{raw[exc.start]:02x}); "
            "give a TOML scenario file",
            "file",
            str(p),
            p,
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"is not valid TOML ({exc})", "file", str(p), p) from exc


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file, with dotted-key overrides (``{"run.duration": 5}``)
    applied before validation.

    Raises:
        ScenarioError: a bad file, an unknown key or a bad value (naming the key).
        UrdfError, NonPhysicalParameterError: the robot it names cannot be used.
    """
    from .scenario_parse import merge_overrides, parse_scenario

    p = Path(path)
    data = merge_overrides(read_scenario_data(p), overrides or {})
    return parse_scenario(data, p)


def apply_overrides(scenario: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """The scenario with dotted-key overrides, validated like a scenario file."""
    from .scenario_parse import merge_overrides, parse_scenario

    if not overrides:
        return scenario
    return parse_scenario(merge_overrides(scenario.to_dict(), overrides), scenario.source)


def run_scenario(
    scenario: Scenario, progress: Callable[[int], None] | None = None
) -> SimulationResult:
    """Simulate a scenario.

    Raises:
        SimulationDivergedError: the run diverged.
        ScenarioError: the continuous-time reading asked with what it does not model.
    """
    if scenario.run.sampling == "continuous":
        return _run_continuous(scenario, progress)
    return simulate(
        scenario.robot,
        scenario.trajectory,
        scenario.gains,
        progress=progress,
        **scenario.simulate_kwargs(),
    )


def _run_continuous(
    scenario: Scenario, progress: Callable[[int], None] | None
) -> SimulationResult:
    """The paper's continuous-time simulation (perfect sensors, constant payloads)."""
    from .continuous import simulate_continuous

    if not scenario.sensors.perfect or scenario.payloads or scenario.excavation:
        raise ScenarioError(
            "the continuous-time simulation has perfect sensors and constant payloads: drop "
            '[sensors], [payload] and [excavation], or use sampling = "sampled"',
            "run.sampling",
            "continuous",
            scenario.source,
        )
    kw = scenario.simulate_kwargs()
    return simulate_continuous(
        scenario.robot,
        scenario.trajectory,
        scenario.gains,
        parameterization=scenario.param,
        duration=scenario.run.duration,
        rate=scenario.run.rate,
        q0=kw["q0"],
        dq0=kw["dq0"],
        theta_hat0=kw["theta_hat0"],
        progress=progress,
    )

