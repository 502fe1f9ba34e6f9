"""Regolith-mass estimators from θ̂ and the history stack (eq. 17 and physical alternatives).

θ = [p1, p2, p3, G1, G2, f_v1, f_v2, f_s1, f_s2] of a real arm + drum (any rigid bodies whose
centres of mass lie on the arm's line, see :mod:`rassor_pin.model.loading`) is

* p1 = I1 + I2 + m2 a1²,  p2 = I2,  p3 = a1 h2,  G1 = g (m1_lc1 + m2 a1),  G2 = g h2,

with I1 the arm's inertia about joint 1, m1_lc1 its first moment, I2 and h2 = m2 a2 the inertia
about the drum axis and the first moment of drum + regolith, m2 = m_ex + m_reg. The paper's
point masses make I1 = m1 a1², m1_lc1 = m1 a1, I2 = m2 a2². Nine numbers, seven physical
unknowns φ = [m2, h2, I2, f_v1, f_v2, f_s1, f_s2]: θ = A φ + c is *linear* in φ, with A and c
from the known constants (:func:`physical_map`). The estimators of :data:`ESTIMATORS`:

``eq17``
    The paper's m̂_reg = Ĝ2² / (p̂2 g²) − m_ex. Needs g, m_ex and the point-mass drum
    (I2 = m2 a2²); on a real drum (p2 = I_drum + I_regolith) it is meaningless. Rests on p̂2,
    the least excited parameter, which noise on q̇ shrinks (errors in variables: q̇ enters 𝒴
    through the Y3 boundary term), so it reads high.
``eq17_p3``
    The same with h2 = p̂3 / a1 instead of Ĝ2 / g: m2 = p̂3² / (a1² p̂2); needs a1, not g.
``point_regolith``
    Known empty drum (``drum_first_moment``, ``drum_inertia``) + a point-mass regolith:
    m_reg = h_reg² / I_reg with h_reg = Ĝ2/g − h_ex, I_reg = p̂2 − I_ex. Exact for the shipped
    point-mass URDF, low by a²/(a² + k²) for a lump of radius of gyration k.
``g1``
    m2 = (Ĝ1 / g − m1_lc1) / a1 (paper footnote b: uses the known m1 and a1). Exact for any
    drum; Ĝ1 multiplies cos q1, the best excited column, so it barely feels q̇ noise; but a
    torque-sensor offset on joint 1 is nearly collinear with cos q1 on the paper's trajectory
    and goes straight into Ĝ1.
``inertia``
    m2 = (p̂1 − p̂2 − I1) / a1² (needs I1, a1; not g). Exact for any drum; noisy (a1² is small).
``physical``
    The constrained least squares on the history stack: with S = Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and
    b = Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ, φ* = argmin (Aφ + c)ᵀ S (Aφ + c) − 2 bᵀ (Aφ + c), a 7×7 linear solve; the
    S-metric projection of the unconstrained solution S⁻¹ b onto the physically consistent θ.
    It imposes p3 = a1 G2 / g and the m2 coupling of p1 and G1, so p̂2 no longer decides the
    mass. When the stack carries nuisance columns (torque-sensor offset, drift: see
    :func:`rassor_pin.estimation.restack.rebuild_stack`), they are estimated along with φ; when the data
    cannot separate them (a run of a few seconds), the drift columns, then all of them, are
    dropped (``details["nuisance_columns"]`` says how many were used). Without a stack it
    projects θ̂ in the metric θ_cov⁻¹ (or the identity in SI units).
``physical_nooffset``
    ``physical`` on the stack's θ block only (ignores nuisance columns): the plain constrained
    LS on the controller's own S, b.

Uncertainty. The estimators on the stack take the residual variance from how far the
unconstrained solution S⁻¹ b lies from the physical manifold, in the S metric: under the
model, (θ_LS − θ*)ᵀ S (θ_LS − θ*) ≈ s² χ²₂ (two constraints), so Cov(φ*) = s² (AᵀSA)⁻¹ with
s² = that excess / 2. This needs no noise model, accounts for the correlation of overlapping
windows, and widens the bar when a systematic error (errors in variables, a sensor offset)
breaks the physical structure; with two degrees of freedom it is itself uncertain by ~70 %.
θ̂-only estimators propagate ``theta_cov`` (or s² S⁻¹ from the stack) to first order.

Default. ``physical`` (:data:`DEFAULT_ESTIMATOR`): given the stack rebuilt with offset and
drift columns it is the only estimator that stays within a few grams under white noise, a
torque-sensor bias and drift, and on a real drum; eq17 reads high under noise (errors-in-
variables bias on p̂2) and is meaningless on a real drum; ``g1`` and ``physical_nooffset`` take
a torque offset at face value. The measured evidence (one table, re-measured by
``python benchmarks/bench_robustness.py``) is in docs/robustness.md and the README.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..control.icl import StackData
from ..params import KnownConstants
from ..params import FV, I_G1, I_G2, I_P1, I_P2, I_P3, N_THETA

__all__ = [
    "DEFAULT_ESTIMATOR",
    "ESTIMATORS",
    "N_PHYSICAL",
    "PHYSICAL_NAMES",
    "Estimator",
    "MassEstimate",
    "PhysicalFit",
    "StackData",
    "eq17",
    "eq17_p3",
    "eq17_series",
    "estimate_all",
    "fit_physical",
    "g1",
    "inertia",
    "physical",
    "physical_map",
    "physical_nooffset",
    "point_regolith",
    "series",
    "spd_solve",
    "theta_covariance",
]

A2_MIN_FRACTION = 1e-3
"""eq. (17) is flagged not identifiable while the implied a2 = g p̂2 / Ĝ2 is below this
fraction of a1 (p̂2 → 0: the pole of eq. 17)."""
A2_MAX_FRACTION = 10.0
"""... or above this multiple of a1 (a drum centre of mass far outside the robot)."""
RCOND = 1e-12
"""Reciprocal condition number (of the Jacobi-scaled normal matrix) below which a stack is
treated as not exciting the estimate's parameters."""

