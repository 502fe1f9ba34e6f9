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

Uncertainty. A stack with its :class:`~rassor_pin.estimation.crb.StackNoise` gets the sandwich
H⁻¹ Aᵀ (Σ_i Λ_i Ω_i) A H⁻¹ (Λ_i from the fit's residuals; the rate noise's errors-in-variables
moment removed from S first) and each mass's Cramér–Rao bound (``crb_std_kg``), as derived in
:mod:`~rassor_pin.estimation.crb`. A bare stack gets s² (Aᵀ S A)⁻¹, s² the larger of the
constraint violation (θ_LS − θ*)ᵀ S (θ_LS − θ*) / (p − unknowns) and overlap · RSS / (rows −
unknowns).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..control.icl import StackData
from .crb import RCOND, NoisyStack, StackNoise, mass_bounds, noise_levels, spd_solve
from .payload_model import PayloadModel

__all__ = ["RCOND", "MassEstimate", "PhysicalFit", "fit_physical", "physical_masses", "spd_solve"]


@dataclass(frozen=True)
class MassEstimate:
    """A payload-mass estimate.

    Attributes:
        name: Estimator name.
        kg: Estimated payload mass [kg] (NaN if not identifiable).
        std_kg: One-sigma uncertainty [kg] (NaN if unknown).
        crb_std_kg: The Cramér–Rao bound on that σ given the data [kg] (NaN if unknown).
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
    crb_std_kg: float = math.nan

    def to_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "link": self.link,
            "mass_kg": self.kg if self.identifiable else None,
            "std_kg": _finite(self.std_kg) if self.identifiable else None,
            "crb_std_kg": _finite(self.crb_std_kg) if self.identifiable else None,
            "identifiable": self.identifiable,
            "reason": self.reason,
            "details": self.details,
        }


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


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
        cov: Covariance of [z*, nuisance] (the sandwich, or s² H⁻¹).
        s2: Residual variance scale s² (NaN with the sandwich).
        excess: (x_LS − x*)ᵀ S (x_LS − x*), the constraint violation.
        rcond: Reciprocal condition number of the Jacobi-scaled normal matrix.
        extra: Names of the nuisance columns used.
        info: The Fisher information of [z*, nuisance] in the periods the stack uses and in
            all the data's periods, or ``None``.
        noise: The joints' noise levels Λ_i [(N·m)²], or ``None``.
        meat: Σ_i Λ_i Ω_i (+ the rate noise's) over the stack's columns, or ``None``.
    """

    z: np.ndarray
    nuisance: np.ndarray
    theta: np.ndarray
    cov: np.ndarray
    s2: float
    excess: float
    rcond: float
    extra: tuple[str, ...]
    info: tuple[np.ndarray, ...] | None = None
    noise: np.ndarray | None = None
    meat: np.ndarray | None = None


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
        raise ValueError(f"the stack has {stack.S.shape[0] - k} parameter columns, the model {p}")
    nz = model.n_unknowns
    Aa = np.zeros((p + k, nz + k))
    Aa[:p, :nz] = model.A
    Aa[p:, nz:] = np.eye(k)
    ca = np.concatenate([model.c, np.zeros(k)])
    noise = getattr(stack, "noise", None)
    S, b = stack.S, stack.b
    if stack.points <= 0 and not np.any(S):
        return None
    if noise is not None and noise.eiv is not None:
        S = S - noise.eiv
    H = Aa.T @ S @ Aa
    x, H_inv, rcond = spd_solve(H, Aa.T @ (b - S @ ca))
    if not np.all(np.isfinite(x)):
        return None
    xa = Aa @ x + ca
    x_ls, _, rc_full = spd_solve(S, b)
    excess = max(float((x_ls - xa) @ S @ (x_ls - xa)), 0.0) if rc_full > 0 else math.nan
    fit = PhysicalFit(x[:nz], x[nz:], xa[:p], H_inv, math.nan, excess, rcond, stack.extra)
    if noise is not None:
        return _sandwich(fit, noise, Aa, xa, H_inv)
    dof = p - nz
    s2 = excess / dof if dof > 0 and math.isfinite(excess) else math.nan
    s2 = max(s2, _residual_scale(stack, xa, nz + k)) if math.isfinite(s2) else s2
    cov = s2 * H_inv if math.isfinite(s2) else np.full_like(H_inv, np.nan)
    return dataclasses.replace(fit, cov=cov, s2=s2)


def _sandwich(
    fit: PhysicalFit, noise: StackNoise, Aa: np.ndarray, xa: np.ndarray, H_inv: np.ndarray
) -> PhysicalFit:
    """The fit's covariance H⁻¹ Aaᵀ (Σ Λ_i Ω_i) Aa H⁻¹ and Fisher information Σ Aaᵀ F_i Aa / Λ_i
    from its residuals' noise levels (:mod:`~rassor_pin.estimation.crb`)."""
    lam = noise_levels(noise, xa, Aa.shape[1])
    meat = np.einsum("r,rij->ij", lam, noise.meat)
    if noise.vel_meat is not None:
        th = xa[: noise.vel_meat.shape[1]]
        meat = meat + np.einsum("aibj,i,j->ab", noise.vel_meat, th, th)
    cov = H_inv @ Aa.T @ meat @ Aa @ H_inv
    info = None
    if noise.fisher is not None and noise.fisher_all is not None and np.all(lam > 0):
        info = tuple(
            Aa.T @ np.einsum("r,rij->ij", 1 / lam, F) @ Aa for F in (noise.fisher, noise.fisher_all)
        )
    return dataclasses.replace(fit, cov=0.5 * (cov + cov.T), info=info, noise=lam, meat=meat)


def sub_stack(stack: StackData, extra_cols: Sequence[int]) -> StackData:
    """The stack with only the given nuisance columns (indices into ``stack.extra``)."""
    idx = list(range(stack.n_theta)) + [stack.n_theta + i for i in extra_cols]
    noise = getattr(stack, "noise", None)
    sq, extra = np.ix_(idx, idx), tuple(stack.extra[i] for i in extra_cols)
    kept = (stack.S[sq].copy(), stack.b[idx].copy(), stack.points, extra, stack.tss)
    noise = None if noise is None else noise.columns(np.array(idx))
    return NoisyStack(*kept, stack.weight, stack.overlap, stack.rows, noise)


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
    crb = math.nan
    if fit.info is not None:
        Jx = np.zeros(fit.info[0].shape[0])
        Jx[sl] = J
        crb, details["crb_all_data_kg"] = (float(mass_bounds(Jx[None], F)[0]) for F in fit.info)
    return MassEstimate(name, kg, std, True, link=basis.link, details=details, crb_std_kg=crb)
