"""The default mass estimator, ``physical``: a least squares on the history stack constrained to
the physically consistent θ = A z + c (:class:`~rassor_pin.estimation.payload_model.PayloadModel`),
with nuisance columns (torque-sensor offsets, drift) estimated alongside.

With the stack's normal equations S = Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ, b = Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ over [θ; β],

    z* = argmin (A z + c)ᵀ S (A z + c) − 2 bᵀ (A z + c),

a linear solve of Aᵀ S A (Jacobi-scaled, eigen-decomposed: rcond below :data:`RCOND` counts as
not excited). It imposes what the URDF knows (the arm, the empty drum, p3 = a1 G2 / g for the
paper's θ), so the least excited entries of θ no longer decide the mass. When the data cannot
separate the nuisance columns (a run of a few seconds), the drift columns, then all of them,
are dropped (``details["nuisance_columns"]``).

Uncertainty: Cov(z*) = s² (Aᵀ S A)⁻¹ with s² the larger of two scales: the constraint
violation of the unconstrained solution S⁻¹ b in the S metric, (θ_LS − θ*)ᵀ S (θ_LS − θ*) / dof
(a χ² of dof = p − unknowns degrees of freedom under the model, widened when a systematic error
breaks the physical structure), and, when the stack knows Σ wᵢ 𝒯ᵢᵀ𝒯ᵢ and its rows, the
residual variance overlap · RSS / (rows − unknowns) (overlapping windows are correlated).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..control.icl import StackData
from .payload_model import PayloadModel

__all__ = ["RCOND", "MassEstimate", "PhysicalFit", "fit_physical", "physical_masses", "spd_solve"]

RCOND = 1e-12
"""Reciprocal condition number (of the Jacobi-scaled normal matrix) below which a stack is
treated as not exciting the estimate's parameters."""


@dataclass(frozen=True)
class MassEstimate:
    """A payload-mass estimate.

    Attributes:
        name: Estimator name.
        kg: Estimated payload mass [kg] (NaN if not identifiable).
        std_kg: One-sigma uncertainty [kg] (NaN if unknown).
        identifiable: Whether the data determine the mass.
        reason: Why not identifiable (empty otherwise).
        link: The payload link.
        details: Estimator-specific numbers (SI units in the key names).
    """

    name: str
    kg: float
    std_kg: float
    identifiable: bool
    reason: str = ""
    link: str = ""
    details: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "link": self.link,
            "mass_kg": self.kg if self.identifiable else None,
            "std_kg": self.std_kg if self.identifiable and math.isfinite(self.std_kg) else None,
            "identifiable": self.identifiable,
            "reason": self.reason,
            "details": self.details,
        }


def not_identifiable(name: str, reason: str, link: str = "") -> MassEstimate:
    """A :class:`MassEstimate` that says why there is no mass."""
    return MassEstimate(name, math.nan, math.nan, False, reason, link)


@dataclass(frozen=True, eq=False)
class PhysicalFit:
    """The constrained least squares on a stack.

    Attributes:
        z: z* (payload coordinates, friction), shape (n_unknowns,).
        nuisance: Estimates of the stack's extra columns, shape (k,).
        theta: A z* + c, the physically consistent θ, shape (p,).
        cov: Covariance of [z*, nuisance] (s² H⁻¹).
        s2: Residual variance scale s².
        excess: (x_LS − x*)ᵀ S (x_LS − x*), the constraint violation.
        rcond: Reciprocal condition number of the Jacobi-scaled normal matrix.
        extra: Names of the nuisance columns used.
    """

    z: np.ndarray
    nuisance: np.ndarray
    theta: np.ndarray
    cov: np.ndarray
    s2: float
    excess: float
    rcond: float
    extra: tuple[str, ...]


