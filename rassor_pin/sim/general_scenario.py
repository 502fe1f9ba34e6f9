"""A scenario of the general route (any URDF, named payload links), read from TOML.

Sections and keys (SI units; only ``[robot] urdf``, ``payload_links`` and ``[trajectory]`` are
required):

.. code-block:: toml

    [robot]
    urdf = "excavator_3dof.urdf"       # relative to the scenario file
    gravity = 9.80665                  # magnitude along −z [m/s²] (default 1.65, lunar)
    payload_links = ["payload"]        # links whose inertial parameters are estimated
    payload_masses = { payload = 60.0 }  # true masses in the plant [kg] (default: the URDF's)

    [trajectory]                       # one key per joint, q1 … qN in Pinocchio's joint order:
    q1 = { offset = 0.1, cos = [[0.2, 0.9, 0.0], [0.1, 2.1, 0.0]] }
    # q_i(t) = offset + Σ A cos(ω t + φ), each term [A rad (m), ω rad/s, φ rad]

    [gains]      # every key optional, missing ones from default_gains (scaled to the robot):
                 # k (one number or N), alpha [1/s], gamma (scalar or p numbers), k_icl,
                 # window [s], policy ("cumulative" | "paper"), lambda_stop, data_gain [1/s],
                 # skip_reversals (bool)
    [initial]    # q (N numbers; default q_d(0)), dq (N numbers; default 0)
    [run]        # duration [s] (10), rate [Hz] (1000), substeps (1), saturate (false)
    [sensors]    # q_noise_std [rad], dq_noise_std [rad/s], tau_noise_std [N·m], seed

A scenario is *general* when its ``[robot]`` has ``payload_links``
(:func:`is_general_scenario`): the paper route's scenarios never do.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..control.gains_scaling import GeneralGains, default_gains
from ..control.general_trajectory import MultiCosineTrajectory
from ..control.icl import POLICIES, StackPolicy
from ..control.trajectory import JointCosines
from ..dynamics.base_params import BaseParameters, UrdfRobot, base_parameters, load_urdf
from ..exceptions import RassorError, ScenarioError
from .general import GeneralResult, GeneralSensors, simulate_general

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "GeneralScenario",
    "is_general_scenario",
    "load_general_scenario",
    "parse_general_scenario",
]

_SECTIONS = {"robot", "trajectory", "gains", "initial", "run", "sensors"}
_GAIN_KEYS = {"k", "alpha", "gamma", "k_icl", "window", "policy", "lambda_stop", "data_gain",
              "skip_reversals"}  # fmt: skip


@dataclass(frozen=True)
class GeneralScenario:
    """Everything :func:`~rassor_pin.sim.general.simulate_general` needs.

    Attributes:
        urdf: The URDF's path (resolved).
        gravity: Gravity magnitude [m/s²].
        payload_links: Links estimated.
        payload_masses: True masses in the plant [kg] (others: the URDF's).
        trajectory: q_d(t) of the N joints.
        gains: Overrides of the default gains (``[gains]`` keys given).
        q0, dq0: Initial state (``None``: q_d(0), at rest).
        duration, rate, substeps, saturate: ``[run]``.
        sensors: ``[sensors]``.
        source: The scenario file.
    """

    urdf: Path
    gravity: float
    payload_links: tuple[str, ...]
    trajectory: MultiCosineTrajectory
    payload_masses: dict[str, float] = field(default_factory=dict)
    gains: dict[str, Any] = field(default_factory=dict)
    q0: tuple[float, ...] | None = None
    dq0: tuple[float, ...] | None = None
    duration: float = 10.0
    rate: float = 1000.0
    substeps: int = 1
    saturate: bool = False
    sensors: GeneralSensors = field(default_factory=GeneralSensors)
    source: Path | None = None

    def load_robot(self) -> UrdfRobot:
        """The URDF under the scenario's gravity."""
        return load_urdf(self.urdf, self.gravity)

    def resolve_gains(self, base: BaseParameters) -> GeneralGains:
        """The default gains of the robot with the scenario's ``[gains]`` keys applied."""
        g = self.gains
        d = default_gains(base, self.rate, window=float(g.get("window", 0.2)))
        policy = StackPolicy(
            name=g.get("policy", d.policy.name),
            lambda_stop=float(g.get("lambda_stop", d.policy.lambda_stop)),
            data_gain=float(g.get("data_gain", d.policy.data_gain)),
            skip_reversals=g.get("skip_reversals", d.policy.skip_reversals),
        )
        if "data_gain" in g and "k_icl" not in g:  # keep the ICL rate of the defaults
            d = dataclasses.replace(d, k_icl=d.k_icl * d.policy.data_gain / policy.data_gain)
        changes: dict[str, Any] = {
            k: (tuple(v) if isinstance(v, list) else v)
            for k, v in g.items()
            if k in ("k", "alpha", "gamma", "k_icl")
        }
        try:
            return dataclasses.replace(d, policy=policy, **changes)
        except ValueError as exc:
            raise ScenarioError(str(exc), "gains", dict(g), self.source) from exc

    def run(self) -> GeneralResult:
        """Simulate the scenario."""
        robot = self.load_robot()
        base = base_parameters(robot)
        if self.trajectory.n != robot.nv:
            raise ScenarioError(
                f"[trajectory] has {self.trajectory.n} joints, the URDF {robot.nv} "
                f"({list(robot.joint_names)}): give q1 … q{robot.nv}",
                "trajectory",
                None,
                self.source,
            )
        return simulate_general(
            robot,
            self.trajectory,
            self.payload_links,
            payload_masses=self.payload_masses,
            gains=self.resolve_gains(base),
            duration=self.duration,
            rate=self.rate,
            q0=None if self.q0 is None else _arr(self.q0),
            dq0=None if self.dq0 is None else _arr(self.dq0),
            sensors=self.sensors,
            saturate=self.saturate,
            substeps=self.substeps,
            base=base,
        )

    def to_dict(self) -> dict[str, Any]:
        """The TOML form (the URDF's path relative to the scenario file when it has one)."""
        urdf = str(self.urdf)
        if self.source is not None:
            try:
                urdf = str(self.urdf.resolve().relative_to(self.source.resolve().parent))
            except ValueError:
                urdf = str(self.urdf.resolve())
        robot: dict[str, Any] = {
            "urdf": urdf,
            "gravity": self.gravity,
            "payload_links": list(self.payload_links),
        }
        if self.payload_masses:
            robot["payload_masses"] = dict(self.payload_masses)
        out: dict[str, Any] = {"robot": robot, "trajectory": self.trajectory.to_dict()}
        if self.gains:
            out["gains"] = {
                k: (list(v) if isinstance(v, tuple) else v) for k, v in self.gains.items()
            }
        initial = {k: list(v) for k, v in (("q", self.q0), ("dq", self.dq0)) if v is not None}
        if initial:
            out["initial"] = initial
        out["run"] = {"duration": self.duration, "rate": self.rate, "substeps": self.substeps,
                      "saturate": self.saturate}  # fmt: skip
        if not self.sensors.perfect:
            out["sensors"] = dataclasses.asdict(self.sensors)
        return out

    def to_toml(self) -> str:
        """TOML text (round-trips through :func:`parse_general_scenario`)."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())


def _arr(x: tuple[float, ...]) -> Any:
    import numpy as np

    return np.asarray(x, dtype=float)


def is_general_scenario(data: Mapping[str, Any]) -> bool:
    """Whether a parsed TOML mapping is a general-route scenario (``[robot] payload_links``)."""
    robot = data.get("robot")
    return isinstance(robot, Mapping) and "payload_links" in robot


def load_general_scenario(path: str | Path) -> GeneralScenario:
    """Read a scenario file.

    Raises:
        ScenarioError: unreadable or invalid TOML, unknown keys, bad values.
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"cannot read the scenario ({exc})", "", None, p) from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML ({exc})", "", None, p) from exc
    return parse_general_scenario(data, p)


