"""Parsing a scenario's TOML mapping into a :class:`~rassor_pin.sim.scenario.Scenario`.

Two steps: ``[robot]`` first (the URDF is loaded and checked), then every other section
against that robot — its joint count for the per-joint lists, its parameter count for Γ and
θ̂(0), its payload links for ``[payload.<link>]`` and ``[excavation.<link>]``, its defaults for
what is not given. Every error names the key (:class:`ScenarioError`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..control.gains import Gains
from ..control.gains_scaling import default_gains
from ..control.icl import POLICIES, StackPolicy, window_samples
from ..control.trajectory import CosineTrajectory, JointCosines, paper_trajectory
from ..dynamics.parameterization import KINDS, parameterization
from ..dynamics.regressor import Regressor
from ..exceptions import NonPhysicalParameterError, PayloadLinkError, RassorError, ScenarioError
from ..model.files import resolve_urdf
from ..model.loading import LUNAR_GRAVITY, MAX_GRAVITY, MIN_GRAVITY, load_model
from ..model.robot import RobotModel
from .excavation import Excavation, PayloadSchedule
from .scenario_types import (
    SAMPLINGS,
    InitialSettings,
    RobotSettings,
    RunSettings,
    Scenario,
    TrackerChoice,
)
from .sensors import ActuatorModel, SensorModel

__all__ = ["merge_overrides", "parse_scenario"]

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
_EXCAVATION_KEYS = {"intervals", "arm_torque", "drum_torque", "correlation_time_s", "seed"}


# --- values ----------------------------------------------------------------------------------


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
    key: str, value: Any, n: int, path: Path | None, *, nonneg: bool = False, one: bool = False
) -> tuple[float, ...]:
    """n numbers (``one``: or a single number / one-entry list for every one)."""
    if one and not isinstance(value, list | tuple):
        return (_number(key, value, path, nonneg=nonneg),) * n
    if not isinstance(value, list | tuple) or not (len(value) == n or (one and len(value) == 1)):
        what = f"{n} numbers" + (" (one per joint) or one number" if one else "")
        raise ScenarioError(f"must be a list of {what}, got {value!r}", key, value, path)
    out = tuple(_number(f"{key}[{i}]", v, path, nonneg=nonneg) for i, v in enumerate(value))
    return out * n if len(out) == 1 and n > 1 else out


def _integer(key: str, value: Any, minimum: int, path: Path | None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ScenarioError(f"must be an integer >= {minimum}", key, value, path)
    return value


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


def _check_keys(
    section: str, data: Mapping[str, Any], allowed: set[str], path: Path | None
) -> None:
    if not isinstance(data, Mapping):
        raise ScenarioError("must be a table [section]", section, data, path)
    for key in data:
        if key not in allowed:
            raise ScenarioError(
                f"unknown key; allowed keys of [{section}] are {sorted(allowed)}",
                f"{section}.{key}" if section else key,
                data[key],
                path,
            )


# --- the robot ---------------------------------------------------------------------------------


def _urdf(value: Any, path: Path | None) -> str | None:
    """A URDF path: a shipped name, or relative to the scenario file."""
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        raise ScenarioError("must be a path string", "robot.urdf", value, path)
    local = Path(value) if path is None or Path(value).is_absolute() else path.parent / value
    if local.exists() or Path(value).name != value:
        return str(local.resolve())
    return str(resolve_urdf(value))


def _robot_settings(r: Mapping[str, Any], path: Path | None) -> RobotSettings:
    keys = {
        "urdf",
        "gravity",
        "payload_links",
        "q_offset",
        "regolith_mass",
        "payload_masses",
        "parameterization",
    }
    _check_keys("robot", r, keys, path)
    g = _number("robot.gravity", r.get("gravity", LUNAR_GRAVITY), path, positive=True)
    if not MIN_GRAVITY <= g <= MAX_GRAVITY:
        raise ScenarioError(
            f"must be a plausible gravity, {MIN_GRAVITY:g} to {MAX_GRAVITY:g} m/s², got {g!r}",
            "robot.gravity",
            g,
            path,
        )
    links = r.get("payload_links")
    if links is not None and not (
        isinstance(links, list) and all(isinstance(x, str) for x in links)
    ):
        raise ScenarioError("must be a list of link names", "robot.payload_links", links, path)
    kind = r.get("parameterization")
    if kind is not None and kind not in KINDS:
        raise ScenarioError(f"must be one of {list(KINDS)}", "robot.parameterization", kind, path)
    q_off = r.get("q_offset")
    if q_off is not None and not isinstance(q_off, list):
        raise ScenarioError(
            "must be a list of numbers (one per joint)", "robot.q_offset", q_off, path
        )
    return RobotSettings(
        urdf=_urdf(r.get("urdf"), path),
        gravity=g,
        payload_links=None if links is None else tuple(links),
        q_offset=None
        if q_off is None
        else tuple(_number(f"robot.q_offset[{i}]", v, path) for i, v in enumerate(q_off)),
        payload_masses=_payload_masses(r, path),
        parameterization=kind,
    )


def _payload_masses(r: Mapping[str, Any], path: Path | None) -> tuple[tuple[str, float], ...]:
    masses = r.get("payload_masses", {})
    if not isinstance(masses, Mapping):
        raise ScenarioError("must be a table {link = kg}", "robot.payload_masses", masses, path)
    out = [
        (str(k), _number(f"robot.payload_masses.{k}", v, path, nonneg=True))
        for k, v in masses.items()
    ]
    if "regolith_mass" in r:
        out.append(("", _number("robot.regolith_mass", r["regolith_mass"], path, nonneg=True)))
    return tuple(out)


def _load_robot(s: RobotSettings, path: Path | None) -> RobotModel:
    try:
        robot = load_model(
            s.urdf,
            s.gravity,
            payload_links=s.payload_links,
            q_offset=s.q_offset,
            with_geometry=False,
        )
    except PayloadLinkError as exc:
        raise ScenarioError(str(exc), "robot.payload_links", exc.link, path) from exc
    except NonPhysicalParameterError as exc:
        if exc.name != "q_offset":
            raise
        raise ScenarioError(str(exc), "robot.q_offset", list(exc.value), path) from exc
    masses = {}
    for link, kg in s.payload_masses:
        key = f"robot.payload_masses.{link}" if link else "robot.regolith_mass"
        if link == "" and len(robot.payload_links) == 1:
            link = robot.payload_links[0]
        if link not in robot.payload_links:
            raise ScenarioError(
                f"{robot.name} has payload links {list(robot.payload_links) or 'none'}"
                + (
                    ""
                    if link
                    else ": regolith_mass needs exactly one payload link; use "
                    "payload_masses = {link = kg}"
                ),
                key,
                kg,
                path,
            )
        masses[link] = kg
    return robot.with_payload_masses(masses) if masses else robot


# --- sections that depend on the robot -------------------------------------------------------


def _policy(g: Mapping[str, Any], base: StackPolicy, path: Path | None) -> StackPolicy:
    name = g.get("policy", base.name)
    if name not in POLICIES:
        raise ScenarioError(f"must be one of {list(POLICIES)}", "gains.policy", name, path)
    skip = g.get("skip_reversals", base.skip_reversals)
    if skip is not None and not isinstance(skip, bool):
        raise ScenarioError("must be true or false", "gains.skip_reversals", skip, path)
    return StackPolicy(
        name=name,
        lambda_stop=_number(
            "gains.lambda_stop", g.get("lambda_stop", base.lambda_stop), path, positive=True
        ),
        data_gain=_number(
            "gains.data_gain", g.get("data_gain", base.data_gain), path, positive=True
        ),
        skip_reversals=skip,
    )


def _gamma(raw: Any, p: int, path: Path | None) -> Any:
    """Γ: one number, p diagonal entries or a p×p matrix (rows)."""
    if isinstance(raw, list):
        if len(raw) == p and all(isinstance(x, list) for x in raw):
            return tuple(_vector(f"gains.gamma[{i}]", row, p, path) for i, row in enumerate(raw))
        gamma = _vector("gains.gamma", raw, p, path)
        if any(x <= 0 for x in gamma):
            raise ScenarioError("diagonal entries must be > 0", "gains.gamma", raw, path)
        return gamma
    if isinstance(raw, tuple):
        return raw
    return _number("gains.gamma", raw, path, positive=True)


def _gains(g: Mapping[str, Any], reg: Regressor, rate: float, path: Path | None) -> Gains:
    _check_keys("gains", g, _GAIN_KEYS, path)
    window = _number("gains.window", g.get("window", 0.2), path, positive=True)
    policy = _policy(g, StackPolicy(), path)
    try:
        base = default_gains(reg, rate, window=window, policy=policy)
        k = g.get("k", base.k)
        return Gains(
            k=_vector("gains.k", k, reg.n, path, one=True)
            if isinstance(k, list | tuple)
            else _number("gains.k", k, path, positive=True),
            alpha=_number("gains.alpha", g.get("alpha", base.alpha), path, positive=True),
            gamma=_gamma(g.get("gamma", base.gamma), reg.p, path),
            k_icl=_number("gains.k_icl", g.get("k_icl", base.k_icl), path, positive=True),
            window=window,
            policy=policy,
        )
    except ValueError as exc:
        if isinstance(exc, RassorError):
            raise
        raise ScenarioError(str(exc), "gains", None, path) from exc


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


def _trajectory(tr: Mapping[str, Any], robot: RobotModel, path: Path | None) -> CosineTrajectory:
    n = robot.nv
    names = [f"q{i + 1}" for i in range(n)]
    _check_keys("trajectory", tr, set(names), path)
    base = paper_trajectory() if robot.paper is not None else None
    joints = []
    for i, name in enumerate(names):
        if name in tr:
            joints.append(_joint(f"trajectory.{name}", tr[name], path))
        elif base is not None:
            joints.append(base.joints[i])
        else:
            raise ScenarioError(
                f"{robot.name} has {n} joints {list(robot.joint_names)}: give q1 … q{n} (e.g. "
                "`rassor-pin excite --urdf FILE --out S.toml` writes an exciting one)",
                f"trajectory.{name}",
                None,
                path,
            )
    return CosineTrajectory(*joints)


def _initial(i: Mapping[str, Any], robot: RobotModel, p: int, path: Path | None) -> InitialSettings:
    _check_keys("initial", i, {"q", "dq", "theta_hat"}, path)
    n = robot.nv
    return InitialSettings(
        q=None if "q" not in i else _vector("initial.q", i["q"], n, path),
        dq=None if "dq" not in i else _vector("initial.dq", i["dq"], n, path),
        theta_hat=None
        if "theta_hat" not in i
        else _vector("initial.theta_hat", i["theta_hat"], p, path),
    )


def _run(rn: Mapping[str, Any], path: Path | None) -> RunSettings:
    _check_keys("run", rn, {"duration", "rate", "substeps", "sampling"}, path)
    sampling = rn.get("sampling", "sampled")
    if sampling not in SAMPLINGS:
        raise ScenarioError(f"must be one of {list(SAMPLINGS)}", "run.sampling", sampling, path)
    return RunSettings(
        duration=_number("run.duration", rn.get("duration", 20.0), path, positive=True),
        rate=_number("run.rate", rn.get("rate", 1000.0), path, positive=True),
        substeps=_integer("run.substeps", rn.get("substeps", 1), 1, path),
        sampling=sampling,
    )


def _check_timing(run: RunSettings, gains: Gains, path: Path | None) -> None:
    """The run longer than one window, and the window a whole number of periods."""
    if run.duration <= gains.window:
        raise ScenarioError(
            f"must exceed the ICL window Δt = {gains.window} s (no data before t = Δt)",
            "run.duration",
            run.duration,
            path,
        )
    try:
        window_samples(gains.window, 1.0 / run.rate)
    except ValueError:
        raise ScenarioError(
            f"the window Δt = {gains.window} s must be a whole number of control periods "
            f"1/rate = {1 / run.rate:g} s; choose a rate such as {1000:g} Hz",
            "run.rate",
            run.rate,
            path,
        ) from None


def _sensors(s: Mapping[str, Any], n: int, path: Path | None) -> SensorModel:
    _check_keys("sensors", s, {f.name for f in dataclasses.fields(SensorModel)}, path)
    counts = s.get("encoder_counts_per_rev")
    d = SensorModel()

    def nonneg(name: str) -> float:
        return _number(f"sensors.{name}", s.get(name, getattr(d, name)), path, nonneg=True)

    return SensorModel(
        q_noise_std=nonneg("q_noise_std"),
        dq_noise_std=nonneg("dq_noise_std"),
        tau_noise_std=nonneg("tau_noise_std"),
        tau_bias=_vector("sensors.tau_bias", s["tau_bias"], n, path, one=True)
        if "tau_bias" in s
        else (),
        tau_drift=_vector("sensors.tau_drift", s["tau_drift"], n, path, one=True)
        if "tau_drift" in s
        else (),
        encoder_counts_per_rev=None
        if counts is None
        else _integer("sensors.encoder_counts_per_rev", counts, 2, path),
        rate_sensor=_flag("sensors.rate_sensor", s.get("rate_sensor", True), path),
        velocity_filter_hz=_number(
            "sensors.velocity_filter_hz", s.get("velocity_filter_hz", 50.0), path, positive=True
        ),
        seed=_integer("sensors.seed", s.get("seed", 0), 0, path),
    )


def _actuators(a: Mapping[str, Any], n: int, path: Path | None) -> ActuatorModel:
    _check_keys("actuators", a, {"saturate", "effort_scale", "tau_limit"}, path)
    lim = (
        None
        if "tau_limit" not in a
        else _vector("actuators.tau_limit", a["tau_limit"], n, path, one=True)
    )
    if lim is not None and min(lim) <= 0:
        raise ScenarioError("limits must be > 0", "actuators.tau_limit", a["tau_limit"], path)
    return ActuatorModel(
        saturate=_flag("actuators.saturate", a.get("saturate", False), path),
        effort_scale=_number(
            "actuators.effort_scale", a.get("effort_scale", 1.0), path, positive=True
        ),
        tau_limit=lim,
    )


def _per_link(
    section: str, raw: Any, robot: RobotModel, keys: set[str], path: Path | None
) -> dict[str, tuple[str, Any]]:
    """``[section]`` (the one payload link's) or ``[section.<link>]`` tables: link → (the key
    that names the table in messages, the table)."""
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise ScenarioError("must be a table", section, raw, path)
    links = robot.payload_links
    if set(raw) <= keys:  # the flat form: the robot's one payload link
        if len(links) != 1:
            raise ScenarioError(
                f"{robot.name} has payload links {list(links)}: give one [{section}.<link>] per "
                "link",
                section,
                None,
                path,
            )
        return {links[0]: (section, raw)}
    for link in raw:
        if link not in links:
            raise ScenarioError(
                f"is not a payload link of {robot.name} ({list(links) or 'none'}; name more with "
                f"robot.payload_links), nor a key of [{section}] ({sorted(keys)})",
                f"{section}.{link}",
                None,
                path,
            )
    return {link: (f"{section}.{link}", table) for link, table in raw.items()}


def _payloads(raw: Any, robot: RobotModel, path: Path | None) -> dict[str, PayloadSchedule]:
    out = {}
    for link, (key, p) in _per_link("payload", raw, robot, {"schedule"}, path).items():
        _check_keys(key, p, {"schedule"}, path)
        if "schedule" not in p:
            raise ScenarioError("needs schedule = [[t_s, kg], …]", f"{key}.schedule", None, path)
        try:
            out[link] = PayloadSchedule(_pairs(f"{key}.schedule", p["schedule"], path))
        except NonPhysicalParameterError as exc:
            raise ScenarioError(str(exc), f"{key}.schedule", p["schedule"], path) from exc
    return out


def _excavations(raw: Any, robot: RobotModel, path: Path | None) -> dict[str, Excavation]:
    out = {}
    for link, (key, e) in _per_link("excavation", raw, robot, _EXCAVATION_KEYS, path).items():
        _check_keys(key, e, _EXCAVATION_KEYS, path)
        d = Excavation()
        kw: dict[str, Any] = {"intervals": _pairs(f"{key}.intervals", e.get("intervals", []), path)}
        for name in ("arm_torque", "drum_torque"):
            kw[name] = _vector(f"{key}.{name}", e.get(name, list(getattr(d, name))), 2, path)
        kw["correlation_time_s"] = _number(
            f"{key}.correlation_time_s",
            e.get("correlation_time_s", d.correlation_time_s),
            path,
            positive=True,
        )
        kw["seed"] = _integer(f"{key}.seed", e.get("seed", d.seed), 0, path)
        try:
            out[link] = Excavation(**kw)
        except NonPhysicalParameterError as exc:
            raise ScenarioError(str(exc), f"{key}.{exc.name}", exc.value, path) from exc
    return out


def _tracker(t: Mapping[str, Any], path: Path | None) -> TrackerChoice:
    _check_keys("tracker", t, {"enabled", "flags"}, path)
    enabled = t.get("enabled")
    return TrackerChoice(
        None if enabled is None else _flag("tracker.enabled", enabled, path),
        _flag("tracker.flags", t.get("flags", True), path),
    )


def parse_scenario(data: Mapping[str, Any], path: Path | None = None) -> Scenario:
    """A scenario from a parsed TOML mapping (the robot's defaults for missing keys).

    Raises:
        ScenarioError: unknown key, wrong type or length, non-physical value (naming it).
        UrdfError, NonPhysicalParameterError: the robot cannot be used.
    """
    _check_keys("", data, set(_SECTIONS), path)
    for name, section in data.items():
        if not isinstance(section, Mapping):
            raise ScenarioError("must be a table [section]", name, section, path)
    settings = _robot_settings(data.get("robot", {}), path)
    robot = _load_robot(settings, path)
    param = parameterization(robot, settings.parameterization)
    run = _run(data.get("run", {}), path)
    gains = _gains(data.get("gains", {}), Regressor(robot, param), run.rate, path)
    _check_timing(run, gains, path)
    clean = copy.deepcopy(dict(data))
    clean.setdefault("robot", {})
    if settings.urdf is not None:
        clean["robot"]["urdf"] = settings.urdf
    return Scenario(
        robot=robot,
        param=param,
        settings=settings,
        gains=gains,
        initial=_initial(data.get("initial", {}), robot, param.n, path),
        trajectory=_trajectory(data.get("trajectory", {}), robot, path),
        run=run,
        sensors=_sensors(data.get("sensors", {}), robot.nv, path),
        actuators=_actuators(data.get("actuators", {}), robot.nv, path),
        payloads=_payloads(data.get("payload"), robot, path),
        excavation=_excavations(data.get("excavation"), robot, path),
        tracker=_tracker(data.get("tracker", {}), path),
        source=path,
        data=clean,
    )


def merge_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``data`` with dotted-key overrides set (``{"sensors.seed": 3}``); a
    ``robot.urdf`` override is resolved like the file's (a shipped name, or a path)."""
    out = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        parts = key.split(".")
        if key == "robot.urdf" and isinstance(value, str):
            value = str(resolve_urdf(value))
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ScenarioError("is not a table", ".".join(parts[:-1]), node)
        node[parts[-1]] = np.asarray(value).tolist() if isinstance(value, np.ndarray) else value
    return out
