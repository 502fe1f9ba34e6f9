"""Baselines that the ICL mass estimate is compared with, on the same robot and sensors.

* :func:`static_weighing` — the conventional method the paper argues against (§I): hold a
  pose, average the motor torques over a second with the empty drum (calibration) and again,
  later, with the regolith; the difference of the gravity torques gives the mass. At rest
  τ = G(q) with G1 = g (m1_lc1 + m2 a1) cos q1 + g h2 cos(q1 + q2), G2 = g h2 cos(q1 + q2).
  ``method="arm"`` (the conventional one: the arm motor lifts the drum) holds the drum's
  centre of mass straight below its axis, cos(q1 + q2) = 0, so Δτ1 = g m_reg a1 cos q1;
  ``method="both"`` uses Δτ1 − Δτ2 = g m_reg a1 cos q1 at any pose. Either needs g and a1
  only, for any drum; a constant torque bias cancels in the difference, white noise averages
  down as 1/√n, but a drift d between the two readings (``gap_s`` apart) does not cancel: it
  adds d1·gap / (g a1 cos q1) (arm) or (d1 − d2)·gap / (g a1 cos q1) (both). The pose is read
  through the same encoders (noise, quantization) as the dynamic runs.
* :func:`gradient_only` — the adaptive law (26) without its ICL term (k_icl → 1e-12): the
  classical gradient adaptive controller, whose θ̂ need not converge without persistent
  excitation; its mass is read from θ̂ alone (no history stack).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.gains import Gains
from ..control.trajectory import CosineTrajectory
from ..dynamics.regressor import Regressor
from ..estimation.estimators import DEFAULT_ESTIMATOR, estimate_all
from ..estimation.payload_model import PayloadModel
from ..estimation.physical import MassEstimate
from ..model.robot import RobotModel
from .sensors import SensorModel, Sensors
from .simulation import SimulationResult, simulate

__all__ = ["GRADIENT_ONLY_K_ICL", "STATIC_POSE", "GradientOnlyResult", "StaticWeighing",
           "gradient_only", "gravity_torque", "static_weighing"]  # fmt: skip

STATIC_POSE = (1.0, -math.pi / 2 - 1.0)
"""Default weighing pose [rad]: the paper trajectory's centre (arm at 57°, drum's centre of
mass straight below its axis)."""
GRADIENT_ONLY_K_ICL = 1e-12
"""k_icl of the gradient-only baseline: the ICL term is numerically absent."""


def gravity_torque(robot: RobotModel, q: np.ndarray | tuple[float, float]) -> np.ndarray:
    """G(q) [N·m] from Pinocchio: the motor torque that holds q at rest."""
    data = robot.model.createData()
    return np.array(
        pin.computeGeneralizedGravity(robot.model, data, robot.config(np.asarray(q, float)))
    )


@dataclass(frozen=True)
class StaticWeighing:
    """Result of :func:`static_weighing`: the estimate (``"static"``), the mean measured
    torques empty and loaded [N·m], the pose as the encoders read it [rad], the gap [s]."""

    estimate: MassEstimate
    tau_empty: np.ndarray
    tau_loaded: np.ndarray
    q_measured: np.ndarray
    gap_s: float


def _read_q(sensors: SensorModel, q: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """Mean of n encoder readings of a pose held at q [rad] (noise, then quantization)."""
    reads = np.repeat(q[None, :], n, axis=0)
    if sensors.q_noise_std > 0:
        reads = reads + rng.normal(0.0, sensors.q_noise_std, reads.shape)
    if sensors.encoder_counts_per_rev is not None:
        count = 2 * math.pi / sensors.encoder_counts_per_rev
        reads = np.round(reads / count) * count
    return reads.mean(axis=0)


def _read_tau(
    live: Sensors, tau: np.ndarray, t: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Mean of torque readings at times t [s] of a constant torque τ [N·m] (the sensor model
    of :mod:`rassor_pin.sim.sensors`: τ + bias + drift·t + white noise)."""
    reads = tau[None, :] + live.bias[None, :] + live.drift[None, :] * t[:, None]
    if live.m.tau_noise_std > 0:
        reads = reads + rng.normal(0.0, live.m.tau_noise_std, reads.shape)
    return reads.mean(axis=0)


