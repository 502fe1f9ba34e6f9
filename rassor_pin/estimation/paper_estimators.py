"""The paper's mass estimators from θ̂ (eq. 17 and its closed-form alternatives), for a robot
of the paper's structure in its θ.

θ = [p1, p2, p3, G1, G2, f_v1, f_v2, f_s1, f_s2] of a real arm + drum (any rigid bodies whose
centres of mass lie on the arm's line, see :mod:`rassor_pin.model.loading`) is

* p1 = I1 + I2 + m2 a1²,  p2 = I2,  p3 = a1 h2,  G1 = g (m1_lc1 + m2 a1),  G2 = g h2,

with I1 the arm's inertia about joint 1, m1_lc1 its first moment, I2 and h2 = m2 a2 the inertia
about the drum axis and the first moment of drum + regolith, m2 = m_ex + m_reg. The paper's
point masses make I1 = m1 a1², m1_lc1 = m1 a1, I2 = m2 a2². The estimators of
:data:`PAPER_ESTIMATORS`:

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

The default estimator of every robot is ``physical`` (:mod:`rassor_pin.estimation.physical`,
the constrained least squares on the history stack). The closed forms here propagate a θ̂
covariance (``theta_cov``, e.g. :func:`theta_covariance`) to first order.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from ..control.icl import StackData
from ..params import I_G1, I_G2, I_P1, I_P2, I_P3, N_THETA, KnownConstants
from .payload_model import PayloadModel
from .physical import MassEstimate, fit_separable, not_identifiable, spd_solve

__all__ = [
    "PAPER_ESTIMATORS",
    "Estimator",
    "eq17",
    "eq17_p3",
    "eq17_series",
    "g1",
    "inertia",
    "point_regolith",
    "theta_covariance",
]

A2_MIN_FRACTION = 1e-3
"""eq. (17) is flagged not identifiable while the implied a2 = g p̂2 / Ĝ2 is below this
fraction of a1 (p̂2 → 0: the pole of eq. 17)."""
A2_MAX_FRACTION = 10.0
"""... or above this multiple of a1 (a drum centre of mass far outside the robot)."""
# --- estimators ------------------------------------------------------------------------------


def _fail(name: str, reason: str) -> MassEstimate:
    return not_identifiable(name, reason)


def theta_covariance(model: PayloadModel, stack: StackData | None) -> np.ndarray | None:
    """Cov(θ̂_LS) of the stack (θ block, nuisance columns marginalized): the sandwich
    S⁻¹ (Σ Λ_i Ω_i) S⁻¹ with the physical fit's noise levels when the stack carries its noise
    data (:mod:`rassor_pin.estimation.crb`), else s² S⁻¹ with the fit's scale; ``None`` when
    the stack is missing or singular."""
    if stack is None:
        return None
    fit, st = fit_separable(model, stack)
    if fit is None:
        return None
    _, S_inv, rcond = spd_solve(st.S, np.zeros(st.S.shape[0]))
    if rcond <= 0:
        return None
    if fit.meat is not None:
        return (S_inv @ fit.meat @ S_inv)[:N_THETA, :N_THETA]
    return fit.s2 * S_inv[:N_THETA, :N_THETA] if math.isfinite(fit.s2) else None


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


def eq17(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
) -> MassEstimate:
    """Paper eq. (17): m̂_reg = Ĝ2² / (p̂2 g²) − m_ex.

    Args:
        theta_hat: θ̂, shape (9,).
        constants: Known g [m/s²] and m_ex [kg].
        theta_cov: Covariance of θ̂ (9×9), for a first-order uncertainty; optional.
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
    std = _std(J, theta_cov)
    return MassEstimate("eq17", kg, std, True, details={"a2_m": constants.g * p2 / G2})


def eq17_p3(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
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
    std = _std(J, theta_cov)
    return MassEstimate("eq17_p3", kg, std, True, details={"a2_m": a2})


def point_regolith(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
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
    std = _std(J, theta_cov)
    return MassEstimate(name, kg, std, True, details={"a_reg_m": a_reg})


def g1(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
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
    std = _std(J, theta_cov)
    return MassEstimate("g1", m2 - c.m_ex, std, True)


def inertia(
    theta_hat: np.ndarray,
    constants: KnownConstants,
    theta_cov: np.ndarray | None = None,
) -> MassEstimate:
    """From p1 − p2 = I1 + m2 a1²: m̂_reg = (p̂1 − p̂2 − I1) / a1² − m_ex (any drum; no g)."""
    c = constants
    m2 = (float(theta_hat[I_P1]) - float(theta_hat[I_P2]) - c.I1) / (c.a1 * c.a1)
    bad = _m2_guard("inertia", m2, c)
    if bad is not None:
        return bad
    J = np.zeros(N_THETA)
    J[I_P1], J[I_P2] = 1.0 / c.a1**2, -1.0 / c.a1**2
    std = _std(J, theta_cov)
    return MassEstimate("inertia", m2 - c.m_ex, std, True)


class Estimator(Protocol):
    """A closed-form mass estimator: θ̂ (and optionally its covariance) → m̂_reg."""

    def __call__(
        self, theta_hat: np.ndarray, constants: KnownConstants, theta_cov: np.ndarray | None = None
    ) -> MassEstimate: ...


PAPER_ESTIMATORS: dict[str, Estimator] = {
    "eq17": eq17,
    "eq17_p3": eq17_p3,
    "point_regolith": point_regolith,
    "g1": g1,
    "inertia": inertia,
}
"""The paper's closed-form estimators by name: f(theta_hat, constants, theta_cov=None)."""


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
