"""Parsing a scenario's TOML mapping into a :class:`~rassor_pin.sim.scenario.Scenario`.

Two steps: ``[robot]`` first (the URDF is loaded and checked), then every other section
against that robot — its joint count for the per-joint lists, its parameter count for Γ and
θ̂(0), its payload links for ``[payload.<link>]`` and ``[excavation.<link>]``, its defaults for
what is not given. Every error names the key (:class:`ScenarioError`). ``[gains]`` and
``[tracker]`` are read from tables of their keys (:data:`_GAIN_NUMBERS`, :data:`_GAIN_CHOICES`,
the scalar fields of :class:`~rassor_pin.estimation.online.TrackerSettings`): a new key is one
entry there.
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
from ..control.laws import LAW_NAMES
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

_SECTIONS = {"robot", "gains", "initial", "trajectory", "run", "sensors", "actuators", "payload",
             "excavation", "tracker"}  # fmt: skip
_ROBOT_KEYS = {"urdf", "gravity", "payload_links", "q_offset", "regolith_mass", "payload_masses",
               "parameterization"}  # fmt: skip
_GAIN_NUMBERS = ("alpha", "k_icl")
"""Positive numbers of ``[gains]`` passed on to :class:`Gains` (defaults: the robot's)."""
_GAIN_CHOICES = {"law": LAW_NAMES}
"""Names of ``[gains]`` passed on to :class:`Gains`, with their allowed values."""
_GAIN_KEYS = {"k", "gamma", "window", "policy", "lambda_stop", "data_gain", "skip_reversals",
              *_GAIN_NUMBERS, *_GAIN_CHOICES}  # fmt: skip
_EXCAVATION_KEYS = {"intervals", "arm_torque", "drum_torque", "correlation_time_s", "seed"}
_SENSOR_KEYS = {f.name for f in dataclasses.fields(SensorModel)}


def _number(
    key: str, value: Any, path: Path | None, positive: bool = False, nonneg: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"must be a finite number, got {value!r}", key, value, path)
    if (positive and value <= 0) or (nonneg and value < 0):
        raise ScenarioError(
            f"must be {'>' if positive else '>='} 0, got {value!r}", key, value, path
        )
    return float(value)


def _vector(
    key: str, value: Any, n: int, path: Path | None, one: bool = False
) -> tuple[float, ...]:
    """n numbers (``one``: or a single number / one-entry list for every one)."""
    if one and not isinstance(value, list | tuple):
        return (_number(key, value, path),) * n
    if not isinstance(value, list | tuple) or not (len(value) == n or (one and len(value) == 1)):
        what = f"{n} numbers" + (" (one per joint) or one number" if one else "")
        raise ScenarioError(f"must be a list of {what}, got {value!r}", key, value, path)
    out = tuple(_number(f"{key}[{i}]", v, path) for i, v in enumerate(value))
    return out * n if len(out) == 1 and n > 1 else out


def _pairs(key: str, value: Any, path: Path | None) -> tuple[tuple[float, float], ...]:
    """[[a, b], …] of finite numbers."""
    if not isinstance(value, list) or not all(isinstance(v, list) and len(v) == 2 for v in value):
        raise ScenarioError("must be a list of [number, number] pairs", key, value, path)
    return tuple(
        (_number(f"{key}[{i}]", a, path), _number(f"{key}[{i}]", b, path))
        for i, (a, b) in enumerate(value)
    )


class _Table:
    """One table of the file, its keys checked: typed reads of its keys (the default when a
    key is absent), every message naming the dotted key."""

    def __init__(self, name: str, data: Any, allowed: set[str], path: Path | None) -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError("must be a table [section]", name, data, path)
        for k in data:
            if k not in allowed:
                msg = f"unknown key; allowed keys of [{name}] are {sorted(allowed)}"
                raise ScenarioError(msg, f"{name}.{k}" if name else k, data[k], path)
        self.name, self.d, self.path = name, data, path

    def __contains__(self, k: str) -> bool:
        return k in self.d

    def key(self, k: str) -> str:
        return f"{self.name}.{k}"

    def num(self, k: str, default: Any, **kw: bool) -> float:
        return _number(self.key(k), self.d.get(k, default), self.path, **kw)

    def vec(self, k: str, n: int, default: Any = None, one: bool = False) -> tuple[float, ...]:
        return _vector(self.key(k), self.d.get(k, default), n, self.path, one)

    def int(self, k: str, default: Any, minimum: int) -> int:
        v = self.d.get(k, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            raise ScenarioError(f"must be an integer >= {minimum}", self.key(k), v, self.path)
        return v

    def flag(self, k: str, default: Any) -> bool:
        v = self.d.get(k, default)
        if not isinstance(v, bool):
            raise ScenarioError("must be true or false", self.key(k), v, self.path)
        return v

    def choice(self, k: str, default: Any, allowed: Any) -> Any:
        v = self.d.get(k, default)
        if v not in allowed:
            raise ScenarioError(f"must be one of {list(allowed)}", self.key(k), v, self.path)
        return v

    def typed(self, k: str, default: Any) -> Any:
        """A value of the type of ``default`` (a number > 0 for ``None``)."""
        if isinstance(default, bool):
            return self.flag(k, default)
        return (
            self.int(k, default, 1)
            if isinstance(default, int)
            else self.num(k, default, positive=True)
        )

    def fail(self, message: str, k: str | None = None, value: Any = None) -> ScenarioError:
        return ScenarioError(message, self.key(k) if k else self.name, value, self.path)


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


def _robot_settings(r: _Table) -> RobotSettings:
    g = r.num("gravity", LUNAR_GRAVITY, positive=True)
    if not MIN_GRAVITY <= g <= MAX_GRAVITY:
        msg = f"must be a plausible gravity, {MIN_GRAVITY:g} to {MAX_GRAVITY:g} m/s², got {g!r}"
        raise r.fail(msg, "gravity", g)
    links = r.d.get("payload_links")
    if links is not None and not (
        isinstance(links, list) and all(isinstance(x, str) for x in links)
    ):
        raise r.fail("must be a list of link names", "payload_links", links)
    kind = r.choice("parameterization", None, KINDS) if "parameterization" in r else None
    q_off = r.d.get("q_offset")
    if q_off is not None and not isinstance(q_off, list):
        raise r.fail("must be a list of numbers (one per joint)", "q_offset", q_off)
    masses = r.d.get("payload_masses", {})
    if not isinstance(masses, Mapping):
        raise r.fail("must be a table {link = kg}", "payload_masses", masses)
    kg = [(str(k), r.num(f"payload_masses.{k}", v, nonneg=True)) for k, v in masses.items()]
    if "regolith_mass" in r:
        kg.append(("", r.num("regolith_mass", None, nonneg=True)))
    return RobotSettings(
        urdf=_urdf(r.d.get("urdf"), r.path),
        gravity=g,
        payload_links=None if links is None else tuple(links),
        q_offset=None if q_off is None else r.vec("q_offset", len(q_off)),
        payload_masses=tuple(kg),
        parameterization=kind,
    )


def _load_robot(s: RobotSettings, path: Path | None) -> RobotModel:
    try:
        robot = load_model(s.urdf, s.gravity, payload_links=s.payload_links, q_offset=s.q_offset,
                           with_geometry=False)  # fmt: skip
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
            why = "" if link else (": regolith_mass needs exactly one payload link; use "
                                   "payload_masses = {link = kg}")  # fmt: skip
            names = list(robot.payload_links) or "none"
            raise ScenarioError(f"{robot.name} has payload links {names}{why}", key, kg, path)
        masses[link] = kg
    return robot.with_payload_masses(masses) if masses else robot


# --- sections that depend on the robot -------------------------------------------------------


def _gamma(g: _Table, default: Any, p: int) -> Any:
    """Γ: one number, p diagonal entries or a p×p matrix (rows)."""
    raw = g.d.get("gamma", default)
    if isinstance(raw, tuple):
        return raw
    if not isinstance(raw, list):
        return g.num("gamma", default, positive=True)
    if len(raw) == p and all(isinstance(x, list) for x in raw):
        return tuple(_vector(f"gains.gamma[{i}]", row, p, g.path) for i, row in enumerate(raw))
    gamma = g.vec("gamma", p)
    if any(x <= 0 for x in gamma):
        raise g.fail("diagonal entries must be > 0", "gamma", raw)
    return gamma


def _gains(g: _Table, reg: Regressor, rate: float) -> Gains:
    window = g.num("window", 0.2, positive=True)
    d = StackPolicy()
    skip = g.d.get("skip_reversals", d.skip_reversals)
    policy = StackPolicy(
        name=g.choice("policy", d.name, POLICIES),
        lambda_stop=g.num("lambda_stop", d.lambda_stop, positive=True),
        data_gain=g.num("data_gain", d.data_gain, positive=True),
        skip_reversals=skip if skip is None else g.flag("skip_reversals", skip),
    )
    try:
        base = default_gains(reg, rate, window=window, policy=policy)
        k = g.d.get("k", base.k)
        kw: dict[str, Any] = {f: g.num(f, getattr(base, f), positive=True) for f in _GAIN_NUMBERS}
        kw |= {f: g.choice(f, getattr(base, f), names) for f, names in _GAIN_CHOICES.items()}
        k = (
            g.vec("k", reg.n, k, True)
            if isinstance(k, list | tuple)
            else g.num("k", k, positive=True)
        )
        return dataclasses.replace(base, k=k, gamma=_gamma(g, base.gamma, reg.p), **kw)
    except ValueError as exc:
        if isinstance(exc, RassorError):
            raise
        raise g.fail(str(exc)) from exc


def _trajectory(tr: _Table, robot: RobotModel) -> CosineTrajectory:
    base = paper_trajectory() if robot.paper is not None else None
    joints = []
    for i in range(robot.nv):
        name = f"q{i + 1}"
        if name in tr:
            if not isinstance(tr.d[name], Mapping):
                msg = "must be a table {offset = ..., cos = [[A, ω, φ], ...]}"
                raise tr.fail(msg, name, tr.d[name])
            j = _Table(tr.key(name), tr.d[name], {"offset", "cos"}, tr.path)
            terms = j.d.get("cos", [])
            if not isinstance(terms, list):
                msg = "must be a list of [amplitude, angular_frequency, phase]"
                raise j.fail(msg, "cos", terms)
            cos = tuple(_vector(f"{j.key('cos')}[{m}]", c, 3, j.path) for m, c in enumerate(terms))
            joints.append(JointCosines(j.num("offset", 0.0), cos))  # type: ignore[arg-type]
        elif base is not None:
            joints.append(base.joints[i])
        else:
            msg = (f"{robot.name} has {robot.nv} joints {list(robot.joint_names)}: give q1 … "
                   f"q{robot.nv} (e.g. `rassor-pin excite --urdf FILE --out S.toml` writes an "
                   "exciting one)")  # fmt: skip
            raise tr.fail(msg, name)
    return CosineTrajectory(*joints)


def _check_timing(run: RunSettings, gains: Gains, path: Path | None) -> None:
    """The window a whole number of periods, and the run longer than one window by at least
    one period (the first history-stack point comes one period after t = Δt)."""
    h = 1.0 / run.rate
    try:
        n_win = window_samples(gains.window, h)
    except ValueError:
        msg = (f"the window Δt = {gains.window} s must be a whole number of control periods "
               f"1/rate = {h:g} s; choose a rate such as {1000:g} Hz")  # fmt: skip
        raise ScenarioError(msg, "run.rate", run.rate, path) from None
    if round(run.duration * run.rate) <= n_win:
        msg = (f"must exceed the ICL window Δt = {gains.window} s (no data before t = Δt) by at "
               f"least one control period 1/rate = {h:g} s")  # fmt: skip
        raise ScenarioError(msg, "run.duration", run.duration, path)


def _sensors(s: _Table, n: int) -> SensorModel:
    d = SensorModel()
    noise = ("q_noise_std", "dq_noise_std", "tau_noise_std")
    kw: dict[str, Any] = {f: s.num(f, getattr(d, f), nonneg=True) for f in noise}
    kw |= {f: s.vec(f, n, one=True) for f in ("tau_bias", "tau_drift") if f in s}
    if s.d.get("encoder_counts_per_rev") is not None:
        kw["encoder_counts_per_rev"] = s.int("encoder_counts_per_rev", None, 2)
    return SensorModel(
        rate_sensor=s.flag("rate_sensor", True),
        velocity_filter_hz=s.num("velocity_filter_hz", 50.0, positive=True),
        seed=s.int("seed", 0, 0),
        **kw,
    )


def _actuators(a: _Table, n: int) -> ActuatorModel:
    lim = a.vec("tau_limit", n, one=True) if "tau_limit" in a else None
    if lim is not None and min(lim) <= 0:
        raise a.fail("limits must be > 0", "tau_limit", a.d["tau_limit"])
    scale = a.num("effort_scale", 1.0, positive=True)
    return ActuatorModel(saturate=a.flag("saturate", False), effort_scale=scale, tau_limit=lim)


def _per_link(
    section: str, raw: Any, robot: RobotModel, keys: set[str], path: Path | None
) -> dict[str, _Table]:
    """``[section]`` (the one payload link's) or ``[section.<link>]`` tables by link."""
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise ScenarioError("must be a table", section, raw, path)
    links = robot.payload_links
    if set(raw) <= keys:  # the flat form: the robot's one payload link
        if len(links) != 1:
            msg = f"{robot.name} has payload links {list(links)}: give one [{section}.<link>]"
            raise ScenarioError(msg + " per link", section, None, path)
        return {links[0]: _Table(section, raw, keys, path)}
    for link in raw:
        if link not in links:
            msg = (f"is not a payload link of {robot.name} ({list(links) or 'none'}; name "
                   "more with robot.payload_links), nor a key of "
                   f"[{section}] ({sorted(keys)})")  # fmt: skip
            raise ScenarioError(msg, f"{section}.{link}", None, path)
    return {link: _Table(f"{section}.{link}", t, keys, path) for link, t in raw.items()}


def _payloads(raw: Any, robot: RobotModel, path: Path | None) -> dict[str, PayloadSchedule]:
    out = {}
    for link, p in _per_link("payload", raw, robot, {"schedule"}, path).items():
        if "schedule" not in p:
            raise p.fail("needs schedule = [[t_s, kg], …]", "schedule")
        try:
            out[link] = PayloadSchedule(_pairs(p.key("schedule"), p.d["schedule"], path))
        except NonPhysicalParameterError as exc:
            raise p.fail(str(exc), "schedule", p.d["schedule"]) from exc
    return out


def _excavations(raw: Any, robot: RobotModel, path: Path | None) -> dict[str, Excavation]:
    out, d = {}, Excavation()
    for link, e in _per_link("excavation", raw, robot, _EXCAVATION_KEYS, path).items():
        kw: dict[str, Any] = {
            f: e.vec(f, 2, list(getattr(d, f))) for f in ("arm_torque", "drum_torque")
        }
        try:
            out[link] = Excavation(
                intervals=_pairs(e.key("intervals"), e.d.get("intervals", []), path),
                correlation_time_s=e.num("correlation_time_s", d.correlation_time_s, positive=True),
                seed=e.int("seed", d.seed, 0),
                **kw,
            )
        except NonPhysicalParameterError as exc:
            raise e.fail(str(exc), exc.name, exc.value) from exc
    return out


def _tracker(t: Any, path: Path | None) -> TrackerChoice:
    """``enabled`` and ``flags``, and any scalar tuning field of TrackerSettings but the window
    (the controller's), read as the type of its default (a number > 0 for ``None``)."""
    from ..estimation.online import TrackerSettings

    d = TrackerSettings()
    tuning = {f.name: getattr(d, f.name) for f in dataclasses.fields(d) if f.name != "window"}
    tuning = {k: v for k, v in tuning.items() if v is None or isinstance(v, bool | int | float)}
    tb = _Table("tracker", t, {"enabled", "flags", *tuning}, path)
    settings = tuple((k, tb.typed(k, v)) for k, v in tuning.items() if k in tb)
    enabled = tb.flag("enabled", None) if "enabled" in tb else None
    return TrackerChoice(enabled, tb.flag("flags", True), settings)


def parse_scenario(data: Mapping[str, Any], path: Path | None = None) -> Scenario:
    """A scenario from a parsed TOML mapping (the robot's defaults for missing keys).

    Raises:
        ScenarioError: unknown key, wrong type or length, non-physical value (naming it).
        UrdfError, NonPhysicalParameterError: the robot cannot be used.
    """
    _Table("", data, _SECTIONS, path)
    for name, section in data.items():
        if not isinstance(section, Mapping):
            raise ScenarioError("must be a table [section]", name, section, path)

    def table(name: str, allowed: set[str]) -> _Table:
        return _Table(name, data.get(name, {}), allowed, path)

    settings = _robot_settings(table("robot", _ROBOT_KEYS))
    robot = _load_robot(settings, path)
    param = parameterization(robot, settings.parameterization)
    rn = table("run", {"duration", "rate", "substeps", "sampling"})
    run = RunSettings(
        rn.num("duration", 20.0, positive=True),
        rn.num("rate", 1000.0, positive=True),
        rn.int("substeps", 1, 1),
        rn.choice("sampling", "sampled", SAMPLINGS),
    )
    gains = _gains(table("gains", _GAIN_KEYS), Regressor(robot, param), run.rate)
    _check_timing(run, gains, path)
    init = table("initial", {"q", "dq", "theta_hat"})
    sizes = {"q": robot.nv, "dq": robot.nv, "theta_hat": param.n}
    clean = copy.deepcopy(dict(data))
    if settings.urdf is not None:
        clean.setdefault("robot", {})["urdf"] = settings.urdf
    return Scenario(
        robot=robot,
        param=param,
        settings=settings,
        gains=gains,
        initial=InitialSettings(**{k: init.vec(k, n) for k, n in sizes.items() if k in init}),
        trajectory=_trajectory(table("trajectory", {f"q{i + 1}" for i in range(robot.nv)}), robot),
        run=run,
        sensors=_sensors(table("sensors", _SENSOR_KEYS), robot.nv),
        actuators=_actuators(
            table("actuators", {"saturate", "effort_scale", "tau_limit"}), robot.nv
        ),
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
                raise ScenarioError("is not a table", ".".join(parts[:-1]), node, None)
        node[parts[-1]] = np.asarray(value).tolist() if isinstance(value, np.ndarray) else value
    return out
