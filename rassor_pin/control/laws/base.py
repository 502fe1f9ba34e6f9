"""The protocol of an online update law: what it reads each control period and what it writes."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from .. import _icl_kernels as _k
from ..icl import ICLEstimator

__all__ = ["TORQUE_STD_NM", "UpdateLaw"]

TORQUE_STD_NM = 0.01
"""The white torque noise the statistical laws assume [N·m] (the standard sensor's); a window
of n periods then has σ_𝒯² = n (h σ)² (:attr:`UpdateLaw.window_var`)."""


class UpdateLaw(ABC):
    """A law for θ̂ run after each control step on the ICL estimator's data.

    The controller's compiled step pushes the sample into the integral window and offers the
    window to the history stack as for ICL; then :meth:`step` reads the point offered (its
    rows masked as the stack's policy says), the stack's sums and the tracking gradient
    Y2ᵀ r, and writes its θ̂ into the estimator's θ̂, which the next period's torque uses.

    Args:
        estimator: The controller's ICL estimator (window, stack, θ̂).
        gamma: Γ (p×p) of the gains: the law's initial gain or covariance.
    """

    def __init__(self, estimator: ICLEstimator, gamma: np.ndarray) -> None:
        self.estimator = estimator
        self.h = estimator.dt
        self.theta = estimator.theta_hat.copy()
        nj, npar = estimator.ws.shape
        self._Y = estimator.ws.view("candY", nj, npar)
        self._T = estimator.ws.view("candT", nj)
        self.gamma = np.asarray(gamma, dtype=float)
        self.window_var = estimator.window.n * (TORQUE_STD_NM * self.h) ** 2

    @property
    def added(self) -> bool:
        """Whether this period offered a window the stack took."""
        return bool(self.estimator.ws.i[_k.H_ADDED])

    def step(self, gradient: np.ndarray) -> None:
        """One control period: update θ̂ from this period's data; write it to the estimator."""
        self.update(self._Y, self._T, gradient)
        self.estimator.theta_hat[...] = self.estimate()

    @abstractmethod
    def update(self, calY: np.ndarray, calT: np.ndarray, gradient: np.ndarray) -> None:
        """Advance the law over one period (𝒴, 𝒯: this period's point, valid if
        :attr:`added`; gradient: Y2ᵀ r)."""

    def estimate(self) -> np.ndarray:
        """θ̂ now."""
        return self.theta
