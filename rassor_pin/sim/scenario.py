"""A simulation scenario: robot, gains, initial state, trajectory, run, sensors, actuators,
payload schedules and excavation — one schema for every robot.

Read from TOML (:func:`load_scenario`, parsed by :mod:`rassor_pin.sim.scenario_parse`); every
key is optional and falls back on the robot's defaults — for the paper's robot its Table 1
and §V set-up (:func:`default_scenario`). Unknown keys and bad values raise
:class:`~rassor_pin.exceptions.ScenarioError` naming the key. The sections and keys are listed
in ``scenarios/README.md``; ready-made scenarios ship beside it (``dig``: dig–haul–dump with
the paper's arm; ``two_drums``: both drums of rassor_full), loaded by their bare name
(:func:`resolve_scenario`).

Before a run, :func:`check_cost` estimates its time from the plant's cost per RK4 step,
measured on the scenario's robot, and refuses one that would take longer than
:data:`MAX_RUN_S`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .._files import not_a_regular_file
from ..exceptions import ScenarioError
from .scenario_parse import merge_overrides, parse_scenario
from .scenario_types import (
    SAMPLINGS,
    InitialSettings,
    RobotSettings,
    RunSettings,
    Scenario,
    TrackerChoice,
)
from .simulation import SimulationResult, simulate

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["MAX_RUN_S", "SAMPLINGS", "InitialSettings", "RobotSettings", "RunSettings", "Scenario",
           "TrackerChoice", "apply_overrides", "check_cost", "default_scenario", "load_scenario",
           "parse_scenario", "read_scenario_data", "resolve_scenario", "run_scenario",
           "scenario_dir"]  # fmt: skip

MAX_RUN_S = 6 * 3600.0
"""Longest run [s of wall time, estimated] that :func:`run_scenario` starts."""
CONTROL_PERIOD_S = 20e-6
"""Cost of one control period besides the plant [s]: the controller, sensors and records
(measured ≥ 20 µs on the 2-joint arm, benchmarks/bench_simulation.py; more joints cost more, so
this bounds the estimate from below)."""
TIMED_STEPS = 200
"""RK4 steps timed to measure the plant's cost per step on the scenario's robot."""


def default_scenario() -> Scenario:
    """The paper's simulation (Table 1, §V): 3 kg regolith, lunar gravity, 20 s at 1 kHz."""
    return parse_scenario({})


def scenario_dir() -> Path:
    """The shipped scenarios: ``scenarios/`` of a source checkout, or
    ``<prefix>/share/rassor-pin/scenarios`` of an installed package."""
    here = Path(__file__).resolve().parents[2] / "scenarios"
    return here if here.is_dir() else Path(sys.prefix) / "share" / "rassor-pin" / "scenarios"


def resolve_scenario(value: str | Path) -> Path:
    """The file a scenario argument names: a shipped scenario for a bare name (``dig`` or
    ``dig.toml``) not found in the working folder, else the path itself."""
    path = Path(value)
    if not path.exists() and path.name == str(value):
        shipped = scenario_dir() / (path.name if path.suffix == ".toml" else f"{path.name}.toml")
        if shipped.is_file():
            return shipped
    return path


