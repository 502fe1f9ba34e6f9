"""The tracking controller (15) with the ICL estimator (26), as one discrete-time object.

A real control loop calls :meth:`ICLController.step` once per period with what the robot
measures (time, joint angles, joint rates and, optionally, the torque actually applied over
the last period) and applies the torque it returns.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..dynamics.regressor import Regressor
from ..params import N_THETA
from . import _controller_kernels as _k
from .icl import ICLEstimator, StackPolicy
from .trajectory import CosineTrajectory

__all__ = ["Gains", "ICLController"]


@dataclass(frozen=True)
class Gains:
    """Controller and update-law gains (paper Table 1 defaults).

    Attributes:
        k: Feedback gain k of eq. (15) [N·m·s/rad].
        alpha: α of eq. (11) [1/s].
        gamma: Γ of eq. (26): a scalar (Γ = γ I), 9 diagonal entries, or a 9×9 matrix.
        k_icl: k_icl of eq. (26).
        window: Δt of eqs (19)–(20) [s].
        policy: History-stack policy.
    """

    k: float = 50.0
    alpha: float = 1.0
    gamma: float | tuple[float, ...] | tuple[tuple[float, ...], ...] = 50.0
    k_icl: float = 0.05
    window: float = 0.2
    policy: StackPolicy = field(default_factory=StackPolicy)

    def gamma_matrix(self) -> np.ndarray:
        """Γ as a 9×9 matrix; checks it is symmetric positive definite."""
        g = np.asarray(self.gamma, dtype=float)
        if g.ndim == 0:
            G = float(g) * np.eye(N_THETA)
        elif g.shape == (N_THETA,):
            G = np.diag(g)
        elif g.shape == (N_THETA, N_THETA):
            G = g
        else:
            raise ValueError(f"gamma must be a scalar, 9 numbers or 9×9, got shape {g.shape}")
        if not np.allclose(G, G.T) or np.linalg.eigvalsh(0.5 * (G + G.T))[0] <= 0:
            raise ValueError("gamma (Γ) must be symmetric positive definite")
        return G

    def __post_init__(self) -> None:
        for name in ("k", "alpha", "k_icl", "window"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r} must be a positive number")
        self.gamma_matrix()


class ICLController:
    """τ = Y2 θ̂ + e + k r (eq. 15) with θ̂ from the ICL law (26).

    Args:
        regressor: The robot's Pinocchio regressors.
        trajectory: Desired trajectory q_d(t).
        gains: Gains and stack policy.
        rate: Control rate [Hz]; Δt must be a whole number of periods.
        theta_hat0: θ̂(0) (zeros by default).
        implicit: Implicit ICL update (default) or explicit Euler (for comparison).
        tau_limit: Torque limits [N·m] the actuators saturate at, or ``None``. When given and
            no measured torque is passed to :meth:`step`, the ICL integrates the clipped
            command (the torque actually applied).

    Attributes (after each :meth:`step`):
        theta_hat: θ̂ for the next period.
        e, r: Tracking error (10) [rad] and filtered error (11) [rad/s].
        qd: Desired angles at the last step [rad].
        tau: The commanded torque [N·m].
    """

    def __init__(
        self,
        regressor: Regressor,
        trajectory: CosineTrajectory,
        gains: Gains | None = None,
        rate: float = 1000.0,
        theta_hat0: Sequence[float] | np.ndarray | None = None,
        implicit: bool = True,
        tau_limit: np.ndarray | None = None,
    ) -> None:
        gains = gains or Gains()
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate = {rate!r} Hz must be > 0")
        self.regressor = regressor
        self.trajectory = trajectory
        self.gains = gains
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        theta0 = np.zeros(N_THETA) if theta_hat0 is None else np.asarray(theta_hat0, float)
        if theta0.shape != (N_THETA,) or not np.all(np.isfinite(theta0)):
            raise ValueError(f"theta_hat0 must be 9 finite numbers, got {theta0!r}")
        self.estimator = ICLEstimator(
            gains.gamma_matrix(), gains.k_icl, gains.window, self.dt, gains.policy, theta0, implicit
        )
        self.tau_limit = None if tau_limit is None else np.asarray(tau_limit, dtype=float)
        self._k = float(gains.k)
        self._alpha = float(gains.alpha)
        self.theta_hat = theta0.copy()
        self.tau = np.zeros(2)
        self.e = np.zeros(2)
        self.r = np.zeros(2)
        self.qd = np.zeros(2)
        self._last_applied = np.zeros(2)
        self._Y2 = np.empty((2, N_THETA))  # scratch: the regressors of the current step
        self._mom = np.empty((2, N_THETA))
        self._Y4 = np.empty((2, N_THETA))
        self._grad = np.empty(N_THETA)

    @property
    def Y2(self) -> np.ndarray:
        """Y2 of the last step (eq. 14), shape (2, 9)."""
        return self._Y2.copy()

    @property
    def stack(self):  # type: ignore[no-untyped-def]
        """The history stack (Σ 𝒴ᵢᵀ𝒴ᵢ, λ_min, excitation time)."""
        return self.estimator.stack

    def step(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        tau_measured: np.ndarray | None = None,
    ) -> np.ndarray:
        """One control period: measurements at time t in, torque for [t, t + h) out.

        Args:
            t: Time [s].
            q: Measured joint angles (paper convention) [rad].
            dq: Measured joint rates [rad/s].
            tau_measured: Torque actually applied over the previous period [N·m] (e.g. from
                motor currents); defaults to the previous command, clipped to ``tau_limit``.

        Returns:
            τ [N·m], shape (2,).
        """
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        basis = self.regressor.basis(q)
        qd, dqd, ddqd = self.trajectory(t)
        tau, e, r = np.empty(2), np.empty(2), np.empty(2)
        _k.control_terms(
            basis.inertial,
            basis.gravity,
            q,
            dq,
            qd,
            dqd,
            ddqd,
            self._alpha,
            self._k,
            self.theta_hat,
            self._Y2,
            self._mom,
            self._Y4,
            tau,
            e,
            r,
            self._grad,
        )
        applied_prev = self._last_applied if tau_measured is None else tau_measured
        self.theta_hat = self.estimator.update(t, self._mom, self._Y4, dq, applied_prev, self._grad)
        self.tau, self.e, self.r, self.qd = tau, e, r, qd
        if self.tau_limit is not None:
            self._last_applied = np.clip(tau, -self.tau_limit, self.tau_limit)
        else:
            self._last_applied = tau
        return tau
