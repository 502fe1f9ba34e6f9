"""Integral concurrent learning (paper §III): the integral window, the history stack and the
update law (26).

* :class:`IntegralWindow` turns samples into (𝒴, 𝒯) over the last Δt (eqs 19–25) without
  q̈: 𝒴(t) = Y3(q(t), q̇(t), q(t − Δt), q̇(t − Δt)) + ∫ Y4 dσ, 𝒯(t) = ∫ τ dσ.
* :class:`HistoryStack` accumulates Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ under a
  :class:`StackPolicy`, and watches λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ}.
* :class:`ICLEstimator` integrates θ̂̇ = Γ Y2ᵀ r + k_icl Γ Σ 𝒴ᵢᵀ(𝒯ᵢ − 𝒴ᵢ θ̂) (eq. 26) with
  the linear ICL term implicit (backward Euler), so it is stable for any stack size, data
  rate and duration: as data accumulates k_icl Γ Σ grows without bound and an explicit step
  h would diverge once h·k_icl·λ_max(Γ Σ) > 2.

Quadrature: τ is held constant over each control period (zero-order hold), so
∫ τ = h Σ τ_j is exact. Y4 is integrated by the trapezoidal rule, except the Coulomb columns
sgn(q̇), which are integrated exactly for a q̇ linear between samples (a sign change inside a
period is located, instead of being averaged to 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .theta import N_THETA

__all__ = [
    "POLICIES",
    "HistoryStack",
    "ICLEstimator",
    "IntegralWindow",
    "StackPolicy",
    "lambda_min",
]

POLICIES = ("paper", "cumulative")
"""Names of the history-stack policies, see :class:`StackPolicy`."""


def lambda_min(S: np.ndarray) -> float:
    """Smallest eigenvalue of a symmetric matrix."""
    return float(np.linalg.eigvalsh(S)[0])


class IntegralWindow:
    """The moving integral window of length Δt over fixed-rate samples (eqs 19–25).

    Args:
        window: Δt [s].
        dt: Sample period h [s]; Δt must be a whole number of periods (to 1e-9 relative).

    Raises:
        ValueError: Δt < h or not a multiple of h.
    """

    def __init__(self, window: float, dt: float) -> None:
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"sample period dt = {dt!r} s must be > 0")
        n = round(window / dt)
        if n < 1 or abs(n * dt - window) > 1e-9 * max(window, dt):
            raise ValueError(
                f"window Δt = {window!r} s must be a whole number (>= 1) of sample periods "
                f"dt = {dt!r} s; choose Δt = {max(n, 1) * dt:g} s or another rate"
            )
        self.window = float(window)
        self.dt = float(dt)
        self.n = n
        self._P = np.zeros((n + 1, 2, N_THETA))  # momentum regressors, ring of n + 1
        self._dY = np.zeros((n, 2, N_THETA))  # ∫Y4 over each interval, ring of n
        self._dT = np.zeros((n, 2))  # ∫τ over each interval
        self._sumY = np.zeros((2, N_THETA))
        self._sumT = np.zeros(2)
        self._prev_Y4: np.ndarray | None = None
        self._prev_dq: np.ndarray | None = None
        self.count = 0  # samples pushed

    @property
    def full(self) -> bool:
        """Whether Δt of data is in the window (t > Δt in eq. 19)."""
        return self.count > self.n

    def push(
        self, momentum: np.ndarray, Y4: np.ndarray, dq: np.ndarray, tau_interval: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Add the sample at t_k; returns (𝒴_k (2, 9), 𝒯_k (2,)) once the window is full.

        Args:
            momentum: Regressor of M(q_k) q̇_k, shape (2, 9).
            Y4: Y4(q_k, q̇_k), shape (2, 9).
            dq: q̇_k [rad/s] (for locating friction sign changes).
            tau_interval: Torque applied over [t_{k−1}, t_k] [N·m] (ignored for k = 0).
        """
        k = self.count
        self._P[k % (self.n + 1)] = momentum
        if self._prev_Y4 is not None and self._prev_dq is not None:
            h = self.dt
            inc = 0.5 * h * (self._prev_Y4 + Y4)
            for i in (0, 1):
                v0, v1 = self._prev_dq[i], dq[i]
                if v0 * v1 < 0.0:  # sign change inside the period: exact for linear q̇
                    f = abs(v0) / (abs(v0) + abs(v1))
                    inc[i, 7 + i] = h * (f * np.sign(v0) + (1.0 - f) * np.sign(v1))
            j = (k - 1) % self.n
            self._sumY += inc - self._dY[j]
            self._dY[j] = inc
            dT = h * np.asarray(tau_interval, dtype=float)
            self._sumT += dT - self._dT[j]
            self._dT[j] = dT
            if j == self.n - 1:  # refresh the running sums once per window (no drift)
                self._sumY = self._dY.sum(axis=0)
                self._sumT = self._dT.sum(axis=0)
        self._prev_Y4 = Y4
        self._prev_dq = np.array(dq, dtype=float)
        self.count = k + 1
        if k < self.n:
            return None
        calY = momentum - self._P[(k - self.n) % (self.n + 1)] + self._sumY
        return calY, self._sumT.copy()


