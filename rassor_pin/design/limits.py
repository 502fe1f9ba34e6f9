"""What an exciting trajectory must respect, and how close one comes (:func:`check_limits`).

Per joint (rad or m): the URDF's position range shrunk about its centre to ``usage`` × its width
(none for a ``continuous`` joint) and |q_i − offset_i| <= ``excursion_i`` (so an unlimited joint
does not swing for ever); |q̇_i| <= ``usage`` × ``<limit velocity>``, |q̈_i| <= ``max_accel``;
|τ_i| <= ``usage`` × ``<limit effort>`` for τ the URDF's inverse dynamics with friction along q_d
(the rest is the tracking controller's headroom). A URDF limit of 0 or not finite is none. On
top, any :class:`LinearBand`; the paper's robot gets §V's two by default (:func:`paper_bands`):
q1 within 52°–63° (the drum off the ground) and the drum's centre of mass within 5.5° of
vertical, |q1 + q2 + π/2| <= 5.5° (the regolith still). A margin is limit − worst value in the
limit's unit (> 0: within).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control.trajectory import CosineTrajectory
from ..exceptions import NonPhysicalParameterError
from ..model.robot import RobotModel
from .response import PayloadResponse

__all__ = ["DesignLimits", "LimitReport", "LinearBand", "check_limits", "design_limits"]

DEFAULT_USAGE = 0.9
"""Fraction of each URDF position range, velocity and effort limit the design may use."""
DEFAULT_MAX_ACCEL = 5.0
"""Largest |q̈_i| [rad/s² or m/s²] by default."""
EXCURSION = {"rad": 1.0, "m": 0.25}
"""Largest |q_i − offset_i| by joint unit [rad, m] by default."""
PAPER_Q1_RANGE_DEG = (52.0, 63.0)
"""§V: the arm angle range that keeps the drum off the ground [deg]."""
PAPER_DRUM_TILT_DEG = 5.5
"""§V: the largest angle of the drum's centre of mass from vertical [deg]."""
MARGIN_TOL = 1e-9
"""A margin above −this (in its unit) counts as within (rounding of the samples)."""


@dataclass(frozen=True)
class LinearBand:
    """lower <= Σ_i c_i q_i <= upper [rad or m]; ``name`` says what it is (reports, errors)."""

    coefficients: tuple[float, ...]
    lower: float
    upper: float
    name: str = "band"

    def __post_init__(self) -> None:
        c = tuple(float(v) for v in self.coefficients)
        object.__setattr__(self, "coefficients", c)
        if not c or not all(math.isfinite(v) for v in c) or not any(c):
            msg = f"band {self.name!r}: coefficients {list(c)} must be finite and not all 0"
            raise NonPhysicalParameterError(msg, "band", list(c))
        lo, hi = float(self.lower), float(self.upper)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            msg = f"band {self.name!r}: [{lo:g}, {hi:g}] must be finite with lower < upper (give "
            raise NonPhysicalParameterError(msg + "the lowest value first)", "band", (lo, hi))

    @property
    def center(self) -> float:
        return 0.5 * (self.lower + self.upper)

    @property
    def half_width(self) -> float:
        return 0.5 * (self.upper - self.lower)

    def values(self, q: np.ndarray) -> np.ndarray:
        """c · q for q of shape (..., N)."""
        return np.asarray(q, dtype=float) @ np.asarray(self.coefficients)


