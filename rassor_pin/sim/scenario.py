"""A simulation scenario: robot, gains, initial conditions, trajectory, run, sensors, actuators.

Read from TOML; every key is optional and falls back on the paper's Table 1 and §V set-up
(:func:`default_scenario`). Unknown keys and bad values raise :class:`ScenarioError` naming
the key. Sections and keys (SI units):

.. code-block:: toml

    [robot]       # urdf = "path.urdf" (relative to the scenario file), gravity [m/s²],
                  # regolith_mass [kg] (replaces m_reg, keeps a2), q_offset [rad, rad]
    [gains]       # k, alpha [1/s], gamma (scalar or 9 numbers), k_icl, window [s],
                  # lambda_stop, policy ("cumulative" | "paper"), data_gain [1/s],
                  # skip_reversals (bool)
    [initial]     # q [rad, rad], dq [rad/s, rad/s], theta_hat (9 numbers)
    [trajectory]  # q1 = {offset = 1.0, cos = [[0.1, 1.0, 0.0]]}; q2 likewise
                  # (q_i(t) = offset + Σ A cos(ω t + φ); A rad, ω rad/s, φ rad)
    [run]         # duration [s], rate [Hz], substeps, sampling = "sampled" (the digital
                  # controller at `rate`, default) | "continuous" (the paper's own
                  # simulation: controller and ICL integrals inside the integrator, `rate`
                  # the stack's data rate; perfect sensors, see rassor_pin.sim.continuous)
    [sensors]     # q_noise_std [rad], dq_noise_std [rad/s], tau_noise_std [N·m],
                  # tau_bias [N·m ×2], tau_drift [N·m/s ×2], encoder_counts_per_rev,
                  # rate_sensor (bool; false: q̇ estimated from q), velocity_filter_hz [Hz],
                  # seed
    [actuators]   # saturate (bool, URDF effort limits), effort_scale, tau_limit [N·m ×2]
    [payload]     # schedule = [[t_s, kg], …]: the regolith mass, piecewise linear in time
                  # (replaces robot.regolith_mass)
    [excavation]  # intervals = [[t0_s, t1_s], …] (digging or dumping), arm_torque and
                  # drum_torque = [mean, std] [N·m], correlation_time_s, seed
    [tracker]     # online mass tracking: enabled (bool; default on with a schedule or
                  # intervals), flags (bool: tell it the intervals; false: it detects them)
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._files import not_a_regular_file
from ..control.gains import Gains
from ..control.icl import POLICIES, StackPolicy
from ..control.trajectory import CosineTrajectory, JointCosines, paper_trajectory
from ..exceptions import NonPhysicalParameterError, RassorError, ScenarioError
from .excavation import Excavation, PayloadSchedule

if TYPE_CHECKING:
    from ..estimation.online import TrackerSettings
from ..model.loading import (
    LUNAR_GRAVITY,
    MAX_GRAVITY,
    MIN_GRAVITY,
    RobotModel,
    load_model,
    urdf_dir,
)
from .simulation import ActuatorModel, SensorModel, SimulationResult, simulate

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "GRAVITY_RANGE_M_S2",
    "RobotSettings",
    "RunSettings",
    "Scenario",
    "default_scenario",
    "load_scenario",
    "parse_scenario",
    "run_scenario",
]

GRAVITY_RANGE_M_S2 = (MIN_GRAVITY, MAX_GRAVITY)
"""Plausible magnitudes of gravity [m/s²], the model's (:data:`MIN_GRAVITY`,
:data:`MAX_GRAVITY`): anything outside is a typo or a unit mistake."""

PAPER_Q0 = (math.sqrt(2) * math.pi / 2, -(1 + math.sqrt(2)) * math.pi / 2)
"""The paper's initial angles q(0) [rad] (§V)."""


