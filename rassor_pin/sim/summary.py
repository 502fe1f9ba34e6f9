"""Figures of merit of a simulation result, and its files (summary.json, timeseries.csv).

The mass-error metrics follow the paper's §V: RMS of m̂_reg − m_reg over t ∈ [7 s, end],
and the times after which the error stays below 1 % and 0.1 % of m_reg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..control.icl import StackData
from ..estimation import payload
from ..params import THETA_NAMES, theta_to_dict
from .simulation import SimulationResult

__all__ = [
    "RunSummary",
    "final_stack",
    "mass_history",
    "settle_time",
    "summarize",
]

RMS_FROM_S = 7.0
"""Start of the paper's RMS window [s] (§V: "the root mean square error after 7 seconds")."""


def settle_time(t: np.ndarray, err: np.ndarray, bound: float) -> float | None:
    """First time after which |err| stays below ``bound`` until the end (NaN counts as
    above); ``None`` if it never settles."""
    bad = ~(np.abs(err) < bound)
    if bad[-1]:
        return None
    idx = np.flatnonzero(bad)
    return float(t[0]) if idx.size == 0 else float(t[idx[-1] + 1])


def mass_history(result: SimulationResult, estimator: str | None = None) -> np.ndarray:
    """m̂_reg(t) [kg] of an estimator (default: :data:`payload.DEFAULT_ESTIMATOR`) along
    θ̂(t); NaN where not identifiable.

    Causal: each instant uses θ̂(t) only (the ``physical`` estimators project θ̂(t) in the
    identity metric, not in the final stack's, which would use data from the future)."""
    name = estimator or payload.DEFAULT_ESTIMATOR
    return np.asarray(payload.series(name, result.theta_hat, result.robot.constants), dtype=float)