@dataclass(frozen=True)
class StackPolicy:
    """How data enter the history stack.

    Attributes:
        name: ``"paper"``: a point every controller sample, each of weight 1, until
            λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ} reaches ``lambda_stop``, then frozen (paper §V).
            ``"cumulative"`` (the default): a point every sample with weight
            ``data_gain``·h [1/s · s], so Σ is a time integral whose size does not depend on
            the data rate, and the stack never freezes (more data keeps averaging noise);
            meant to run with the implicit update.
        lambda_stop: λ_min threshold (units of Σ) at which the paper policy stops adding data;
            for the cumulative policy it only marks the excitation time.
        data_gain: Weight per second of data of the cumulative policy [1/s].
    """

    name: str = "cumulative"
    lambda_stop: float = 20.0
    data_gain: float = 1000.0

    def __post_init__(self) -> None:
        if self.name not in POLICIES:
            raise ValueError(f"policy {self.name!r} is not one of {POLICIES}")
        if not (self.lambda_stop > 0 and math.isfinite(self.lambda_stop)):
            raise ValueError(f"lambda_stop = {self.lambda_stop!r} must be > 0")
        if not (self.data_gain > 0 and math.isfinite(self.data_gain)):
            raise ValueError(f"data_gain = {self.data_gain!r} 1/s must be > 0")


class HistoryStack:
    """Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ over the selected data points (eq. 26).

    Args:
        policy: Which points enter, with which weight.
        dt: Sample period h [s].
    """

    def __init__(self, policy: StackPolicy, dt: float) -> None:
        self.policy = policy
        self.dt = dt
        self.weight = 1.0 if policy.name == "paper" else policy.data_gain * dt
        self.S = np.zeros((N_THETA, N_THETA))
        self.b = np.zeros(N_THETA)
        self.points = 0
        self.frozen = False
        self.excitation_time: float | None = None
        self._shift = np.eye(N_THETA) * policy.lambda_stop

    def add(self, calY: np.ndarray, calT: np.ndarray, t: float) -> bool:
        """Offer the point (𝒴, 𝒯) taken at time t [s]; returns whether it was added."""
        if self.frozen:
            return False
        w = self.weight
        self.S += w * (calY.T @ calY)
        self.b += w * (calY.T @ calT)
        self.points += 1
        if self.excitation_time is None and self._reached():
            self.excitation_time = t
            if self.policy.name == "paper":
                self.frozen = True
        return True

    def _reached(self) -> bool:
        """λ_min(S) >= lambda_stop, tested by a Cholesky factorization of S − λ_stop I."""
        try:
            np.linalg.cholesky(self.S - self._shift)
        except np.linalg.LinAlgError:
            return False
        return True

    def lambda_min(self) -> float:
        """λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ}."""
        return lambda_min(self.S)

    def residual(self, theta: np.ndarray) -> np.ndarray:
        """Σ wᵢ 𝒴ᵢᵀ(𝒯ᵢ − 𝒴ᵢ θ) = b − S θ (the ICL term of eq. 26 before k_icl Γ)."""
        return self.b - self.S @ theta


class ICLEstimator:
    """θ̂ under the update law (26), one control period at a time.

    Args:
        gamma: Γ, positive definite, shape (9, 9).
        k_icl: k_icl > 0.
        window: Δt [s].
        dt: Control period h [s].
        policy: History-stack policy.
        theta0: θ̂(0), shape (9,).
        implicit: Integrate the ICL term implicitly (default). ``False`` gives explicit
            (forward) Euler, kept for comparison: it diverges once the stack is large.
    """

    def __init__(
        self,
        gamma: np.ndarray,
        k_icl: float,
        window: float,
        dt: float,
        policy: StackPolicy,
        theta0: np.ndarray,
        implicit: bool = True,
    ) -> None:
        self.gamma = np.asarray(gamma, dtype=float)
        self.k_icl = float(k_icl)
        self.dt = float(dt)
        self.window = IntegralWindow(window, dt)
        self.stack = HistoryStack(policy, dt)
        self.theta_hat = np.array(theta0, dtype=float)
        self.implicit = implicit
        self._hG = self.dt * self.gamma
        self._hkG = self.dt * self.k_icl * self.gamma
        self._eye = np.eye(N_THETA)
        self._A_inv: np.ndarray | None = None  # cached (I + h k Γ S)⁻¹ while S is frozen

    def update(
        self,
        t: float,
        momentum: np.ndarray,
        Y4: np.ndarray,
        dq: np.ndarray,
        tau_interval: np.ndarray,
        gradient: np.ndarray,
    ) -> np.ndarray:
        """Add the sample at t [s] and advance θ̂ over one period; returns θ̂(t + h).

        Args:
            t: Sample time [s].
            momentum: M(q) q̇ regressor at t, shape (2, 9).
            Y4: Y4(q, q̇) at t, shape (2, 9).
            dq: Measured q̇ at t [rad/s].
            tau_interval: Torque applied over the previous period [N·m].
            gradient: Y2ᵀ r at t, shape (9,) (the tracking-error term of eq. 26).
        """
        data = self.window.push(momentum, Y4, dq, tau_interval)
        changed = False
        if data is not None:
            changed = self.stack.add(data[0], data[1], t)
        S, b = self.stack.S, self.stack.b
        th = self.theta_hat
        if self.implicit:
            rhs = th + self._hG @ gradient + self._hkG @ b
            if changed or self._A_inv is None:
                if changed and not self.stack.frozen:
                    self._A_inv = None
                    th_new = np.linalg.solve(self._eye + self._hkG @ S, rhs)
                else:
                    self._A_inv = np.linalg.inv(self._eye + self._hkG @ S)
                    th_new = self._A_inv @ rhs
            else:
                th_new = self._A_inv @ rhs
        else:
            th_new = th + self._hG @ gradient + self._hkG @ (b - S @ th)
        self.theta_hat = th_new
        return th_new