@dataclass(frozen=True)
class RobotSettings:
    """Which robot: URDF (``None``: shipped), gravity [m/s²], regolith mass [kg] or ``None``
    (keep the URDF's), q_offset [rad]."""

    urdf: str | None = None
    gravity: float = LUNAR_GRAVITY
    regolith_mass: float | None = None
    q_offset: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class InitialSettings:
    """Initial state: q(0) [rad], q̇(0) [rad/s], θ̂(0) (``None``: zeros)."""

    q: tuple[float, float] = PAPER_Q0
    dq: tuple[float, float] = (0.0, 0.0)
    theta_hat: tuple[float, ...] | None = None


@dataclass(frozen=True)
class RunSettings:
    """Duration [s], control rate [Hz], RK4 steps per control period, and the sampling:
    ``"sampled"`` (a digital controller) or ``"continuous"`` (the paper's simulation)."""

    duration: float = 20.0
    rate: float = 1000.0
    substeps: int = 1
    sampling: str = "sampled"


SAMPLINGS = ("sampled", "continuous")
"""Values of ``[run] sampling``."""


@dataclass(frozen=True)
class TrackerChoice:
    """``[tracker]``: run the online mass tracker (``None``: when the payload changes) and
    whether it is told the excavation intervals."""

    enabled: bool | None = None
    flags: bool = True


@dataclass(frozen=True)
class Scenario:
    """Everything a simulation needs (paper Table 1 and §V by default)."""

    robot: RobotSettings = field(default_factory=RobotSettings)
    gains: Gains = field(default_factory=Gains)
    initial: InitialSettings = field(default_factory=InitialSettings)
    trajectory: CosineTrajectory = field(default_factory=paper_trajectory)
    run: RunSettings = field(default_factory=RunSettings)
    sensors: SensorModel = field(default_factory=SensorModel)
    actuators: ActuatorModel = field(default_factory=ActuatorModel)
    source: Path | None = None
    payload: PayloadSchedule | None = None
    excavation: Excavation | None = None
    tracker: TrackerChoice = field(default_factory=lambda: TrackerChoice())

    def load_robot(self, with_geometry: bool = False) -> RobotModel:
        """The plant's model: the URDF under gravity, with the scenario's regolith mass."""
        robot = load_model(
            self.robot.urdf,
            self.robot.gravity,
            q_offset=self.robot.q_offset,
            with_geometry=with_geometry,
        )
        if self.robot.regolith_mass is not None:
            robot = robot.with_regolith_mass(self.robot.regolith_mass)
        return robot

    def simulate_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`rassor_pin.sim.simulation.simulate` for this scenario (all
        but the robot, trajectory, gains and progress callback)."""
        th = self.initial.theta_hat
        return {
            "duration": self.run.duration,
            "rate": self.run.rate,
            "q0": np.asarray(self.initial.q),
            "dq0": np.asarray(self.initial.dq),
            "theta_hat0": None if th is None else np.asarray(th),
            "sensors": self.sensors,
            "actuators": self.actuators,
            "substeps": self.run.substeps,
            "payload": self.payload,
            "excavation": self.excavation,
            "tracker": self.tracker_settings(),
            "tracker_flags": self.tracker.flags,
        }

    def tracker_settings(self) -> TrackerSettings | None:
        """The tracker to run: on when asked, or by default when the payload changes."""
        on = self.tracker.enabled
        if on is None:
            on = self.payload is not None or self.excavation is not None
        if not on:
            return None
        from ..estimation.online import TrackerSettings

        return TrackerSettings(window=self.gains.window)

    def to_dict(self) -> dict[str, Any]:
        """The TOML-file form (every key)."""
        g = self.gains
        gamma: Any = g.gamma
        if not isinstance(gamma, int | float):
            gamma = np.asarray(gamma).tolist()
        robot: dict[str, Any] = {
            "gravity": self.robot.gravity,
            "q_offset": list(self.robot.q_offset),
        }
        if self.robot.urdf is not None:
            robot["urdf"] = self.robot.urdf
        if self.robot.regolith_mass is not None:
            robot["regolith_mass"] = self.robot.regolith_mass
        initial: dict[str, Any] = {"q": list(self.initial.q), "dq": list(self.initial.dq)}
        if self.initial.theta_hat is not None:
            initial["theta_hat"] = list(self.initial.theta_hat)
        sensors = {k: v for k, v in dataclasses.asdict(self.sensors).items() if v is not None}
        sensors = {k: list(v) if isinstance(v, tuple) else v for k, v in sensors.items()}
        actuators = {k: v for k, v in dataclasses.asdict(self.actuators).items() if v is not None}
        actuators = {k: list(v) if isinstance(v, tuple) else v for k, v in actuators.items()}
        gains: dict[str, Any] = {
            "k": g.k,
            "alpha": g.alpha,
            "gamma": gamma,
            "k_icl": g.k_icl,
            "window": g.window,
            "lambda_stop": g.policy.lambda_stop,
            "policy": g.policy.name,
            "data_gain": g.policy.data_gain,
        }
        if g.policy.skip_reversals is not None:
            gains["skip_reversals"] = g.policy.skip_reversals
        return {
            "robot": robot,
            "gains": gains,
            "initial": initial,
            "trajectory": {
                "q1": self.trajectory.joints[0].to_dict(),
                "q2": self.trajectory.joints[1].to_dict(),
            },
            "run": dataclasses.asdict(self.run),
            "sensors": sensors,
            "actuators": actuators,
            **self._payload_dict(),
        }

    def _payload_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.payload is not None:
            out["payload"] = {"schedule": [list(p) for p in self.payload.points]}
        if self.excavation is not None:
            e = self.excavation
            out["excavation"] = {
                "intervals": [list(i) for i in e.intervals],
                "arm_torque": list(e.arm_torque),
                "drum_torque": list(e.drum_torque),
                "correlation_time_s": e.correlation_time_s,
                "seed": e.seed,
            }
        tr = self.tracker
        if tr.enabled is not None or not tr.flags:
            out["tracker"] = {
                "flags": tr.flags,
                **({} if tr.enabled is None else {"enabled": tr.enabled}),
            }
        return out

    def to_toml(self) -> str:
        """The scenario as TOML text (round-trips through :func:`parse_scenario`)."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())


