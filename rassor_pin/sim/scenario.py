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
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._files import not_a_regular_file
from ..exceptions import ScenarioError
from .scenario_types import (
    SAMPLINGS,
    InitialSettings,
    RobotSettings,
    RunSettings,
    Scenario,
    TrackerChoice,
)
from .simulation import SimulationResult, simulate

if TYPE_CHECKING:
    pass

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


def _run_continuous(scenario: Scenario, progress: Callable[[int], None] | None) -> SimulationResult:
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