@dataclass(frozen=True)
class RunSummary:
    """The figures of one run (SI units; masses in kg, errors in g)."""

    m_reg_true_kg: float
    m_reg_hat_final_kg: float | None
    default_estimator: str
    mass_rms_after_7s_g: float | None
    mass_abs_error_final_g: float | None
    lambda_min_final: float
    excitation_time_s: float | None
    time_to_1pct_s: float | None
    time_to_0p1pct_s: float | None
    tracking_error_final_rad: float
    tracking_error_max_after_7s_rad: float | None
    tau_max_Nm: list[float]
    theta_true: dict[str, float]
    theta_hat_final: dict[str, float]
    estimators: dict[str, dict[str, Any]]
    duration_s: float
    rate_Hz: float
    policy: str
    stack_points: int
    wall_s: float
    real_time_factor: float
    urdf: str | None
    gravity_m_s2: float
    q_offset_rad: list[float]
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict (non-finite → None)."""
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            if key == "extra":
                out.update(value)
            elif isinstance(value, float) and not math.isfinite(value):
                out[key] = None
            else:
                out[key] = value
        return out

    def text(self) -> str:
        """A human summary."""

        def g(x: float | None, unit: str = "", fmt: str = ".4g") -> str:
            return "n/a" if x is None else f"{x:{fmt}}{unit}"

        lines = [
            f"simulated {self.duration_s:g} s at {self.rate_Hz:g} Hz in {self.wall_s:.2f} s wall "
            f"(real-time factor {self.real_time_factor:.1f}×), policy {self.policy!r}",
            f"regolith mass: true {self.m_reg_true_kg:.4g} kg, estimated "
            f"{g(self.m_reg_hat_final_kg, ' kg', '.6f')} ({self.default_estimator})",
            f"  RMS error after 7 s: {g(self.mass_rms_after_7s_g, ' g')}; final error "
            f"{g(self.mass_abs_error_final_g, ' g')}",
            f"  error below 1 % from {g(self.time_to_1pct_s, ' s')}, below 0.1 % from "
            f"{g(self.time_to_0p1pct_s, ' s')}",
            f"excitation: λ_min = {self.lambda_min_final:.4g}, threshold reached at "
            f"{g(self.excitation_time_s, ' s')}; {self.stack_points} stack points",
            f"tracking error at the end: {self.tracking_error_final_rad:.3g} rad; "
            f"peak |τ| = {self.tau_max_Nm[0]:.3g}, {self.tau_max_Nm[1]:.3g} N·m",
            "estimators (final):",
        ]
        for name, est in self.estimators.items():
            kg = est.get("kg")
            std = est.get("std_kg")
            lines.append(
                f"  {name:18s} {g(kg, ' kg', '.6f'):>13s} ± {g(std, ' kg', '.2g'):>10s}"
                f"{'' if est.get('identifiable') else '  (not identifiable)'}"
            )
        lines.append("θ̂ vs θ:")
        for name in THETA_NAMES:
            hat, true = self.theta_hat_final[name], self.theta_true[name]
            lines.append(f"  {name:4s} {hat:+.8f}  (true {true:+.8f})")
        return "\n".join(lines)


def summarize(result: SimulationResult) -> RunSummary:
    """Figures of merit of a run (see the module docstring)."""
    robot = result.robot
    m_true = robot.m_reg
    m_hat = mass_history(result)
    err_g = (m_hat - m_true) * 1000.0
    t = result.t
    after = t >= RMS_FROM_S
    rms = float(np.sqrt(np.mean(err_g[after] ** 2))) if after.any() else None
    if rms is not None and not math.isfinite(rms):
        rms = None
    bound = max(abs(m_true), 1e-9)
    found = payload.estimate_all(
        result.theta_hat[-1], robot.constants, None, stack=final_stack(result)
    )
    estimates = {name: est.to_dict() for name, est in found.items()}
    default = found[payload.DEFAULT_ESTIMATOR]
    final_kg = default.kg if default.identifiable and math.isfinite(default.kg) else None
    e_norm = np.linalg.norm(result.e, axis=1)
    return RunSummary(
        m_reg_true_kg=float(m_true),
        m_reg_hat_final_kg=final_kg,
        default_estimator=payload.DEFAULT_ESTIMATOR,
        mass_rms_after_7s_g=rms,
        mass_abs_error_final_g=None if final_kg is None else abs(final_kg - m_true) * 1000.0,
        lambda_min_final=float(result.lambda_min[-1]) if result.lambda_min.size else 0.0,
        excitation_time_s=result.excitation_time,
        time_to_1pct_s=settle_time(t, m_hat - m_true, 0.01 * bound),
        time_to_0p1pct_s=settle_time(t, m_hat - m_true, 0.001 * bound),
        tracking_error_final_rad=float(e_norm[-1]),
        tracking_error_max_after_7s_rad=float(e_norm[after].max()) if after.any() else None,
        tau_max_Nm=[float(x) for x in np.abs(result.tau).max(axis=0)],
        theta_true=theta_to_dict(result.theta),
        theta_hat_final=theta_to_dict(result.theta_hat[-1]),
        estimators=estimates,
        duration_s=result.duration,
        rate_Hz=result.rate,
        policy=result.gains.policy.name,
        stack_points=result.stack_points,
        wall_s=result.wall_s,
        real_time_factor=result.duration / result.wall_s if result.wall_s > 0 else math.inf,
        urdf=str(robot.urdf_path) if robot.urdf_path else None,
        gravity_m_s2=robot.gravity,
        q_offset_rad=[float(x) for x in robot.q_offset],
    )


def final_stack(result: SimulationResult) -> StackData:
    """The run's history stack for the final estimates: rebuilt from the measured log with
    torque-offset and drift columns (so the ``physical`` estimator can absorb a torque-sensor
    bias and drift, see :mod:`rassor_pin.estimation.restack`), or the controller's own stack
    if the run is too short for that."""
    from ..estimation.restack import rebuild_stack

    try:
        return rebuild_stack(result, offsets=True, drift=True)
    except (ValueError, np.linalg.LinAlgError):
        return StackData(np.array(result.S), np.array(result.b), int(result.stack_points))