def spd_solve(H: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Solve H x = r for a symmetric PSD H by Jacobi scaling + eigendecomposition.

    Returns (x, H⁻¹, rcond); rcond is the scaled matrix's λ_min / λ_max (x and H⁻¹ NaN when
    it is below :data:`RCOND`).
    """
    n = H.shape[0]
    d = np.sqrt(np.clip(np.diag(H), 0.0, None))
    if n == 0 or np.any(d == 0) or not np.all(np.isfinite(H)):
        return np.full(n, np.nan), np.full((n, n), np.nan), 0.0
    Hs = H / np.outer(d, d)
    w, V = np.linalg.eigh(0.5 * (Hs + Hs.T))
    rcond = float(w[0] / w[-1]) if w[-1] > 0 else 0.0
    if rcond < RCOND:
        return np.full(n, np.nan), np.full((n, n), np.nan), max(rcond, 0.0)
    H_inv = ((V / w) @ V.T) / np.outer(d, d)
    return H_inv @ r, H_inv, rcond


def _residual_scale(stack: StackData, x: np.ndarray, n_unknowns: int) -> float:
    """overlap · RSS / (rows − unknowns) when the stack knows Σ wᵢ 𝒯ᵢᵀ𝒯ᵢ and its rows."""
    if stack.tss is None or stack.rows is None or stack.rows <= n_unknowns:
        return 0.0
    rss = float(stack.tss - 2.0 * x @ stack.b + x @ stack.S @ x)
    return max(rss, 0.0) * stack.overlap / (stack.rows - n_unknowns)


def fit_physical(model: PayloadModel, stack: StackData) -> PhysicalFit | None:
    """z* = argmin (A z + c)ᵀ S (A z + c) − 2 bᵀ(A z + c), nuisance columns free; ``None``
    when the stack does not excite z (empty or singular)."""
    p, k = model.param.n, len(stack.extra)
    if stack.S.shape[0] != p + k:
        raise ValueError(
            f"the stack has {stack.S.shape[0] - k} parameter columns, the model {p}"
        )
    nz = model.n_unknowns
    Aa = np.zeros((p + k, nz + k))
    Aa[:p, :nz] = model.A
    Aa[p:, nz:] = np.eye(k)
    ca = np.concatenate([model.c, np.zeros(k)])
    S, b = stack.S, stack.b
    if stack.points <= 0 and not np.any(S):
        return None
    H = Aa.T @ S @ Aa
    x, H_inv, rcond = spd_solve(H, Aa.T @ (b - S @ ca))
    if not np.all(np.isfinite(x)):
        return None
    xa = Aa @ x + ca
    x_ls, _, rc_full = spd_solve(S, b)
    excess = max(float((x_ls - xa) @ S @ (x_ls - xa)), 0.0) if rc_full > 0 else math.nan
    dof = p - nz
    s2 = excess / dof if dof > 0 and math.isfinite(excess) else math.nan
    s2 = max(s2, _residual_scale(stack, xa, nz + k)) if math.isfinite(s2) else s2
    cov = s2 * H_inv if math.isfinite(s2) else np.full_like(H_inv, np.nan)
    return PhysicalFit(x[:nz], x[nz:], xa[:p], cov, s2, excess, rcond, stack.extra)


def sub_stack(stack: StackData, extra_cols: Sequence[int]) -> StackData:
    """The stack with only the given nuisance columns (indices into ``stack.extra``)."""
    p = stack.n_theta
    idx = list(range(p)) + [p + i for i in extra_cols]
    return StackData(
        stack.S[np.ix_(idx, idx)].copy(),
        stack.b[idx].copy(),
        stack.points,
        tuple(stack.extra[i] for i in extra_cols),
        stack.tss,
        stack.weight,
        stack.overlap,
        stack.rows,
    )


def fit_separable(model: PayloadModel, stack: StackData) -> tuple[PhysicalFit | None, StackData]:
    """:func:`fit_physical`, dropping nuisance columns the data cannot separate: the drift
    columns first, then every one. Returns the fit and the stack it was made on."""
    fit = fit_physical(model, stack)
    if fit is None and stack.extra:
        keep = [i for i, n in enumerate(stack.extra) if "drift" not in n]
        for cols in (keep, []) if len(keep) < len(stack.extra) else ([],):
            sub = sub_stack(stack, cols)
            fit = fit_physical(model, sub)
            if fit is not None:
                return fit, sub
    return fit, stack


def physical_masses(
    model: PayloadModel, stack: StackData, *, use_extra: bool = True, name: str = "physical"
) -> dict[str, MassEstimate]:
    """Each payload link's mass from the constrained fit of the stack (``use_extra``: with the
    stack's nuisance columns; else on its θ block only)."""
    st = stack if use_extra else stack.theta_block()
    fit, st = fit_separable(model, st)
    out = {}
    for k, basis in enumerate(model.bases):
        link = basis.link
        if not basis.identifiable:
            out[link] = not_identifiable(
                name, f"the mass of {link!r} does not act on the joint torques", link
            )
            continue
        if fit is None:
            out[link] = not_identifiable(
                name,
                "the history stack does not yet excite the physical parameters "
                f"({st.points} points; singular normal matrix)",
                link,
            )
            continue
        out[link] = _link_estimate(model, fit, k, name)
    return out


def _link_estimate(model: PayloadModel, fit: PhysicalFit, k: int, name: str) -> MassEstimate:
    basis = model.bases[k]
    sl = model.payload_slice(k)
    J = basis.mass_row
    kg = float(J @ fit.z[sl])
    var = float(J @ fit.cov[sl, sl] @ J) if np.all(np.isfinite(fit.cov[sl, sl])) else math.nan
    details: dict[str, float] = {"rcond": fit.rcond, "nuisance_columns": float(len(fit.extra))}
    for i, n in enumerate(fit.extra):
        details[n] = float(fit.nuisance[i])
    std = math.sqrt(max(var, 0.0)) if math.isfinite(var) else math.nan
    return MassEstimate(name, kg, std, True, link=basis.link, details=details)
