"""DREM: dynamic regressor extension and mixing (Aranovskiy, Bobtsov, Ortega, Pyrkin, IEEE TAC
62(7), 2017), with its finite-time estimate.

Extension: the ICL history stack is a Kreisselmeier extension of the regression 𝒯 = 𝒴 θ,
S θ = b with S = Σ w 𝒴ᵀ𝒴 square. Mixing: multiplying by adj(S) gives p scalar regressions
Δ θ_i = 𝒵_i, Δ = det(S / λ_stop), 𝒵 = adj(S / λ_stop) b / λ_stop = Δ S⁻¹ b, each estimated by
the same scalar gradient law θ̂̇_i = γ Δ (𝒵_i − Δ θ̂_i) / (1 + Δ²) (normalized), integrated
implicitly. Every θ̂_i − θ_i then decays by the same factor w(t) = Π (1 + h g_k)⁻¹, so the
finite-time estimate (θ̂ − w θ̂(0)) / (1 − w) is exact (noise-free) as soon as
1 − w >= :data:`FT_MU`, that is once ∫ γ Δ²/(1 + Δ²) dt >= −ln(1 − μ): interval excitation
suffices, no persistence.
"""

from __future__ import annotations

import math

import numpy as np

from .base import UpdateLaw

__all__ = ["FT_MU", "GAMMA", "SINGULAR", "DREMLaw"]

GAMMA = 5.0
"""Adaptation gain γ of each scalar regression [1/s]: with the normalized Δ²/(1 + Δ²) ≤ 1 the
estimates converge no faster than e^{−γ t}, 0.2 s once excited (the ICL window)."""
SINGULAR = 1e-6
"""S counts as singular (Δ = 0) while its Cholesky factor's diagonal spans more than 1e6
(condition number 1e12): a rank-deficient stack's rounding, not excitation."""
FT_MU = 0.5
"""The finite-time estimate is used once 1 − w >= μ (the division by 1 − w then amplifies
noise at most 2×)."""


class DREMLaw(UpdateLaw):
    """DREM on the ICL stack (module doc)."""

    def __init__(self, estimator, gamma) -> None:  # type: ignore[no-untyped-def]
        super().__init__(estimator, gamma)
        self.theta0 = self.theta.copy()
        self.plain = self.theta.copy()
        self.w = 1.0
        self.scale = float(estimator.stack.policy.lambda_stop)

    def update(self, calY: np.ndarray, calT: np.ndarray, gradient: np.ndarray) -> None:
        st = self.estimator.stack
        S = st.S / self.scale
        try:
            L = np.linalg.cholesky(S)
        except np.linalg.LinAlgError:
            return  # not yet excited: Δ = 0, nothing moves
        d = np.diag(L)
        if d.min() <= SINGULAR * d.max():
            return  # singular to rounding: Δ = 0
        log_det = 2.0 * float(np.sum(np.log(np.diag(L))))
        d2 = math.exp(2.0 * min(log_det, 300.0))
        theta_ls = np.linalg.solve(L.T, np.linalg.solve(L, st.b / self.scale))
        g = self.h * GAMMA * d2 / (1.0 + d2)
        self.plain = (self.plain + g * theta_ls) / (1.0 + g)
        self.w /= 1.0 + g
        if 1.0 - self.w >= FT_MU:
            self.theta = (self.plain - self.w * self.theta0) / (1.0 - self.w)
        else:
            self.theta = self.plain