PHYSICAL_NAMES: tuple[str, ...] = ("m2", "h2", "I2", "fv1", "fv2", "fs1", "fs2")
"""φ: drum + regolith mass [kg], first moment m2 a2 [kg·m], inertia about the drum axis
[kg·m²], friction (θ's units)."""
N_PHYSICAL = len(PHYSICAL_NAMES)


@dataclass(frozen=True)
class MassEstimate:
    """A regolith-mass estimate.

    Attributes:
        name: Estimator name.
        kg: Estimated regolith mass [kg] (NaN when not identifiable).
        std_kg: One-sigma uncertainty [kg] (NaN when unknown).
        identifiable: Whether the data determine the estimate.
        reason: Why not identifiable (empty otherwise).
        details: By-products, SI units in the key names (e.g. ``a2_m``,
            ``tau_offset1_Nm``).
    """

    name: str
    kg: float
    std_kg: float
    identifiable: bool
    reason: str = ""
    details: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly form (NaN → None)."""
        out: dict[str, object] = {
            "kg": self.kg if math.isfinite(self.kg) else None,
            "std_kg": self.std_kg if math.isfinite(self.std_kg) else None,
            "identifiable": self.identifiable,
            "reason": self.reason,
        }
        if self.details:
            out["details"] = {
                k: (float(v) if math.isfinite(float(v)) else None) for k, v in self.details.items()
            }
        return out


def _fail(name: str, reason: str) -> MassEstimate:
    return MassEstimate(name, math.nan, math.nan, False, reason)


# --- the physical parameterization -----------------------------------------------------------


def physical_map(constants: KnownConstants) -> tuple[np.ndarray, np.ndarray]:
    """A (9×7) and c (9,) with θ = A φ + c, φ = [m2, h2, I2, f_v1, f_v2, f_s1, f_s2].

    p1 = I1 + a1² m2 + I2, p2 = I2, p3 = a1 h2, G1 = g m1_lc1 + g a1 m2, G2 = g h2.
    """
    a1, g = constants.a1, constants.g
    A = np.zeros((N_THETA, N_PHYSICAL))
    c = np.zeros(N_THETA)
    m2, h2, i2 = 0, 1, 2  # columns of φ
    A[I_P1, m2], A[I_P1, i2], c[I_P1] = a1 * a1, 1.0, constants.I1
    A[I_P2, i2] = 1.0
    A[I_P3, h2] = a1
    A[I_G1, m2], c[I_G1] = g * a1, g * constants.m1_lc1
    A[I_G2, h2] = g
    A[FV.start :, 3:] = np.eye(4)  # friction: φ's last four entries are θ's
    return A, c


@dataclass(frozen=True, eq=False)
class PhysicalFit:
    """The constrained least squares on a stack.

    Attributes:
        phi: φ* = [m2, h2, I2, f_v1, f_v2, f_s1, f_s2], shape (7,).
        nuisance: Estimates of the stack's extra columns, shape (k,).
        theta: A φ* + c, the physically consistent θ, shape (9,).
        cov: Covariance of [φ*, nuisance] (s² H⁻¹), shape (7 + k, 7 + k).
        s2: Residual variance scale s² (units of the stack's weights × N·m²·s²).
        excess: (x_LS − x*)ᵀ S (x_LS − x*), the constraint violation of the unconstrained fit.
        rcond: Reciprocal condition number of the Jacobi-scaled normal matrix.
        extra: Names of the nuisance columns.
    """

    phi: np.ndarray
    nuisance: np.ndarray
    theta: np.ndarray
    cov: np.ndarray
    s2: float
    excess: float
    rcond: float
    extra: tuple[str, ...]


def _spd_solve(H: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Solve H x = r for a symmetric PSD H by Jacobi scaling + eigendecomposition.

    Returns (x, H⁻¹, rcond); rcond is the scaled matrix's λ_min / λ_max (0 if singular).
    """
    d = np.sqrt(np.clip(np.diag(H), 0.0, None))
    if np.any(d == 0) or not np.all(np.isfinite(H)):
        n = H.shape[0]
        return np.full(n, np.nan), np.full((n, n), np.nan), 0.0
    Hs = H / np.outer(d, d)
    w, V = np.linalg.eigh(0.5 * (Hs + Hs.T))
    rcond = float(w[0] / w[-1]) if w[-1] > 0 else 0.0
    if rcond < RCOND:
        n = H.shape[0]
        return np.full(n, np.nan), np.full((n, n), np.nan), max(rcond, 0.0)
    Hs_inv = (V / w) @ V.T
    H_inv = Hs_inv / np.outer(d, d)
    return H_inv @ r, H_inv, rcond


spd_solve = _spd_solve
"""Public name of the Jacobi-scaled SPD solve (x, H⁻¹, rcond) used by the estimators."""


def fit_physical(stack: StackData, constants: KnownConstants) -> PhysicalFit | None:
    """φ* = argmin (Aφ + c)ᵀ S (Aφ + c) − 2 bᵀ(Aφ + c), nuisance columns free.

    Returns ``None`` when the stack does not excite φ (empty or singular).
    """
    A, c = physical_map(constants)
    k = len(stack.extra)
    n = N_THETA + k
    Aa = np.zeros((n, N_PHYSICAL + k))
    Aa[:N_THETA, :N_PHYSICAL] = A
    Aa[N_THETA:, N_PHYSICAL:] = np.eye(k)
    ca = np.concatenate([c, np.zeros(k)])
    S, b = stack.S, stack.b
    if stack.points <= 0 and not np.any(S):
        return None
    H = Aa.T @ S @ Aa
    r = Aa.T @ (b - S @ ca)
    x, H_inv, rcond = _spd_solve(H, r)
    if not np.all(np.isfinite(x)):
        return None
    xa = Aa @ x + ca
    # Unconstrained LS over all n columns, for the constraint-violation χ²(2).
    x_ls, _, rc_full = _spd_solve(S, b)
    if np.all(np.isfinite(x_ls)) and rc_full > 0:
        dx = x_ls - xa
        excess = max(float(dx @ S @ dx), 0.0)
    else:
        excess = math.nan
    dof = n - (N_PHYSICAL + k)
    s2 = excess / dof if dof > 0 and math.isfinite(excess) else math.nan
    cov = s2 * H_inv if math.isfinite(s2) else np.full_like(H_inv, np.nan)
    return PhysicalFit(
        phi=x[:N_PHYSICAL],
        nuisance=x[N_PHYSICAL:],
        theta=xa[:N_THETA],
        cov=cov,
        s2=s2,
        excess=excess,
        rcond=rcond,
        extra=stack.extra,
    )


def _sub_stack(stack: StackData, extra_cols: Sequence[int]) -> StackData:
    """The stack with only the given nuisance columns (indices into ``stack.extra``)."""
    idx = list(range(N_THETA)) + [N_THETA + i for i in extra_cols]
    return StackData(
        stack.S[np.ix_(idx, idx)].copy(),
        stack.b[idx].copy(),
        stack.points,
        tuple(stack.extra[i] for i in extra_cols),
        stack.tss,
    )


def _fit_separable(
    stack: StackData, constants: KnownConstants
) -> tuple[PhysicalFit | None, StackData]:
    """:func:`fit_physical`, dropping nuisance columns the data cannot separate.

    Too little data to separate them (a short run: drift ≈ offset; a badly conditioned
    stack): the drift columns go first, then every nuisance column. Returns the fit and the
    stack it was made on.
    """
    fit = fit_physical(stack, constants)
    if fit is None and stack.extra:
        keep = [i for i, n in enumerate(stack.extra) if "drift" not in n]
        for cols in (keep, []) if len(keep) < len(stack.extra) else ([],):
            sub = _sub_stack(stack, cols)
            fit = fit_physical(sub, constants)
            if fit is not None:
                return fit, sub
    return fit, stack


def theta_covariance(stack: StackData | None, constants: KnownConstants) -> np.ndarray | None:
    """Cov(θ̂) ≈ s² S⁻¹ (θ block, nuisance columns marginalized) with s² from the constraint
    violation of the stack's unconstrained solution (see the module docstring).

    Returns ``None`` when the stack is missing or singular.
    """
    st = stack
    if st is None:
        return None
    fit, st = _fit_separable(st, constants)
    if fit is None or not math.isfinite(fit.s2):
        return None
    _, S_inv, rcond = _spd_solve(st.S, np.zeros(st.S.shape[0]))
    if rcond <= 0:
        return None
    return fit.s2 * S_inv[:N_THETA, :N_THETA]


def _project(
    theta_hat: np.ndarray, constants: KnownConstants, W: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """φ = argmin (Aφ + c − θ̂)ᵀ W (Aφ + c − θ̂); returns (φ, (AᵀWA)⁻¹)."""
    A, c = physical_map(constants)
    H = A.T @ W @ A
    x, H_inv, _ = _spd_solve(H, A.T @ W @ (theta_hat - c))
    return x, H_inv


# --- estimators ------------------------------------------------------------------------------


def _std(J: np.ndarray, cov: np.ndarray | None) -> float:
    if cov is None or not np.all(np.isfinite(cov)):
        return math.nan
    return math.sqrt(max(float(J @ cov @ J), 0.0))


def _m2_guard(name: str, m2: float, constants: KnownConstants) -> MassEstimate | None:
    if not math.isfinite(m2):
        return _fail(name, "θ̂ is not finite")
    if m2 <= 0:
        return _fail(
            name,
            f"implied drum + regolith mass m2 = {m2:.4g} kg is not positive (not yet converged)",
        )
    return None


def _eq17_guard(p2: float, G2: float, c: KnownConstants) -> str:
    if not (math.isfinite(p2) and math.isfinite(G2)):
        return "θ̂ is not finite"
    if p2 <= 0 or G2 <= 0:
        return f"p̂2 = {p2:.3g} kg·m² and Ĝ2 = {G2:.3g} N·m must both be > 0 (not yet converged)"
    a2 = c.g * p2 / G2
    if a2 < A2_MIN_FRACTION * c.a1 or a2 > A2_MAX_FRACTION * c.a1:
        return f"implied a2 = g p̂2/Ĝ2 = {a2:.3g} m is not physical (not yet converged)"
    return ""


def _cov_for(
    theta_cov: np.ndarray | None, stack: StackData | None, constants: KnownConstants
) -> np.ndarray | None:
    if theta_cov is not None:
        return np.asarray(theta_cov, dtype=float)
    return theta_covariance(stack, constants) if stack is not None else None


def eq17(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
    *,
    stack: StackData | None = None,
) -> MassEstimate:
    """Paper eq. (17): m̂_reg = Ĝ2² / (p̂2 g²) − m_ex.

    Args:
        theta_hat: θ̂, shape (9,).
        constants: Known g [m/s²] and m_ex [kg].
        theta_cov: Covariance of θ̂ (9×9), for a first-order uncertainty; optional.
        stack: History stack, for the uncertainty when ``theta_cov`` is not given; optional.
    """
    p2, G2 = float(theta_hat[I_P2]), float(theta_hat[I_G2])
    reason = _eq17_guard(p2, G2, constants)
    if reason:
        return _fail("eq17", reason)
    g2 = constants.g**2
    kg = G2 * G2 / (p2 * g2) - constants.m_ex
    J = np.zeros(N_THETA)
    J[I_P2] = -G2 * G2 / (p2 * p2 * g2)
    J[I_G2] = 2 * G2 / (p2 * g2)
    std = _std(J, _cov_for(theta_cov, stack, constants))
    return MassEstimate("eq17", kg, std, True, details={"a2_m": constants.g * p2 / G2})


def eq17_p3(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
    *,
    stack: StackData | None = None,
) -> MassEstimate:
    """eq. (17) with h2 = p̂3 / a1: m̂_reg = p̂3² / (a1² p̂2) − m_ex (point-mass drum; no g)."""
    p2, p3, a1 = float(theta_hat[I_P2]), float(theta_hat[I_P3]), constants.a1
    if not (math.isfinite(p2) and math.isfinite(p3)):
        return _fail("eq17_p3", "θ̂ is not finite")
    if p2 <= 0 or p3 <= 0:
        return _fail(
            "eq17_p3",
            f"p̂2 = {p2:.3g} and p̂3 = {p3:.3g} kg·m² must both be > 0 (not yet converged)",
        )
    a2 = a1 * p2 / p3
    if a2 < A2_MIN_FRACTION * a1 or a2 > A2_MAX_FRACTION * a1:
        return _fail("eq17_p3", f"implied a2 = a1 p̂2/p̂3 = {a2:.3g} m is not physical")
    kg = p3 * p3 / (a1 * a1 * p2) - constants.m_ex
    J = np.zeros(N_THETA)
    J[I_P2] = -p3 * p3 / (a1 * a1 * p2 * p2)
    J[I_P3] = 2 * p3 / (a1 * a1 * p2)
    std = _std(J, _cov_for(theta_cov, stack, constants))
    return MassEstimate("eq17_p3", kg, std, True, details={"a2_m": a2})


def point_regolith(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
    *,
    stack: StackData | None = None,
) -> MassEstimate:
    """Known empty drum + point-mass regolith: m_reg = (Ĝ2/g − h_ex)² / (p̂2 − I_ex).

    h_ex = ``drum_first_moment``, I_ex = ``drum_inertia``. Exact when the regolith is a point
    mass (the shipped URDF, whichever the drum); a lump of radius of gyration k about its own
    centre at a_reg from the axis reads low by the factor a_reg² / (a_reg² + k²).
    """
    name = "point_regolith"
    p2, G2, g = float(theta_hat[I_P2]), float(theta_hat[I_G2]), constants.g
    if not (math.isfinite(p2) and math.isfinite(G2)):
        return _fail(name, "θ̂ is not finite")
    h_reg = G2 / g - constants.drum_first_moment
    I_reg = p2 - constants.drum_inertia
    if I_reg <= 0:
        return _fail(
            name,
            f"p̂2 − I_ex = {I_reg:.3g} kg·m² is not positive: no regolith inertia seen "
            "(not yet converged, or no regolith)",
        )
    kg = h_reg * h_reg / I_reg
    a_reg = I_reg / h_reg if h_reg != 0 else math.inf
    if h_reg <= 0 or a_reg > A2_MAX_FRACTION * constants.a1:
        return _fail(name, f"regolith first moment Ĝ2/g − h_ex = {h_reg:.3g} kg·m is not > 0")
    J = np.zeros(N_THETA)
    J[I_P2] = -kg / I_reg
    J[I_G2] = 2 * h_reg / (g * I_reg)
    std = _std(J, _cov_for(theta_cov, stack, constants))
    return MassEstimate(name, kg, std, True, details={"a_reg_m": a_reg})


def g1(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
    *,
    stack: StackData | None = None,
) -> MassEstimate:
    """From G1 = g (m1_lc1 + m2 a1): m̂_reg = (Ĝ1 / g − m1_lc1) / a1 − m_ex (any drum)."""
    G1 = float(theta_hat[I_G1])
    c = constants
    m2 = (G1 / c.g - c.m1_lc1) / c.a1
    bad = _m2_guard("g1", m2, c)
    if bad is not None:
        return bad
    J = np.zeros(N_THETA)
    J[I_G1] = 1.0 / (c.g * c.a1)
    std = _std(J, _cov_for(theta_cov, stack, c))
    return MassEstimate("g1", m2 - c.m_ex, std, True)


def inertia(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
    *,
    stack: StackData | None = None,
) -> MassEstimate:
    """From p1 − p2 = I1 + m2 a1²: m̂_reg = (p̂1 − p̂2 − I1) / a1² − m_ex (any drum; no g)."""
    c = constants
    m2 = (float(theta_hat[I_P1]) - float(theta_hat[I_P2]) - c.I1) / (c.a1 * c.a1)
    bad = _m2_guard("inertia", m2, c)
    if bad is not None:
        return bad
    J = np.zeros(N_THETA)
    J[I_P1], J[I_P2] = 1.0 / c.a1**2, -1.0 / c.a1**2
    std = _std(J, _cov_for(theta_cov, stack, c))
    return MassEstimate("inertia", m2 - c.m_ex, std, True)


def _physical(
    name: str,
    theta_hat: np.ndarray | None,
    constants: KnownConstants,
    theta_cov: np.ndarray | None,
    stack: StackData | None,
    use_extra: bool,
) -> MassEstimate:
    st = stack
    if st is not None:
        if not use_extra:
            st = st.theta_block()
        fit, st = _fit_separable(st, constants)
        if fit is None:
            return _fail(
                name,
                "the history stack does not yet excite the physical parameters "
                f"({st.points} points; singular normal matrix)",
            )
        m2 = float(fit.phi[0])
        std = math.sqrt(fit.cov[0, 0]) if math.isfinite(fit.cov[0, 0]) else math.nan
        details = {
            "m2_kg": m2,
            "h2_kg_m": float(fit.phi[1]),
            "I2_kg_m2": float(fit.phi[2]),
            "a2_m": float(fit.phi[1] / m2) if m2 != 0 else math.nan,
            "rcond": fit.rcond,
        }
        for i, n in enumerate(fit.extra):
            details[n] = float(fit.nuisance[i])
        details["nuisance_columns"] = float(len(fit.extra))
        bad = _m2_guard(name, m2, constants)
        if bad is not None:
            return bad
        return MassEstimate(name, m2 - constants.m_ex, std, True, details=details)
    if theta_hat is None:
        return _fail(name, "needs θ̂ or a history stack")
    th = np.asarray(theta_hat, dtype=float)
    if not np.all(np.isfinite(th)):
        return _fail(name, "θ̂ is not finite")
    if theta_cov is not None:
        cov = np.asarray(theta_cov, dtype=float)
        W = np.linalg.pinv(cov)
        phi, H_inv = _project(th, constants, W)
        std = math.sqrt(max(float(H_inv[0, 0]), 0.0)) if np.isfinite(H_inv[0, 0]) else math.nan
    else:
        phi, _ = _project(th, constants, np.eye(N_THETA))
        std = math.nan
    m2 = float(phi[0])
    bad = _m2_guard(name, m2, constants)
    if bad is not None:
        return bad
    return MassEstimate(name, m2 - constants.m_ex, std, True, details={"m2_kg": m2})


def physical(
    theta_hat: np.ndarray | None,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
    *,
    stack: StackData | None = None,
) -> MassEstimate:
    """The physically constrained least squares on the history stack (see the module doc).

    With a stack: φ* from S, b (nuisance columns such as torque offsets estimated too; they
    appear in ``details``); std from the constraint violation. Without: θ̂ projected onto the
    physical θ in the metric θ_cov⁻¹ (identity if no covariance).
    """
    return _physical("physical", theta_hat, constants, theta_cov, stack, use_extra=True)


def physical_nooffset(
    theta_hat: np.ndarray | None,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
    *,
    stack: StackData | None = None,
) -> MassEstimate:
    """:func:`physical` on the stack's θ columns only (nuisance columns ignored)."""
    return _physical("physical_nooffset", theta_hat, constants, theta_cov, stack, use_extra=False)


class Estimator(Protocol):
    """A mass estimator: θ̂ (and optionally its covariance and the history stack) → m̂_reg."""

    def __call__(
        self,
        theta_hat: np.ndarray,
        constants: KnownConstants,
        theta_cov: np.ndarray | None = None,
        *,
        stack: StackData | None = None,
    ) -> MassEstimate: ...


ESTIMATORS: dict[str, Estimator] = {
    "eq17": eq17,
    "eq17_p3": eq17_p3,
    "point_regolith": point_regolith,
    "g1": g1,
    "inertia": inertia,
    "physical": physical,
    "physical_nooffset": physical_nooffset,
}
"""Every mass estimator by name: f(theta_hat, constants, theta_cov=None, *, stack=None)."""

DEFAULT_ESTIMATOR = "physical"
"""The estimator whose value is reported as m̂_reg (evidence: module docstring)."""


def estimate_all(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
    *,
    stack: StackData | None = None,
) -> dict[str, MassEstimate]:
    """Every estimator of :data:`ESTIMATORS` on one θ̂ (and, optionally, the history stack).

    Args:
        theta_hat: θ̂, shape (9,).
        constants: The known constants.
        theta_cov: Covariance of θ̂; if omitted and a stack is given, s² S⁻¹ is used.
        stack: The history stack (e.g. :meth:`HistoryStack.snapshot`, or a rebuilt one).
    """
    st = stack
    cov = theta_cov
    if cov is None and st is not None:
        cov = theta_covariance(st, constants)
    return {
        name: f(theta_hat, constants, None if name.startswith("physical") else cov, stack=st)
        for name, f in ESTIMATORS.items()
    }


def eq17_series(theta_hat: np.ndarray, constants: KnownConstants) -> np.ndarray:
    """eq. (17) along a history θ̂(t) of shape (n, 9) [kg]; NaN where not identifiable."""
    th = np.asarray(theta_hat, dtype=float)
    p2, G2 = th[:, I_P2], th[:, I_G2]
    with np.errstate(divide="ignore", invalid="ignore"):
        a2 = constants.g * p2 / G2
        m = G2 * G2 / (p2 * constants.g**2) - constants.m_ex
    ok = (
        (p2 > 0)
        & (G2 > 0)
        & (a2 >= A2_MIN_FRACTION * constants.a1)
        & (a2 <= A2_MAX_FRACTION * constants.a1)
        & np.isfinite(m)
    )
    return np.where(ok, m, np.nan)


def series(
    name: str,
    theta_hat_history: np.ndarray | Sequence[Sequence[float]],
    constants: KnownConstants,
    *,
    stack: StackData | None = None,
) -> np.ndarray:
    """One estimator along a history θ̂(t) of shape (n, 9) → m̂_reg(t) [kg], NaN where not
    identifiable (for plotting).

    The ``physical`` estimators have no stack at each instant: they project each θ̂(t) in the
    metric of ``stack`` (its S, e.g. the final one) if given, else in the identity metric.

    Raises:
        KeyError: unknown estimator name.
    """
    if name not in ESTIMATORS:
        raise KeyError(f"unknown estimator {name!r}; one of {sorted(ESTIMATORS)}")
    th = np.asarray(theta_hat_history, dtype=float)
    if th.ndim != 2 or th.shape[1] != N_THETA:
        raise ValueError(f"theta_hat_history must have shape (n, 9), got {th.shape}")
    if name == "eq17":
        return eq17_series(th, constants)
    if name.startswith("physical"):
        st = stack
        W = st.theta_block().S if st is not None else np.eye(N_THETA)
        A, c = physical_map(constants)
        H = A.T @ W @ A
        _, H_inv, _ = _spd_solve(H, np.zeros(N_PHYSICAL))
        if not np.all(np.isfinite(H_inv)):
            return np.full(th.shape[0], np.nan)
        P = H_inv @ A.T @ W  # (7, 9)
        m2 = (th - c) @ P[0]
        ok = np.isfinite(m2) & (m2 > 0)
        return np.where(ok, m2 - constants.m_ex, np.nan)
    f = ESTIMATORS[name]
    out = np.empty(th.shape[0])
    for i, row in enumerate(th):
        est = f(row, constants)
        out[i] = est.kg if est.identifiable else math.nan
    return out
