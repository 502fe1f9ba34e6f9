"""Dig, haul, dump in the plant: a regolith mass that changes, and excavation torques.

* :class:`PayloadSchedule`: the regolith mass m_reg(t), piecewise linear between the given
  points (held before the first and after the last).
* :class:`Excavation`: intervals during which the drum digs or dumps. There the rigid model
  does not hold: unmodelled excavation torques act on the joints, a first-order Gauss–Markov
  (Ornstein–Uhlenbeck) process per joint with the given mean and standard deviation and
  correlation time τ_c (default :data:`CORRELATION_TIME_S`), x_{k+1} = μ + a (x_k − μ) +
  σ √(1 − a²) w_k with a = exp(−h/τ_c), drawn afresh from its stationary law N(μ, σ²) at the
  start of each interval. They are
  applied to the plant, never measured: the measured torque is the motors'.

Variable-mass assumption: material enters or leaves the drum with the drum's own velocity, so
there is no thrust (ṁ v) term and the equations of motion are the rigid ones with the
instantaneous mass, M(q, m(t)) q̈ + V_m(q, q̇, m(t)) q̇ + G(q, m(t)) + F = τ. The plant updates
the drum body's inertia once per control period (the schedule's rates of change are slow
against a period).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import NonPhysicalParameterError

__all__ = ["CORRELATION_TIME_S", "Excavation", "PayloadSchedule"]

CORRELATION_TIME_S = 0.05
"""Default correlation time of the excavation torques [s] (cutting forces vary with the
drum's scoops, tens of milliseconds)."""


@dataclass(frozen=True)
class PayloadSchedule:
    """m_reg(t) [kg], piecewise linear through ``points`` = ((t_s, kg), …), t increasing."""

    points: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        pts = self.points
        if not pts:
            raise NonPhysicalParameterError(
                "payload schedule is empty: give at least one [t_s, kg] pair", "schedule", pts
            )
        for i, (t, m) in enumerate(pts):
            if not (math.isfinite(t) and t >= 0 and math.isfinite(m) and m >= 0):
                raise NonPhysicalParameterError(
                    f"payload schedule point {i} = [{t!r}, {m!r}]: time [s] and mass [kg] "
                    "must be finite and >= 0",
                    "schedule",
                    (t, m),
                )
            if i and t <= pts[i - 1][0]:
                raise NonPhysicalParameterError(
                    f"payload schedule times must increase: point {i} at t = {t!r} s follows "
                    f"t = {pts[i - 1][0]!r} s",
                    "schedule",
                    t,
                )

    @property
    def times(self) -> np.ndarray:
        return np.array([p[0] for p in self.points], dtype=float)

    def mass(self, t: float | np.ndarray) -> np.ndarray:
        """m_reg at t [kg]."""
        return np.asarray(np.interp(t, self.times, [p[1] for p in self.points]))


def _check_pair(name: str, pair: Sequence[float]) -> tuple[float, float]:
    if len(pair) != 2 or not all(math.isfinite(float(x)) for x in pair) or float(pair[1]) < 0:
        raise NonPhysicalParameterError(
            f"excavation {name} = {list(pair)!r} must be [mean, std] in N·m, finite, std >= 0",
            name,
            pair,
        )
    return float(pair[0]), float(pair[1])


@dataclass(frozen=True)
class Excavation:
    """Digging or dumping intervals and their unmodelled torques.

    Attributes:
        intervals: ((t0, t1), …) [s], disjoint and increasing.
        arm_torque: (mean, std) of the torque on joint 1 [N·m].
        drum_torque: (mean, std) of the torque on joint 2 [N·m].
        correlation_time_s: τ_c of the Gauss–Markov process [s].
        seed: Seed of its noise.
    """

    intervals: tuple[tuple[float, float], ...] = ()
    arm_torque: tuple[float, float] = (0.0, 0.0)
    drum_torque: tuple[float, float] = (0.0, 0.0)
    correlation_time_s: float = CORRELATION_TIME_S
    seed: int = 0

    def __post_init__(self) -> None:
        prev = -math.inf
        for i, (a, b) in enumerate(self.intervals):
            if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b and a >= prev):
                raise NonPhysicalParameterError(
                    f"excavation interval {i} = [{a!r}, {b!r}] s must have 0 <= t0 < t1 and "
                    "follow the previous one",
                    "intervals",
                    (a, b),
                )
            prev = b
        for name in ("arm_torque", "drum_torque"):
            _check_pair(name, getattr(self, name))
        if not (self.correlation_time_s > 0 and math.isfinite(self.correlation_time_s)):
            raise NonPhysicalParameterError(
                f"correlation_time_s = {self.correlation_time_s!r} s must be > 0",
                "correlation_time_s",
                self.correlation_time_s,
            )

    def active(self, t: float | np.ndarray) -> np.ndarray:
        """Whether t [s] lies in an interval (t0 <= t < t1)."""
        t = np.asarray(t, dtype=float)
        out = np.zeros(t.shape, dtype=bool)
        for a, b in self.intervals:
            out |= (t >= a) & (t < b)
        return out

    def torques(self, t: np.ndarray) -> np.ndarray:
        """The excavation torque on each joint at the samples t (uniform) [N·m], (n, 2);
        zero outside the intervals."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 2))
        if t.size < 2 or not self.intervals:
            return out
        h = float(t[1] - t[0])
        a = math.exp(-h / self.correlation_time_s)
        rng = np.random.default_rng(self.seed)
        on = self.active(t)
        mu, sd = np.array([self.arm_torque, self.drum_torque], dtype=float).T
        x, scale = mu.copy(), sd * math.sqrt(1.0 - a * a)
        for k in np.flatnonzero(on):
            if k == 0 or not on[k - 1]:
                x = mu + sd * rng.standard_normal(2)
            else:
                x = mu + a * (x - mu) + scale * rng.standard_normal(2)
            out[k] = x
        return out