def default_scenario() -> Scenario:
    """The paper's simulation (Table 1, §V): 3 kg regolith, lunar gravity, 20 s at 1 kHz."""
    return Scenario()


# --- parsing --------------------------------------------------------------------------------


def _number(
    key: str, value: Any, path: Path | None, *, positive: bool = False, nonneg: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"must be a finite number, got {value!r}", key, value, path)
    if positive and value <= 0:
        raise ScenarioError(f"must be > 0, got {value!r}", key, value, path)
    if nonneg and value < 0:
        raise ScenarioError(f"must be >= 0, got {value!r}", key, value, path)
    return float(value)


def _vector(
    key: str, value: Any, n: int, path: Path | None, *, nonneg: bool = False
) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ScenarioError(f"must be a list of {n} numbers, got {value!r}", key, value, path)
    return tuple(_number(f"{key}[{i}]", v, path, nonneg=nonneg) for i, v in enumerate(value))


def _check_keys(
    section: str, data: Mapping[str, Any], allowed: set[str], path: Path | None
) -> None:
    for key in data:
        if key not in allowed:
            raise ScenarioError(
                f"unknown key; allowed keys of [{section}] are {sorted(allowed)}",
                f"{section}.{key}" if section else key,
                data[key],
                path,
            )


def _joint(key: str, value: Any, path: Path | None) -> JointCosines:
    if not isinstance(value, Mapping):
        raise ScenarioError(
            "must be a table {offset = ..., cos = [[A, ω, φ], ...]}", key, value, path
        )
    _check_keys(key, value, {"offset", "cos"}, path)
    offset = _number(f"{key}.offset", value.get("offset", 0.0), path)
    terms = value.get("cos", [])
    if not isinstance(terms, list):
        raise ScenarioError(
            "must be a list of [amplitude, angular_frequency, phase]", f"{key}.cos", terms, path
        )
    parsed = tuple(_vector(f"{key}.cos[{i}]", t, 3, path) for i, t in enumerate(terms))
    return JointCosines(offset, parsed)  # type: ignore[arg-type]