def paper_bands(
    q1_range_deg: Sequence[float] = PAPER_Q1_RANGE_DEG, drum_tilt_deg: float = PAPER_DRUM_TILT_DEG
) -> tuple[LinearBand, LinearBand]:
    """§V's bands of the paper's robot: q1 within ``q1_range_deg``, |q1 + q2 + π/2| <= the tilt.

    Raises:
        NonPhysicalParameterError: an empty or inverted range, a tilt outside (0°, 90°).
    """
    lo, hi = (float(v) for v in q1_range_deg)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        msg = f"q1 range [{lo:g}°, {hi:g}°] must be finite with the lowest angle first (e.g. 52 63)"
        raise NonPhysicalParameterError(msg, "q1_range", (lo, hi))
    tilt = float(drum_tilt_deg)
    if not (math.isfinite(tilt) and 0.0 < tilt < 90.0):
        msg = f"drum tilt {tilt:g}° must be > 0 and < 90°: the largest angle of the drum's centre "
        msg += "of mass from vertical (a drum held exactly vertical cannot identify the mass)"
        raise NonPhysicalParameterError(msg, "drum_tilt", tilt)
    t = math.radians(tilt)
    return (
        LinearBand((1.0, 0.0), math.radians(lo), math.radians(hi), "q1 range"),
        LinearBand((1.0, 1.0), -0.5 * math.pi - t, -0.5 * math.pi + t, "drum tilt"),
    )


def _per_joint(value: float | Sequence[float], n: int, name: str) -> np.ndarray:
    v = np.array(np.broadcast_to(value, (n,)) if np.ndim(value) == 0 else value, dtype=float)
    if v.shape != (n,):
        msg = f"{name} needs one value or one per joint ({n}), got {list(v)}"
        raise NonPhysicalParameterError(msg, name, list(v))
    if not np.all((v > 0) & np.isfinite(v)):
        raise NonPhysicalParameterError(f"{name} = {list(v)} must be > 0 and finite", name, list(v))
    return v


