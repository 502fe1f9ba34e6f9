"""A Kalman filter on θ as a random walk, measured through the ICL windows (filterpy).

State θ (p), θ_{k+1} = θ_k + q_k with Cov q = h σ_rw² I (a parameter that may drift: a
payload dug or dumped); measurement 𝒯_k = 𝒴_k θ + v_k with Cov v = σ_𝒯² I, σ_𝒯 the torque
noise over one window (:data:`~rassor_pin.control.laws.base.TORQUE_STD_NM`). P(0) = Γ.
"""

from __future__ import annotations

import numpy as np

from .base import UpdateLaw

__all__ = ["RANDOM_WALK", "KalmanLaw"]

RANDOM_WALK = 1e-3
"""σ_rw of each parameter [θ units/√s]: over a 20 s haul it allows ~5e-3 of drift, the size
of the paper's θ errors once converged, so the filter's memory is of the order of RLS's
(:data:`rassor_pin.control.laws.rls.MEMORY_S`) while a dig (G2 up by ~0.5 N·m) is followed."""


class KalmanLaw(UpdateLaw):
    """filterpy's KalmanFilter on θ (module doc)."""

    def __init__(self, estimator, gamma) -> None:  # type: ignore[no-untyped-def]
        from filterpy.kalman import KalmanFilter

        super().__init__(estimator, gamma)
        nj, npar = estimator.ws.shape
        kf = KalmanFilter(dim_x=npar, dim_z=nj)
        kf.x = self.theta.copy()
        kf.P = self.gamma.copy()
        kf.F = np.eye(npar)
        kf.Q = self.h * RANDOM_WALK**2 * np.eye(npar)
        kf.R = self.window_var * np.eye(nj)
        self.kf = kf

    def update(self, calY: np.ndarray, calT: np.ndarray, gradient: np.ndarray) -> None:
        self.kf.predict()
        if self.added:
            self.kf.update(calT.copy(), H=calY.copy())
        self.theta = self.kf.x.reshape(-1)