_SECTIONS = (
    "robot",
    "gains",
    "initial",
    "trajectory",
    "run",
    "sensors",
    "actuators",
    "payload",
    "excavation",
    "tracker",
)
_GAIN_KEYS = {
    "k",
    "alpha",
    "gamma",
    "k_icl",
    "window",
    "lambda_stop",
    "policy",
    "data_gain",
    "skip_reversals",
}


def parse_scenario(
    data: Mapping[str, Any], path: Path | None = None, base: Scenario | None = None
) -> Scenario:
    """A scenario from a parsed TOML mapping; missing keys come from ``base`` (default: the
    paper's).

    Raises:
        ScenarioError: unknown key, wrong type or length, non-physical value.
    """
    base = base or default_scenario()
    _check_keys("", data, set(_SECTIONS), path)
    for name, section in data.items():
        if not isinstance(section, Mapping):
            raise ScenarioError("must be a table [section]", name, section, path)
    robot = _parse_robot(data.get("robot", {}), base.robot, path)
    gains = _parse_gains(data.get("gains", {}), base.gains, path)
    initial = _parse_initial(data.get("initial", {}), base.initial, path)
    trajectory = _parse_trajectory(data.get("trajectory", {}), base.trajectory, path)
    run = _parse_run(data.get("run", {}), base.run, gains, path)
    sensors = _parse_sensors(data.get("sensors", {}), base.sensors, path)
    actuators = _parse_actuators(data.get("actuators", {}), base.actuators, path)
    payload = _parse_payload(data.get("payload"), base.payload, path)
    if payload is not None and "regolith_mass" in data.get("robot", {}):
        raise ScenarioError(
            "give the regolith mass either as [payload] schedule or as robot.regolith_mass, "
            "not both",
            "robot.regolith_mass",
            data["robot"]["regolith_mass"],
            path,
        )
    excavation = _parse_excavation(data.get("excavation"), base.excavation, path)
    tracker = _parse_tracker(data.get("tracker", {}), base.tracker, path)
    return Scenario(
        robot,
        gains,
        initial,
        trajectory,
        run,
        sensors,
        actuators,
        path,
        payload,
        excavation,
        tracker,
    )


def _parse_robot(r: Mapping[str, Any], base: RobotSettings, path: Path | None) -> RobotSettings:
    _check_keys("robot", r, {"urdf", "gravity", "regolith_mass", "q_offset"}, path)
    urdf = r.get("urdf", base.urdf)
    if urdf is not None:
        if not isinstance(urdf, str):
            raise ScenarioError("must be a path string", "robot.urdf", urdf, path)
        if path is not None and "urdf" in r and not Path(urdf).is_absolute():
            local = (path.parent / urdf).resolve()
            shipped = urdf_dir() / urdf
            # a bare name not beside the scenario: the shipped URDF of that name
            use_shipped = not local.exists() and Path(urdf).name == urdf and shipped.is_file()
            urdf = str(shipped if use_shipped else local)
    m_reg = r.get("regolith_mass", base.regolith_mass)
    g = _number("robot.gravity", r.get("gravity", base.gravity), path, positive=True)
    lo, hi = GRAVITY_RANGE_M_S2
    if not lo <= g <= hi:
        raise ScenarioError(
            f"must be a plausible gravity, {lo:g} to {hi:g} m/s², got {g!r}",
            "robot.gravity",
            g,
            path,
        )
    return RobotSettings(
        urdf=urdf,
        gravity=g,
        regolith_mass=(
            None if m_reg is None else _number("robot.regolith_mass", m_reg, path, nonneg=True)
        ),
        q_offset=_vector("robot.q_offset", r.get("q_offset", list(base.q_offset)), 2, path),  # type: ignore[arg-type]
    )


def _parse_policy(g: Mapping[str, Any], base: StackPolicy, path: Path | None) -> StackPolicy:
    policy_name = g.get("policy", base.name)
    if policy_name not in POLICIES:
        raise ScenarioError(f"must be one of {list(POLICIES)}", "gains.policy", policy_name, path)
    skip = g.get("skip_reversals", base.skip_reversals)
    if skip is not None and not isinstance(skip, bool):
        raise ScenarioError("must be true or false", "gains.skip_reversals", skip, path)
    return StackPolicy(
        name=policy_name,
        lambda_stop=_number(
            "gains.lambda_stop", g.get("lambda_stop", base.lambda_stop), path, positive=True
        ),
        data_gain=_number(
            "gains.data_gain", g.get("data_gain", base.data_gain), path, positive=True
        ),
        skip_reversals=skip,
    )


