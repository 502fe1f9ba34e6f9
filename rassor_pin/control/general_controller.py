"""The tracking controller (15) with the ICL law (26) for any fixed-base robot of N joints.

τ = Y2(q, q̇, q_d, q̇_d, q̈_d) θ̂_b + e + K r, with e = q_d − q, r = ė + α e, K = diag(k_i), and
θ̂_b the base parameters (:mod:`rassor_pin.dynamics.base_params`) under

    θ̂̇ = Γ Y2ᵀ r + k_icl Γ Σ 𝒴ᵢᵀ(𝒯ᵢ − 𝒴ᵢ θ̂)

from :class:`rassor_pin.control.icl.ICLEstimator` (the integral window, the history-stack
policies, the implicit update and the λ_min monitoring are the 2-joint route's, with N rows and
the base parameters as columns). The regressors come from Pinocchio
(:class:`rassor_pin.dynamics.general.GeneralRegressor`). Every array of a step is preallocated:
:meth:`GeneralICLController.step` allocates nothing of its own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..dynamics.base_params import BaseParameters
from ..dynamics.general import GeneralRegressor
from .gains_scaling import GeneralGains
from .general_trajectory import MultiCosineTrajectory
from .icl import HistoryStack, ICLEstimator

__all__ = ["GeneralICLController"]


class GeneralICLController:
    """τ = Y2 θ̂ + e + K r with θ̂ from the ICL law (26), for N joints.

    Args:
        base: The robot's base parameters (the controller's model structure).
        trajectory: Desired q_d(t) of the N joints (Pinocchio's joint order).
        gains: Gains (:func:`rassor_pin.control.gains_scaling.default_gains` for this robot).
        rate: Control rate [Hz]; the window Δt must be a whole number of periods.
        theta_hat0: θ̂(0) in base coordinates (zeros by default).
        implicit: Implicit ICL update (default) or explicit Euler (for comparison).
        tau_limit: Actuator limits [N·m or N] per joint, or ``None``: without a measured
            torque the ICL integrates the command clipped to them (the torque applied).

    Attributes (after each :meth:`step`):
        theta_hat: θ̂ for the next period (the estimator's array, updated in place).
        tau: The commanded torque (overwritten by the next step).
        e, r: Tracking and filtered errors.

    Raises:
        ValueError: a trajectory, θ̂(0) or limits of the wrong size, a bad rate.
    """

    def __init__(
        self,
        base: BaseParameters,
        trajectory: MultiCosineTrajectory,
        gains: GeneralGains,
        rate: float = 1000.0,
        theta_hat0: Sequence[float] | np.ndarray | None = None,
        implicit: bool = True,
        tau_limit: np.ndarray | None = None,
    ) -> None:
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate = {rate!r} Hz must be > 0")
        self.regressor = GeneralRegressor(base)
        n, p = self.regressor.n, self.regressor.p
        if trajectory.n != n:
            raise ValueError(
                f"the trajectory has {trajectory.n} joints, the robot {n} "
                f"({list(base.robot.joint_names)})"
            )
        theta0 = np.zeros(p) if theta_hat0 is None else np.asarray(theta_hat0, dtype=float)
        if theta0.shape != (p,) or not np.all(np.isfinite(theta0)):
            raise ValueError(f"theta_hat0 must be {p} finite numbers, got shape {theta0.shape}")
        self.base, self.trajectory, self.gains = base, trajectory, gains
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        self.n, self.p = n, p
        self._k = np.ascontiguousarray(gains.k_vector(n), dtype=float)
        self._alpha = float(gains.alpha)
        r, N = base.n_base_rigid, n
        self.estimator = ICLEstimator(
            gains.gamma_matrix(p),
            gains.k_icl,
            gains.window,
            self.dt,
            gains.policy,
            theta0,
            implicit,
            n_joints=n,
            coulomb_columns=[r + N + i for i in range(n)],
        )
        self.theta_hat = self.estimator.theta_hat
        self.tau_limit = None if tau_limit is None else np.asarray(tau_limit, dtype=float)
        if self.tau_limit is not None and self.tau_limit.shape != (n,):
            raise ValueError(f"tau_limit must have {n} entries, got {self.tau_limit.shape}")
        self.tau, self.e, self.r = np.zeros(n), np.zeros(n), np.zeros(n)
        self._de, self._applied = np.zeros(n), np.zeros(n)
        self._Y2, self._mom, self._Y4 = (np.zeros((n, p)) for _ in range(3))
        self._grad = np.zeros(p)

    @property
    def stack(self) -> HistoryStack:
        """The history stack (Σ 𝒴ᵢᵀ𝒴ᵢ, λ_min, excitation time)."""
        return self.estimator.stack

    @property
    def Y2(self) -> np.ndarray:
        """Y2 of the last step, shape (N, p) (a copy)."""
        return self._Y2.copy()

    def step(
        self, t: float, q: np.ndarray, dq: np.ndarray, tau_measured: np.ndarray | None = None
    ) -> np.ndarray:
        """One control period: measurements at t [s] in, torque for [t, t + h) out.

        Args:
            t: Time [s].
            q: Measured joint positions (Pinocchio's order) [rad or m], contiguous float64.
            dq: Measured joint rates [rad/s or m/s], contiguous float64.
            tau_measured: Torque actually applied over the previous period; defaults to the
                previous command (clipped to ``tau_limit``).

        Returns:
            τ, shape (N,): the controller's own array, overwritten by the next step.
        """
        reg = self.regressor
        qd, dqd, ddqd = self.trajectory(t)
        np.subtract(qd, q, out=self.e)
        np.subtract(dqd, dq, out=self._de)
        np.multiply(self.e, self._alpha, out=self.r)
        self.r += self._de
        reg.Y2(q, dq, qd, dqd, ddqd, self._alpha, out=self._Y2)
        reg.momentum(q, dq, out=self._mom)
        reg.Y4(q, dq, out=self._Y4)
        np.dot(self.r, self._Y2, out=self._grad)
        applied = self._applied if tau_measured is None else tau_measured
        np.dot(self._Y2, self.theta_hat, out=self.tau)  # τ uses θ̂(t), before the update
        self.tau += self.e
        np.multiply(self._k, self.r, out=self._de)
        self.tau += self._de
        self.estimator.update(t, self._mom, self._Y4, dq, applied, self._grad)
        if self.tau_limit is not None:
            np.clip(self.tau, -self.tau_limit, self.tau_limit, out=self._applied)
        else:
            self._applied[:] = self.tau
        return self.tau