def read_scenario_data(path: str | Path) -> dict[str, Any]:
    """The TOML mapping of a scenario file or shipped name (UTF-8; a byte-order mark skipped).

    Raises:
        ScenarioError: missing file, not a regular file, not UTF-8, bad TOML.
    """
    p = resolve_scenario(path)
    problem = not_a_regular_file(p)
    if problem is not None:
        shipped = ", ".join(sorted(f.stem for f in scenario_dir().glob("*.toml")))
        raise ScenarioError(
            f"cannot be read: {problem} (shipped scenarios: {shipped})", "file", str(p), p
        )
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"cannot be read ({exc.strerror})", "file", str(p), p) from exc
    try:
        text = raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        msg = f"is not UTF-8 text (byte {exc.start} is 0x{raw[exc.start]:02x})"
        msg += "; give a TOML scenario file"
        raise ScenarioError(msg, "file", str(p), p) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"is not valid TOML ({exc})", "file", str(p), p) from exc


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file (or a shipped scenario's name), with dotted-key
    overrides (``{"run.duration": 5}``) applied before validation.

    Raises:
        ScenarioError: a bad file, an unknown key or a bad value (naming the key).
        UrdfError, NonPhysicalParameterError: the robot it names cannot be used.
    """
    p = resolve_scenario(path)
    return parse_scenario(merge_overrides(read_scenario_data(p), overrides or {}), p)


def apply_overrides(scenario: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """The scenario with dotted-key overrides, validated like a scenario file."""
    if not overrides:
        return scenario
    return parse_scenario(merge_overrides(scenario.to_dict(), overrides), scenario.source)


def check_cost(scenario: Scenario) -> float:
    """The run's estimated wall time [s]: periods × (:data:`CONTROL_PERIOD_S` + substeps × the
    plant's cost per RK4 step, timed over :data:`TIMED_STEPS` steps on this robot).

    Raises:
        ScenarioError: the estimate exceeds :data:`MAX_RUN_S` (naming the key to lower).
    """
    from .plant import Plant

    run, robot = scenario.run, scenario.robot
    periods = round(run.duration * run.rate) + 1
    if periods * (1 + run.substeps) < 1e6:  # certainly short: not worth timing
        return periods * (CONTROL_PERIOD_S + run.substeps * 5e-6)
    plant, q, dq = Plant(robot), np.zeros(robot.nv), np.full(robot.nv, 0.1)
    plant.step(q, dq, np.zeros(robot.nv), 1e-3, 2)  # compiled (or read from the cache) first
    start = time.perf_counter()
    plant.step(q, dq, np.zeros(robot.nv), 1e-3, TIMED_STEPS)
    per_step = (time.perf_counter() - start) / TIMED_STEPS
    seconds = periods * (CONTROL_PERIOD_S + run.substeps * per_step)
    if seconds > MAX_RUN_S:
        key, value = (
            ("run.substeps", run.substeps) if run.substeps > 1 else ("run.duration", run.duration)
        )
        raise ScenarioError(
            f"= {value}: the run would take about {seconds / 3600:.3g} h here ({periods:,} "
            f"control periods × {run.substeps} RK4 steps of {per_step * 1e6:.3g} µs, measured), "
            f"more than the {MAX_RUN_S / 3600:g} h allowed: give fewer substeps (1 is the "
            "default), a shorter duration or a lower rate",
            key,
            value,
            scenario.source,
        )
    return seconds


def run_scenario(
    scenario: Scenario, progress: Callable[[int], None] | None = None
) -> SimulationResult:
    """Simulate a scenario (after :func:`check_cost`).

    Raises:
        SimulationDivergedError: the run diverged.
        ScenarioError: too long a run, or the continuous-time reading asked with what it does
            not model.
    """
    check_cost(scenario)
    kw = scenario.simulate_kwargs()
    if scenario.run.sampling == "sampled":
        return simulate(
            scenario.robot, scenario.trajectory, scenario.gains, progress=progress, **kw
        )
    from .continuous import simulate_continuous

    if not scenario.sensors.perfect or scenario.payloads or scenario.excavation:
        raise ScenarioError(
            "the continuous-time simulation has perfect sensors and constant payloads: drop "
            '[sensors], [payload] and [excavation], or use sampling = "sampled"',
            "run.sampling",
            "continuous",
            scenario.source,
        )
    keep = ("parameterization", "duration", "rate", "q0", "dq0", "theta_hat0")
    return simulate_continuous(
        scenario.robot,
        scenario.trajectory,
        scenario.gains,
        progress=progress,
        **{k: kw[k] for k in keep},
    )