def _parse_gamma(gamma_raw: Any, path: Path | None) -> Any:
    """Γ: a scalar, 9 diagonal entries or a 9×9 matrix (rows)."""
    if isinstance(gamma_raw, list):
        if len(gamma_raw) == 9 and all(isinstance(x, list) for x in gamma_raw):
            return tuple(
                _vector(f"gains.gamma[{i}]", row, 9, path) for i, row in enumerate(gamma_raw)
            )
        gamma = _vector("gains.gamma", gamma_raw, 9, path)
        if any(x <= 0 for x in gamma):
            raise ScenarioError("diagonal entries must be > 0", "gains.gamma", gamma_raw, path)
        return gamma
    if isinstance(gamma_raw, tuple):
        return gamma_raw
    return _number("gains.gamma", gamma_raw, path, positive=True)


def _parse_gains(g: Mapping[str, Any], bg: Gains, path: Path | None) -> Gains:
    _check_keys("gains", g, _GAIN_KEYS, path)
    policy = _parse_policy(g, bg.policy, path)
    gamma = _parse_gamma(g.get("gamma", bg.gamma), path)
    try:
        return Gains(
            k=_number("gains.k", g.get("k", bg.k), path, positive=True),
            alpha=_number("gains.alpha", g.get("alpha", bg.alpha), path, positive=True),
            gamma=gamma,
            k_icl=_number("gains.k_icl", g.get("k_icl", bg.k_icl), path, positive=True),
            window=_number("gains.window", g.get("window", bg.window), path, positive=True),
            policy=policy,
        )
    except ValueError as exc:
        if isinstance(exc, RassorError):
            raise
        raise ScenarioError(str(exc), "gains", None, path) from exc


def _parse_initial(
    i: Mapping[str, Any], base: InitialSettings, path: Path | None
) -> InitialSettings:
    _check_keys("initial", i, {"q", "dq", "theta_hat"}, path)
    th = i.get("theta_hat", base.theta_hat)
    return InitialSettings(
        q=_vector("initial.q", i.get("q", list(base.q)), 2, path),  # type: ignore[arg-type]
        dq=_vector("initial.dq", i.get("dq", list(base.dq)), 2, path),  # type: ignore[arg-type]
        theta_hat=None if th is None else _vector("initial.theta_hat", list(th), 9, path),
    )


def _parse_trajectory(
    tr: Mapping[str, Any], base: CosineTrajectory, path: Path | None
) -> CosineTrajectory:
    _check_keys("trajectory", tr, {"q1", "q2"}, path)
    try:
        return CosineTrajectory(
            _joint("trajectory.q1", tr["q1"], path) if "q1" in tr else base.joints[0],
            _joint("trajectory.q2", tr["q2"], path) if "q2" in tr else base.joints[1],
        )
    except ValueError as exc:
        if isinstance(exc, RassorError):
            raise
        raise ScenarioError(str(exc), "trajectory", None, path) from exc


def _parse_run(
    rn: Mapping[str, Any], base: RunSettings, gains: Gains, path: Path | None
) -> RunSettings:
    _check_keys("run", rn, {"duration", "rate", "substeps", "sampling"}, path)
    sampling = rn.get("sampling", base.sampling)
    if sampling not in SAMPLINGS:
        raise ScenarioError(f"must be one of {SAMPLINGS}", "run.sampling", sampling, path)
    substeps = rn.get("substeps", base.substeps)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ScenarioError("must be an integer >= 1", "run.substeps", substeps, path)
    run = RunSettings(
        duration=_number("run.duration", rn.get("duration", base.duration), path, positive=True),
        rate=_number("run.rate", rn.get("rate", base.rate), path, positive=True),
        substeps=substeps,
        sampling=sampling,
    )
    if run.duration <= gains.window:
        raise ScenarioError(
            f"must exceed the ICL window Δt = {gains.window} s (no data before t = Δt)",
            "run.duration",
            run.duration,
            path,
        )
    n = round(gains.window * run.rate)
    if n < 1 or abs(n / run.rate - gains.window) > 1e-9 * gains.window:
        raise ScenarioError(
            f"the window Δt = {gains.window} s must be a whole number of control periods "
            f"1/rate = {1 / run.rate:g} s",
            "run.rate",
            run.rate,
            path,
        )
    return run