@dataclass(frozen=True, eq=False)
class DesignLimits:
    """The limits in force for one robot (module doc), each (N,), inf for none: the position
    box ``lower``, ``upper`` [rad or m]; the largest |q̇_i|, |q̈_i|, |τ_i|, |q_i − offset_i|
    (``speed``, ``accel``, ``effort``, ``excursion``); the extra ``bands``; the ``usage``."""

    lower: np.ndarray
    upper: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    effort: np.ndarray
    excursion: np.ndarray
    bands: tuple[LinearBand, ...] = ()
    usage: float = DEFAULT_USAGE

    @property
    def n(self) -> int:
        return int(self.lower.size)

    def position_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, h) with G q <= h for the finite box sides and both sides of every band."""
        sides = [
            (s * e, s * v)
            for e, lo, hi in zip(np.eye(self.n), self.lower, self.upper, strict=True)
            for s, v in ((1.0, hi), (-1.0, lo))
            if math.isfinite(v)
        ]
        for b in self.bands:
            c = np.asarray(b.coefficients)
            sides += [(c, b.upper), (-c, -b.lower)]
        return np.array([g for g, _ in sides]).reshape(-1, self.n), np.array([h for _, h in sides])

    def to_dict(self) -> dict[str, object]:
        """SI units; ``None`` for no limit."""
        arrays = {"position_lower": self.lower, "position_upper": self.upper, "speed": self.speed}
        arrays |= {"accel": self.accel, "effort": self.effort, "excursion": self.excursion}
        out: dict[str, object] = {
            k: [float(x) if math.isfinite(x) else None for x in v] for k, v in arrays.items()
        }
        keys = ("name", "coefficients", "lower", "upper")
        out["bands"] = [
            {k: getattr(b, k) for k in keys} | {"coefficients": list(b.coefficients)}
            for b in self.bands
        ]
        return out | {"usage": self.usage}


def design_limits(
    robot: RobotModel,
    *,
    bands: Sequence[LinearBand] | None = None,
    max_accel: float | Sequence[float] = DEFAULT_MAX_ACCEL,
    usage: float = DEFAULT_USAGE,
    excursion: float | Sequence[float] | None = None,
) -> DesignLimits:
    """The limits of ``robot`` (module doc); ``bands=None``: §V's for the paper's robot, none
    for any other.

    Raises:
        NonPhysicalParameterError: a usage outside (0, 1], a limit <= 0, a band's wrong length.
    """
    n = robot.nv
    if not (0.0 < usage <= 1.0):
        raise NonPhysicalParameterError(f"usage = {usage!r} must be in (0, 1]", "usage", usage)
    chosen = tuple(paper_bands() if bands is None and robot.paper is not None else bands or ())
    for b in chosen:
        if len(b.coefficients) != n:
            msg = f"band {b.name!r} has {len(b.coefficients)} coefficients; {robot.name} has "
            msg += f"{n} joints {list(robot.joint_names)}: give one per joint"
            raise NonPhysicalParameterError(msg, "band", list(b.coefficients))
    lo, hi = robot.position_limits
    mid, half = 0.5 * (lo + hi), 0.5 * usage * (hi - lo)
    finite = np.isfinite(lo) & np.isfinite(hi)
    exc = excursion if excursion is not None else [EXCURSION[u] for u in robot.joint_units]

    def urdf(values: np.ndarray) -> np.ndarray:
        v = np.asarray(values, dtype=float).copy()
        v[~np.isfinite(v) | (v <= 0)] = np.inf
        return usage * v

    return DesignLimits(
        lower=np.where(finite, mid - half, lo),
        upper=np.where(finite, mid + half, hi),
        speed=urdf(robot.velocity_limit),
        accel=_per_joint(max_accel, n, "max_accel"),
        effort=urdf(robot.effort_limit),
        excursion=_per_joint(exc, n, "excursion"),
        bands=chosen,
        usage=float(usage),
    )


@dataclass(frozen=True)
class LimitReport:
    """Margins of a trajectory to each limit, sampled ``samples`` times over ``duration`` [s].

    ``margins``, ``worst`` and ``limit`` map a name (``"speed arm_joint"``, ``"band drum
    tilt"``, …) to limit − worst value, the worst value and the limit.
    """

    margins: dict[str, float]
    worst: dict[str, float]
    limit: dict[str, float]
    duration: float
    samples: int

    @property
    def ok(self) -> bool:
        return all(m >= -MARGIN_TOL for m in self.margins.values())

    def violations(self) -> dict[str, float]:
        return {k: m for k, m in self.margins.items() if m < -MARGIN_TOL}

    def fraction_used(self) -> dict[str, float]:
        """Name → worst / limit of the magnitude limits (speed, accel, effort, excursion)."""
        return {
            k: self.worst[k] / self.limit[k]
            for k in self.margins
            if k.split()[0] in ("speed", "accel", "effort", "excursion")
            and math.isfinite(self.limit[k])
        }


def check_limits(
    trajectory: CosineTrajectory,
    response: PayloadResponse,
    limits: DesignLimits,
    *,
    duration: float,
    samples: int = 4096,
) -> LimitReport:
    """Sample ``trajectory`` ``samples`` times over [0, duration] and measure every margin
    (the torque: :meth:`~rassor_pin.design.response.PayloadResponse.torque`)."""
    t = np.linspace(0.0, duration, samples)
    q, dq, ddq = trajectory.evaluate(t)
    tau = response.torque(q, dq, ddq)
    rows: dict[str, tuple[float, float, float]] = {}  # name → (worst, limit, margin)
    for i, joint in enumerate(response.robot.joint_names):
        lo, hi = float(limits.lower[i]), float(limits.upper[i])
        qmin, qmax = float(q[:, i].min()), float(q[:, i].max())
        worst = qmax if hi - qmax < qmin - lo else qmin
        rows[f"position {joint}"] = (worst, hi, min(hi - qmax, qmin - lo))
        for key, x, lim in (
            ("excursion", q[:, i] - trajectory.joints[i].offset, limits.excursion[i]),
            ("speed", dq[:, i], limits.speed[i]),
            ("accel", ddq[:, i], limits.accel[i]),
            ("effort", tau[:, i], limits.effort[i]),
        ):
            peak = float(np.abs(x).max())
            rows[f"{key} {joint}"] = (peak, lim, lim - peak if math.isfinite(lim) else math.inf)
    for b in limits.bands:
        v = b.values(q)
        up, down = b.upper - float(v.max()), float(v.min()) - b.lower
        rows[f"band {b.name}"] = (v.max(), b.upper, up) if up < down else (v.min(), b.lower, down)
    worst_, limit, margins = ({k: float(r[j]) for k, r in rows.items()} for j in range(3))
    return LimitReport(margins, worst_, limit, float(duration), int(samples))