# --- parsing --------------------------------------------------------------------------------


def _num(
    key: str, v: Any, path: Path | None, *, positive: bool = False, nonneg: bool = False
) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ScenarioError(f"must be a finite number, got {v!r}", key, v, path)
    if (positive and v <= 0) or (nonneg and v < 0):
        raise ScenarioError(f"must be {'> 0' if positive else '>= 0'}, got {v!r}", key, v, path)
    return float(v)


def _numbers(key: str, v: Any, path: Path | None, n: int | None = None) -> tuple[float, ...]:
    if not isinstance(v, list) or (n is not None and len(v) != n):
        want = f"a list of {n} numbers" if n is not None else "a list of numbers"
        raise ScenarioError(f"must be {want}, got {v!r}", key, v, path)
    return tuple(_num(f"{key}[{i}]", x, path) for i, x in enumerate(v))


def _table(
    data: Mapping[str, Any], name: str, allowed: set[str], path: Path | None
) -> Mapping[str, Any]:
    sec = data.get(name, {})
    if not isinstance(sec, Mapping):
        raise ScenarioError("must be a table", name, sec, path)
    for key in sec:
        if key not in allowed:
            raise ScenarioError(
                f"unknown key; allowed: {sorted(allowed)}", f"{name}.{key}", sec[key], path
            )
    return sec


def _joint(key: str, value: Any, path: Path | None) -> JointCosines:
    if not isinstance(value, Mapping) or set(value) - {"offset", "cos"}:
        raise ScenarioError(
            "must be a table {offset = ..., cos = [[A, ω, φ], ...]}", key, value, path
        )
    terms = value.get("cos", [])
    if not isinstance(terms, list):
        raise ScenarioError("must be a list of [A, ω, φ]", f"{key}.cos", terms, path)
    parsed = tuple(_numbers(f"{key}.cos[{i}]", t, path, 3) for i, t in enumerate(terms))
    return JointCosines(_num(f"{key}.offset", value.get("offset", 0.0), path), parsed)  # type: ignore[arg-type]


