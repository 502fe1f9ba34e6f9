"""The result of a log estimate (:func:`rassor_pin.estimation.log.estimate_log`): θ̂ with its
covariance, every payload link's mass, the excitation and the notes, as JSON and as text."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..control.gains import Gains
from ..control.icl import StackData
from ..dynamics.parameterization import Parameterization
from ..params import format_with_std, unit_text
from .estimators import DEFAULT_ESTIMATOR
from .physical import MassEstimate

__all__ = ["LogEstimate"]


@dataclass(frozen=True, eq=False)
class LogEstimate:
    """What :func:`estimate_log` found (SI units).

    Attributes:
        theta_ls: Batch least-squares θ̂, shape (p,) (NaN if not identifiable).
        theta_cov: Its covariance (overlap-corrected, module docstring).
        theta_cov_naive: σ² S⁻¹ treating the overlapping windows as independent (too small).
        theta_icl: θ̂ of the ICL replay at the end (``None`` if not run).
        param: The parameterization of θ.
        payloads: The default estimator's mass of every payload link (judged).
        estimators: Every estimator that applies, for the first payload link (judged).
        payloads_icl: The default estimator on θ̂_ICL per link (``{}`` if not run).
        identifiable: Whether the log determines the masses.
        advice: What motion would help (empty if well excited).
        lambda_min: λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ} over the windows used, w the policy's weight.
        excitation_time: Log time at which λ_min reached the policy's ``lambda_stop`` [s].
        condition_number, condition_number_raw: Of the stacked 𝒴 (columns scaled; raw).
        residual_rms_Nm: RMS of (𝒯 − 𝒴θ_LS)/Δt per joint on the independent windows.
        stack: The normal equations the masses come from (over [θ | nuisance columns]).
        windows: Those of the least squares' (and the ICL replay's) own windows.
        history: Columns ``t`` [s], ``m_ls``, ``m_icl`` (n_records, P) [kg], ``lambda_min``.
        residuals: Columns ``t`` [s], ``r`` (m, N) [N·m·s] (𝒯 − 𝒴θ_LS) every Δt/10.
        consistency: (χ²/dof, excess fraction) of the URDF's robot against a free fit
            (:func:`~rassor_pin.estimation.log_report.consistency`).
    """

    theta_ls: np.ndarray
    theta_cov: np.ndarray
    theta_cov_naive: np.ndarray
    theta_icl: np.ndarray | None
    param: Parameterization
    payloads: dict[str, MassEstimate]
    estimators: dict[str, MassEstimate]
    payloads_icl: dict[str, MassEstimate]
    identifiable: bool
    advice: str
    lambda_min: float
    lambda_min_icl_stack: float | None
    excitation_time: float | None
    condition_number: float
    condition_number_raw: float
    samples_used: int
    windows_used: int
    windows_skipped: int
    windows_independent: int
    batches: int
    covariance_method: str
    residual_rms_Nm: tuple[float, ...]
    window: float
    dt: float
    duration: float
    gains: Gains
    stack: StackData
    windows: StackData
    history: dict[str, np.ndarray] = field(repr=False)
    residuals: dict[str, np.ndarray] = field(repr=False)
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    log_path: Path | None = None
    urdf: Path | None = None
    gravity: float = math.nan
    joints: tuple[str, ...] = ()
    consistency: tuple[float, float] = (math.nan, math.nan)

    @property
    def default_estimator(self) -> str:
        return DEFAULT_ESTIMATOR

    @property
    def mass(self) -> MassEstimate:
        """The default estimator's mass of the first payload link."""
        return next(iter(self.payloads.values()))

    @property
    def theta_std(self) -> np.ndarray:
        """One-sigma uncertainty of θ_LS from ``theta_cov``, shape (p,)."""
        return np.sqrt(np.clip(np.diag(self.theta_cov), 0.0, None))

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``rassor-pin estimate --json`` (NaN → null in print_json)."""
        names = self.param.names
        pay = {}
        for link, m in self.payloads.items():
            ok = bool(m.identifiable and self.identifiable)
            icl = self.payloads_icl.get(link)
            pay[link] = {
                "mass_kg": m.kg if ok else None,
                "std_kg": m.std_kg if ok else None,
                "identifiable": ok,
                "reason": m.reason,
                "estimator": m.name,
                "crb_std_kg": m.crb_std_kg if ok else None,
                "mass_icl_kg": icl.kg if ok and icl is not None and icl.identifiable else None,
            }
        out: dict[str, Any] = {
            "log": None if self.log_path is None else str(self.log_path),
            "urdf": None if self.urdf is None else str(self.urdf),
            "gravity_m_s2": self.gravity,
            "joints": list(self.joints),
            "payloads": pay,
            "identifiable": bool(
                self.identifiable and all(p["identifiable"] for p in pay.values())
            ),
            "parameterization": self.param.kind,
            "theta_hat": dict(zip(names, map(float, self.theta_ls), strict=True)),
            "theta_std": dict(zip(names, map(float, self.theta_std), strict=True)),
            "theta_units": dict(zip(names, self.param.units, strict=True)),
            "theta_hat_icl": None
            if self.theta_icl is None
            else dict(zip(names, map(float, self.theta_icl), strict=True)),
            "estimators": {k: v.to_dict() for k, v in self.estimators.items()},
            "lambda_min": self.lambda_min,
            "lambda_min_icl_stack": self.lambda_min_icl_stack,
            "excitation_time_s": self.excitation_time,
            "condition_number": self.condition_number,
            "condition_number_raw": self.condition_number_raw,
            "samples_used": self.samples_used,
            "windows_used": self.windows_used,
            "windows_skipped_reversal": self.windows_skipped,
            "windows_independent": self.windows_independent,
            "covariance_batches": self.batches,
            "covariance_method": self.covariance_method,
            "residual_rms_Nm": list(self.residual_rms_Nm),
            "consistency_chi2_per_dof": self.consistency[0],
            "consistency_excess_fraction": self.consistency[1],
            "window_s": self.window,
            "dt_s": self.dt,
            "duration_s": self.duration,
            "policy": self.gains.policy.name,
            "advice": self.advice,
            "notes": list(self.notes),
            "warnings": list(self.warnings),
        }
        if len(pay) == 1:
            p = next(iter(pay.values()))
            out.update(
                m_reg_hat_kg=p["mass_kg"],
                m_reg_std_kg=p["std_kg"],
                estimator=DEFAULT_ESTIMATOR,
                m_reg_hat_icl_kg=p["mass_icl_kg"],
            )
        return out

    def text(self) -> str:
        """A human summary."""
        lines = [f"log: {self.log_path}  ({self.duration:.4g} s at {1 / self.dt:.6g} Hz)"]
        for link, m in self.payloads.items():
            if self.identifiable and m.identifiable:
                lines.append(
                    f"payload {link!r} ({m.name}): {format_with_std(m.kg, m.std_kg, 'kg')} (1σ)"
                )
            else:
                lines.append(
                    f"payload {link!r}: NOT IDENTIFIABLE ({m.reason or 'weak excitation'})"
                )
        if self.advice:
            lines.append(f"advice: {self.advice}")
        if len(self.estimators) > 1:
            lines.append(f"estimators, payload {next(iter(self.payloads), '')!r}:")
            for name, est in self.estimators.items():
                val = (
                    format_with_std(est.kg, est.std_kg, "kg")
                    if est.identifiable
                    else f"not identifiable: {est.reason}"
                )
                lines.append(f"  {name:18s} {val}")
        exc = "never" if self.excitation_time is None else f"t = {self.excitation_time:.4g} s"
        rms = ", ".join(f"{r:.3g}" for r in self.residual_rms_Nm)
        lines += [
            f"λ_min = {self.lambda_min:.4g} (excitation reached: {exc}); condition number "
            f"{self.condition_number:.3g} (column-scaled)",
            f"windows: {self.windows_used} used, {self.windows_skipped} skipped (reversals), "
            f"{self.windows_independent} independent; residual rms {rms} N·m",
            f"consistency with the URDF: {self.consistency[0]:.3g} noise variances per degree of "
            f"freedom, {self.consistency[1]:.2%} more residual than a free fit",
            "θ̂ (batch LS ± 1σ):",
        ]
        for name, v, s, u in zip(
            self.param.names, self.theta_ls, self.theta_std, self.param.units, strict=True
        ):
            lines.append(f"  {name:18s} = {v:.7g} ± {s:.2g} {unit_text(u)}")
        lines += [f"note: {n}" for n in self.notes]
        lines += [f"WARNING: {w}" for w in self.warnings]
        return "\n".join(lines)