def _flag(key: str, value: Any, path: Path | None) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError("must be true or false", key, value, path)
    return value


def _pairs(key: str, value: Any, path: Path | None) -> tuple[tuple[float, float], ...]:
    """[[a, b], …] of finite numbers."""
    if not isinstance(value, list) or not all(isinstance(v, list) and len(v) == 2 for v in value):
        raise ScenarioError("must be a list of [number, number] pairs", key, value, path)
    return tuple(
        (_number(f"{key}[{i}]", a, path), _number(f"{key}[{i}]", b, path))
        for i, (a, b) in enumerate(value)
    )


def _parse_payload(
    p: Any, base: PayloadSchedule | None, path: Path | None
) -> PayloadSchedule | None:
    if p is None:
        return base
    _check_keys("payload", p, {"schedule"}, path)
    if "schedule" not in p:
        raise ScenarioError("needs schedule = [[t_s, kg], …]", "payload.schedule", None, path)
    try:
        return PayloadSchedule(_pairs("payload.schedule", p["schedule"], path))
    except NonPhysicalParameterError as exc:
        raise ScenarioError(str(exc), "payload.schedule", p["schedule"], path) from exc


def _parse_excavation(e: Any, base: Excavation | None, path: Path | None) -> Excavation | None:
    if e is None:
        return base
    keys = {"intervals", "arm_torque", "drum_torque", "correlation_time_s", "seed"}
    _check_keys("excavation", e, keys, path)
    d = base or Excavation()
    kw: dict[str, Any] = {"intervals": _pairs("excavation.intervals", e.get("intervals", []), path)}
    for name in ("arm_torque", "drum_torque"):
        kw[name] = _vector(f"excavation.{name}", e.get(name, list(getattr(d, name))), 2, path)
    kw["correlation_time_s"] = _number(
        "excavation.correlation_time_s",
        e.get("correlation_time_s", d.correlation_time_s),
        path,
        positive=True,
    )
    kw["seed"] = _integer("excavation.seed", e.get("seed", d.seed), 0, path)
    try:
        return Excavation(**kw)
    except NonPhysicalParameterError as exc:
        raise ScenarioError(str(exc), f"excavation.{exc.name}", exc.value, path) from exc


def _parse_tracker(t: Mapping[str, Any], base: TrackerChoice, path: Path | None) -> TrackerChoice:
    _check_keys("tracker", t, {"enabled", "flags"}, path)
    enabled = t.get("enabled", base.enabled)
    if enabled is not None:
        enabled = _flag("tracker.enabled", enabled, path)
    return TrackerChoice(enabled, _flag("tracker.flags", t.get("flags", base.flags), path))