def _trajectory(data: Mapping[str, Any], path: Path | None) -> MultiCosineTrajectory:
    sec = data.get("trajectory")
    if not isinstance(sec, Mapping) or not sec:
        raise ScenarioError("is required: q1 = {offset, cos}, … qN", "trajectory", sec, path)
    n = len(sec)
    names = {f"q{i + 1}" for i in range(n)}
    if set(sec) != names:
        raise ScenarioError(
            f"keys must be q1 … q{n} (Pinocchio's joint order), got {sorted(sec)}",
            "trajectory",
            None,
            path,
        )
    return MultiCosineTrajectory(
        [_joint(f"trajectory.q{i + 1}", sec[f"q{i + 1}"], path) for i in range(n)]
    )


def _robot(
    data: Mapping[str, Any], path: Path | None
) -> tuple[Path, float, tuple[str, ...], dict[str, float]]:
    sec = _table(data, "robot", {"urdf", "gravity", "payload_links", "payload_masses"}, path)
    urdf = sec.get("urdf")
    if not isinstance(urdf, str):
        raise ScenarioError(
            "is required: the URDF's path (relative to this file)", "robot.urdf", urdf, path
        )
    p = Path(urdf)
    if not p.is_absolute() and path is not None:
        p = path.parent / p
    links = sec.get("payload_links")
    if not isinstance(links, list) or not links or not all(isinstance(x, str) for x in links):
        raise ScenarioError(
            "must be a non-empty list of link names", "robot.payload_links", links, path
        )
    masses = sec.get("payload_masses", {})
    if not isinstance(masses, Mapping):
        raise ScenarioError("must be a table {link = kg}", "robot.payload_masses", masses, path)
    m = {str(k): _num(f"robot.payload_masses.{k}", v, path, nonneg=True) for k, v in masses.items()}
    return p, _num("robot.gravity", sec.get("gravity", 1.65), path, positive=True), tuple(links), m


def _gains(data: Mapping[str, Any], path: Path | None) -> dict[str, Any]:
    sec = _table(data, "gains", _GAIN_KEYS, path)
    out: dict[str, Any] = {}
    for key, v in sec.items():
        k = f"gains.{key}"
        if key == "policy":
            if v not in POLICIES:
                raise ScenarioError(f"must be one of {POLICIES}", k, v, path)
            out[key] = v
        elif key == "skip_reversals":
            if not isinstance(v, bool):
                raise ScenarioError("must be true or false", k, v, path)
            out[key] = v
        elif key in ("k", "gamma") and isinstance(v, list):
            out[key] = [_num(f"{k}[{i}]", x, path, positive=True) for i, x in enumerate(v)]
        else:
            out[key] = _num(k, v, path, positive=True)
    return out


def parse_general_scenario(data: Mapping[str, Any], path: Path | None = None) -> GeneralScenario:
    """A scenario from a parsed TOML mapping (module doc for the keys).

    Raises:
        ScenarioError: a missing required key, an unknown key, a bad value.
    """
    for key in data:
        if key not in _SECTIONS:
            raise ScenarioError(
                f"unknown section; allowed: {sorted(_SECTIONS)}", key, data[key], path
            )
    urdf, gravity, links, masses = _robot(data, path)
    traj = _trajectory(data, path)
    n = traj.n
    ini = _table(data, "initial", {"q", "dq"}, path)
    run = _table(data, "run", {"duration", "rate", "substeps", "saturate"}, path)
    sen = _table(data, "sensors", {"q_noise_std", "dq_noise_std", "tau_noise_std", "seed"}, path)
    substeps = run.get("substeps", 1)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ScenarioError("must be an integer >= 1", "run.substeps", substeps, path)
    saturate = run.get("saturate", False)
    if not isinstance(saturate, bool):
        raise ScenarioError("must be true or false", "run.saturate", saturate, path)
    seed = sen.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ScenarioError("must be an integer", "sensors.seed", seed, path)
    noise = {k: _num(f"sensors.{k}", sen[k], path, nonneg=True) for k in sen if k != "seed"}
    try:
        return GeneralScenario(
            urdf=urdf,
            gravity=gravity,
            payload_links=links,
            trajectory=traj,
            payload_masses=masses,
            gains=_gains(data, path),
            q0=_numbers("initial.q", ini["q"], path, n) if "q" in ini else None,
            dq0=_numbers("initial.dq", ini["dq"], path, n) if "dq" in ini else None,
            duration=_num("run.duration", run.get("duration", 10.0), path, positive=True),
            rate=_num("run.rate", run.get("rate", 1000.0), path, positive=True),
            substeps=substeps,
            saturate=saturate,
            sensors=GeneralSensors(seed=seed, **noise),
            source=path,
        )
    except RassorError:
        raise
    except ValueError as exc:
        raise ScenarioError(str(exc), "trajectory", None, path) from exc