def static_weighing(
    robot: RobotModel,
    sensors: SensorModel | None = None,
    *,
    pose: tuple[float, float] | np.ndarray = STATIC_POSE,
    average_s: float = 1.0,
    rate: float = 1000.0,
    gap_s: float = 30.0,
    m_empty: float = 0.0,
    method: str = "arm",
) -> StaticWeighing:
    """Weigh the regolith by the motor torques at rest (module doc): the calibration reads τ
    over [0, average_s) with the regolith mass ``m_empty``, the weighing over [gap_s, gap_s +
    average_s) with the robot's own (the truth), both at ``rate`` [Hz] through ``sensors``
    (perfect by default; its seed seeds the noise; the pose through the encoders);
    m̂_reg = m_empty + Δτ1 / (g a1 cos q̂1) (``"arm"``) or m_empty + (Δτ1 − Δτ2) / (g a1 cos q̂1)
    (``"both"``), Δτ = τ_loaded − τ_empty.

    Raises:
        ValueError: cos q1 ≈ 0 (the arm vertical: no lever arm), ``"arm"`` at a pose where
            the drum's centre of mass is not below its axis, or an unknown method.
        UrdfError: a robot of another structure (the lever arm is the paper's a1).
    """
    sensors = sensors or SensorModel()
    q = np.asarray(pose, dtype=float)
    paper = robot.require_paper()
    c = paper.constants
    if abs(math.cos(q[0])) < 1e-3:
        raise ValueError(f"pose q1 = {q[0]!r} rad holds the arm vertical: no gravity lever arm")
    if method not in ("arm", "both"):
        raise ValueError(f"method = {method!r} must be 'arm' or 'both'")
    if method == "arm" and abs(math.cos(q[0] + q[1])) > 1e-9:
        raise ValueError(
            f"method 'arm' needs the drum's centre of mass straight below its axis, "
            f"q1 + q2 = -π/2 (got {q[0] + q[1]!r} rad); use method='both' at other poses"
        )
    rng = np.random.default_rng(sensors.seed)
    n = max(1, round(average_s * rate))
    t0 = np.arange(n) / rate
    link = paper.regolith_link
    empty = robot.with_payload_masses({link: m_empty}) if link is not None else robot
    live = Sensors(sensors, robot, 1.0 / rate)
    tau_e = _read_tau(live, gravity_torque(empty, q), t0, rng)
    tau_l = _read_tau(live, gravity_torque(robot, q), gap_s + t0, rng)
    q_hat = _read_q(sensors, q, rng, n)
    d = tau_l - tau_e
    denom = c.g * c.a1 * math.cos(float(q_hat[0]))
    num = float(d[0]) if method == "arm" else float(d[0] - d[1])
    kg = m_empty + num / denom
    std = math.nan
    if sensors.tau_noise_std > 0:
        # two (arm) or four (both) means of n readings each enter the numerator
        k = 2.0 if method == "arm" else 4.0
        std = math.sqrt(k / n) * sensors.tau_noise_std / abs(denom)
    elif sensors.perfect:
        std = 0.0
    details = {"dtau1_Nm": float(d[0]), "dtau2_Nm": float(d[1]), "q1_rad": float(q_hat[0]),
               "gap_s": float(gap_s), "method_both": float(method == "both")}  # fmt: skip
    est = MassEstimate("static", kg, std, True, details=details)
    return StaticWeighing(est, tau_e, tau_l, q_hat, float(gap_s))


@dataclass(frozen=True, eq=False)
class GradientOnlyResult:
    """Result of :func:`gradient_only`: the run (k_icl = :data:`GRADIENT_ONLY_K_ICL`) and
    every estimator that applies on its final θ̂ alone (the gradient law has no stack)."""

    result: SimulationResult
    estimates: dict[str, MassEstimate]

    @property
    def estimate(self) -> MassEstimate:
        """The default estimator's value."""
        return self.estimates[DEFAULT_ESTIMATOR]


def gradient_only(
    robot: RobotModel,
    trajectory: CosineTrajectory,
    gains: Gains | None = None,
    **simulate_kwargs: Any,
) -> GradientOnlyResult:
    """The same closed loop (:func:`~rassor_pin.sim.simulation.simulate`'s arguments) with the
    ICL term switched off: ``gains`` (the robot's defaults) with k_icl = 1e-12, θ̂̇ = Γ Y2ᵀ r."""
    reg = Regressor(robot, simulate_kwargs.get("parameterization"))
    if gains is None:
        from ..control.gains_scaling import default_gains

        gains = default_gains(reg, simulate_kwargs.get("rate", 1000.0))
    g = dataclasses.replace(gains, k_icl=GRADIENT_ONLY_K_ICL)
    res = simulate(robot, trajectory, g, **simulate_kwargs)
    est = estimate_all(res.theta_hat[-1], PayloadModel(reg))
    return GradientOnlyResult(res, est)