def _integer(key: str, value: Any, minimum: int, path: Path | None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ScenarioError(f"must be an integer >= {minimum}", key, value, path)
    return value


def _parse_sensors(s: Mapping[str, Any], bs: SensorModel, path: Path | None) -> SensorModel:
    _check_keys("sensors", s, {f.name for f in dataclasses.fields(SensorModel)}, path)
    counts = s.get("encoder_counts_per_rev", bs.encoder_counts_per_rev)
    if counts is not None:
        counts = _integer("sensors.encoder_counts_per_rev", counts, 2, path)

    def nonneg(name: str) -> float:
        return _number(f"sensors.{name}", s.get(name, getattr(bs, name)), path, nonneg=True)

    return SensorModel(
        q_noise_std=nonneg("q_noise_std"),
        dq_noise_std=nonneg("dq_noise_std"),
        tau_noise_std=nonneg("tau_noise_std"),
        tau_bias=_vector("sensors.tau_bias", s.get("tau_bias", list(bs.tau_bias)), 2, path),  # type: ignore[arg-type]
        tau_drift=_vector("sensors.tau_drift", s.get("tau_drift", list(bs.tau_drift)), 2, path),  # type: ignore[arg-type]
        encoder_counts_per_rev=counts,
        rate_sensor=_flag("sensors.rate_sensor", s.get("rate_sensor", bs.rate_sensor), path),
        velocity_filter_hz=_number(
            "sensors.velocity_filter_hz",
            s.get("velocity_filter_hz", bs.velocity_filter_hz),
            path,
            positive=True,
        ),
        seed=_integer("sensors.seed", s.get("seed", bs.seed), 0, path),
    )


def _parse_actuators(a: Mapping[str, Any], ba: ActuatorModel, path: Path | None) -> ActuatorModel:
    _check_keys("actuators", a, {"saturate", "effort_scale", "tau_limit"}, path)
    sat = a.get("saturate", ba.saturate)
    if not isinstance(sat, bool):
        raise ScenarioError("must be true or false", "actuators.saturate", sat, path)
    lim = a.get("tau_limit", None if ba.tau_limit is None else list(ba.tau_limit))
    actuators = ActuatorModel(
        saturate=sat,
        effort_scale=_number(
            "actuators.effort_scale", a.get("effort_scale", ba.effort_scale), path, positive=True
        ),
        tau_limit=None
        if lim is None
        else _vector("actuators.tau_limit", lim, 2, path, nonneg=True),  # type: ignore[arg-type]
    )
    if actuators.tau_limit is not None and min(actuators.tau_limit) <= 0:
        raise ScenarioError("limits must be > 0", "actuators.tau_limit", lim, path)
    return actuators


def load_scenario(path: str | Path, base: Scenario | None = None) -> Scenario:
    """Read a scenario TOML file (keys it does not give come from ``base``/the paper's).

    The file must be UTF-8 text; a leading byte-order mark is accepted and ignored.

    Raises:
        ScenarioError: missing file, not a regular file, not UTF-8, bad TOML, unknown key or
            bad value.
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
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"is not valid TOML ({exc})", "file", str(p), p) from exc
    return parse_scenario(data, p, base)


def run_scenario(
    scenario: Scenario,
    progress: Callable[[int], None] | None = None,
    robot: RobotModel | None = None,
) -> SimulationResult:
    """Simulate a scenario (the plant is ``scenario.load_robot()`` unless ``robot`` is given).

    Raises:
        NonPhysicalParameterError, UrdfError: bad robot settings.
        SimulationDivergedError: the run diverged.
    """
    robot = robot or scenario.load_robot()
    if scenario.sensors.velocity_filter_hz <= 0:
        raise NonPhysicalParameterError(
            "velocity_filter_hz must be > 0",
            "velocity_filter_hz",
            scenario.sensors.velocity_filter_hz,
        )
    if scenario.run.sampling == "continuous":
        return _run_continuous(scenario, robot, progress)
    return simulate(
        robot, scenario.trajectory, scenario.gains, progress=progress, **scenario.simulate_kwargs()
    )


def _run_continuous(
    scenario: Scenario, robot: RobotModel, progress: Callable[[int], None] | None
) -> SimulationResult:
    """The paper's continuous-time simulation (perfect sensors, no payload changes)."""
    from .continuous import simulate_continuous

    if not scenario.sensors.perfect or scenario.payload is not None or scenario.excavation:
        raise ScenarioError(
            "the continuous-time simulation has perfect sensors and a constant payload: drop "
            '[sensors], [payload] and [excavation], or use sampling = "sampled"',
            "run.sampling",
            "continuous",
            scenario.source,
        )
    th = scenario.initial.theta_hat
    return simulate_continuous(
        robot,
        scenario.trajectory,
        scenario.gains,
        duration=scenario.run.duration,
        rate=scenario.run.rate,
        q0=np.asarray(scenario.initial.q),
        dq0=np.asarray(scenario.initial.dq),
        theta_hat0=None if th is None else np.asarray(th),
        progress=progress,
    )
