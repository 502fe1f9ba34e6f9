"""Recursive least squares with exponential forgetting on the ICL windows.

Each period's window (𝒴, 𝒯) (its rows masked as the stack's policy says) updates
θ̂ ← θ̂ + K (𝒯 − 𝒴 θ̂), K = P 𝒴ᵀ (λ σ_𝒯² I + 𝒴 P 𝒴ᵀ)⁻¹, P ← (P − K 𝒴 P) / λ: the
minimizer of Σ λ^{k−i} ‖𝒯_i − 𝒴_i θ‖² / σ_𝒯² + λ^k ‖θ − θ̂(0)‖²_{P(0)⁻¹}, with P(0) = Γ and
σ_𝒯² the window's torque noise (``UpdateLaw.window_var``). Forgetting λ = e^{−h/T} lets θ̂
follow a payload that changes (memory :data:`MEMORY_S`).
"""

from __future__ import annotations

import math

import numpy as np

from .base import UpdateLaw

__all__ = ["MEMORY_S", "RLSLaw"]

MEMORY_S = 20.0
"""Forgetting time T [s]: a window older than this weighs e⁻¹; long enough to average the
torque noise over several periods of the paper's slowest motion (21 s), short enough to
follow a dig within a haul."""


class RLSLaw(UpdateLaw):
    """RLS with forgetting (module doc)."""

    def __init__(self, estimator, gamma) -> None:  # type: ignore[no-untyped-def]
        super().__init__(estimator, gamma)
        self.P = self.gamma.copy()
        self.lam = math.exp(-self.h / MEMORY_S)

    def update(self, calY: np.ndarray, calT: np.ndarray, gradient: np.ndarray) -> None:
        if not self.added:
            return
        PY = self.P @ calY.T
        R = self.lam * self.window_var * np.eye(calY.shape[0])
        K = np.linalg.solve(R + calY @ PY, PY.T).T
        self.theta = self.theta + K @ (calT - calY @ self.theta)
        P = (self.P - K @ PY.T) / self.lam
        self.P = 0.5 * (P + P.T)
