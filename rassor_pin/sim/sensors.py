"""What the controller measures (sensors) and what the motors apply (actuators), any N joints.

Sensors: white noise on q, q̇ and the measured torque, a constant torque-sensor bias and a
linear drift per joint, encoder quantization, and no rate sensor (the library's own velocity
estimate: the backward difference of the readings through a first-order low-pass filter).
Actuators: saturation at the URDF's effort limits (scaled) or explicit limits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import NonPhysicalParameterError
from ..model.robot import RobotModel

__all__ = ["ActuatorModel", "SensorModel", "Sensors"]


def _per_joint(name: str, values: Sequence[float], n: int) -> np.ndarray:
    """() → zeros; one number → every joint; else exactly n numbers."""
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.size == 0:
        return np.zeros(n)
    if v.size == 1:
        return np.full(n, float(v[0]))
    if v.size != n:
        raise NonPhysicalParameterError(
            f"{name} has {v.size} entries; the robot has {n} joints (give one per joint, or "
            "one for all)",
            name,
            list(values),
        )
    return v


@dataclass(frozen=True)
class SensorModel:
    """What the controller measures (defaults: perfect sensors).

    Attributes:
        q_noise_std, dq_noise_std, tau_noise_std: White noise on q [rad or m], on q̇ (when
            sensed) and on the measured torque [N·m or N].
        tau_bias, tau_drift: Torque-sensor bias [N·m] and linear drift [N·m/s] per joint (or
            one for all; () none).
        encoder_counts_per_rev: Quantize q to this many counts per revolution (not the
            prismatic joints).
        rate_sensor: Whether q̇ is sensed. Without a rate sensor — and always with an encoder —
            the controller gets the backward difference of the readings through a first-order
            low-pass filter at ``velocity_filter_hz`` [Hz], starting at rest (the mass
            estimate does not use it: see :mod:`rassor_pin.estimation.smoothing`).
        seed: Seed of the noise generator.
    """

    q_noise_std: float = 0.0
    dq_noise_std: float = 0.0
    tau_noise_std: float = 0.0
    tau_bias: tuple[float, ...] = ()
    tau_drift: tuple[float, ...] = ()
    encoder_counts_per_rev: int | None = None
    rate_sensor: bool = True
    velocity_filter_hz: float = 50.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("q_noise_std", "dq_noise_std", "tau_noise_std", "velocity_filter_hz"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (
                isinstance(v, int | float) and math.isfinite(v) and v >= 0
            ):
                raise NonPhysicalParameterError(f"{name} = {v!r} must be a number >= 0", name, v)
        c = self.encoder_counts_per_rev
        if c is not None and (isinstance(c, bool) or not isinstance(c, int) or c < 2):
            raise NonPhysicalParameterError(
                f"encoder_counts_per_rev = {c!r} must be a whole number >= 2", "encoder", c
            )

    @property
    def perfect(self) -> bool:
        """No noise, bias, drift or quantization, and a rate sensor."""
        noise = (
            self.q_noise_std,
            self.dq_noise_std,
            self.tau_noise_std,
            *self.tau_bias,
            *self.tau_drift,
        )
        return not any(noise) and self.encoder_counts_per_rev is None and self.rate_sensor

    @property
    def senses_rates(self) -> bool:
        """Whether the controller's q̇ comes from a rate sensor (not from encoder readings)."""
        return self.rate_sensor and self.encoder_counts_per_rev is None


@dataclass(frozen=True)
class ActuatorModel:
    """Torque limits (defaults: ideal actuators): with ``saturate`` τ is clipped at the URDF's
    ``<limit effort>`` times ``effort_scale``, or at ``tau_limit`` [N·m or N] per joint (or
    one for all) when given."""

    saturate: bool = False
    effort_scale: float = 1.0
    tau_limit: tuple[float, ...] | None = None

    def limits(self, robot: RobotModel) -> np.ndarray | None:
        """The limits in force, or ``None``.

        Raises:
            NonPhysicalParameterError: a limit that is not > 0 (URDF effort 0 with saturate).
        """
        if self.tau_limit is not None:
            lim = _per_joint("tau_limit", self.tau_limit, robot.nv)
        elif self.saturate:
            lim = robot.effort_limit * self.effort_scale
        else:
            return None
        if np.any(~(lim > 0)):
            raise NonPhysicalParameterError(
                f"torque limits {lim.tolist()} must be > 0 for every joint "
                f"{list(robot.joint_names)} (the URDF's <limit effort> or tau_limit)",
                "tau_limit",
                lim.tolist(),
            )
        return lim


class Sensors:
    """A :class:`SensorModel` at work over a run (its noise generator and filter state)."""

    def __init__(self, model: SensorModel, robot: RobotModel, dt: float) -> None:
        n = robot.nv
        self.m, self.dt, self.n, self.perfect = model, dt, n, model.perfect
        self.rng = np.random.default_rng(model.seed)
        self.bias = _per_joint("tau_bias", model.tau_bias, n)
        self.drift = _per_joint("tau_drift", model.tau_drift, n)
        counts = model.encoder_counts_per_rev
        self.count_rad = None if counts is None else 2 * math.pi / counts
        self.quantized = np.array([t != "prismatic" for t in robot.joint_types])
        self.beta = math.exp(-2 * math.pi * model.velocity_filter_hz * dt)
        self._prev_q: np.ndarray | None = None
        self._dq_f = np.zeros(n)

    def read(self, t: float, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured (q, q̇) of the true state at t."""
        m, n = self.m, self.n
        if self.perfect:
            return q, dq
        qm = q + self.rng.normal(0.0, m.q_noise_std, n) if m.q_noise_std > 0 else q.copy()
        if self.count_rad is not None or not m.rate_sensor:
            if self.count_rad is not None:
                c = self.count_rad
                qm = np.where(self.quantized, np.round(qm / c) * c, qm)
            if self._prev_q is None:
                self._dq_f = np.zeros(n)  # no derivative yet: assume at rest
            else:
                raw = (qm - self._prev_q) / self.dt
                self._dq_f = self.beta * self._dq_f + (1 - self.beta) * raw
            self._prev_q = qm
            return qm, self._dq_f.copy()
        dqm = dq + self.rng.normal(0.0, m.dq_noise_std, n) if m.dq_noise_std > 0 else dq.copy()
        return qm, dqm

    def torque(self, t: float, tau: np.ndarray) -> np.ndarray:
        """The measured torque of the applied τ at t."""
        if self.perfect:
            return tau
        out = tau + self.bias + self.drift * t
        if self.m.tau_noise_std > 0:
            out = out + self.rng.normal(0.0, self.m.tau_noise_std, self.n)
        return out
