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
from scipy.linalg import lapack

from .theta import N_THETA

_dpotrf = lapack.dpotrf
_dpotrs = lapack.dpotrs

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
        self._cross = np.zeros(n, dtype=bool)  # a q̇ sign change inside each interval
        self.reversals = 0  # intervals in the window with a sign change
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
            crossed = False
            for i in (0, 1):
                v0, v1 = float(self._prev_dq[i]), float(dq[i])
                if (v0 < 0.0 < v1) or (v1 < 0.0 < v0) or ((v0 == 0.0) != (v1 == 0.0)):
                    # sign change (or start/stop) inside the period: exact for linear q̇
                    f = abs(v0) / (abs(v0) + abs(v1))
                    inc[i, 7 + i] = h * (
                        f * math.copysign(1.0, v0) * (v0 != 0.0)
                        + (1.0 - f) * math.copysign(1.0, v1) * (v1 != 0.0)
                    )
                    crossed = True
            j = (k - 1) % self.n
            self.reversals += int(crossed) - int(self._cross[j])
            self._cross[j] = crossed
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
        skip_reversals: Leave out windows in which a joint's velocity changes sign. Near
            q̇ = 0 Coulomb friction is set-valued (stiction, or chattering of the sgn(q̇)
            feed-forward), so samples cannot integrate it: such windows carry errors that a
            cumulative stack would keep forever. ``None``: on for ``"cumulative"``, off for
            ``"paper"`` (which takes every sample).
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
    data_gain: float = 1e5
    skip_reversals: bool | None = None

    @property
    def skips_reversals(self) -> bool:
        """Whether windows containing a velocity reversal are left out."""
        if self.skip_reversals is None:
            return self.name != "paper"
        return self.skip_reversals

    def __post_init__(self) -> None:
        if self.name not in POLICIES:
            raise ValueError(f"policy {self.name!r} is not one of {POLICIES}")
        if not (self.lambda_stop > 0 and math.isfinite(self.lambda_stop)):
            raise ValueError(f"lambda_stop = {self.lambda_stop!r} must be > 0")
        if not (self.data_gain > 0 and math.isfinite(self.data_gain)):
            raise ValueError(f"data_gain = {self.data_gain!r} 1/s must be > 0")


class HistoryStack:
    """Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ over the selected data points (eq. 26).

    Every point of a policy has the same weight w, so the unweighted sums are kept and
    scaled on demand.

    Args:
        policy: Which points enter, with which weight.
        dt: Sample period h [s].
    """

    def __init__(self, policy: StackPolicy, dt: float) -> None:
        self.policy = policy
        self.dt = dt
        self.weight = 1.0 if policy.name == "paper" else policy.data_gain * dt
        self.S_raw = np.zeros((N_THETA, N_THETA))
        self.b_raw = np.zeros(N_THETA)
        self.c_raw = 0.0  # Σ 𝒯ᵢᵀ𝒯ᵢ (for residuals)
        self.points = 0
        self.frozen = False
        self.excitation_time: float | None = None
        self._stop_raw = policy.lambda_stop / self.weight
        self._shift = np.eye(N_THETA) * self._stop_raw

    @property
    def S(self) -> np.ndarray:
        """Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ, shape (9, 9)."""
        return self.weight * self.S_raw

    @property
    def b(self) -> np.ndarray:
        """Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ, shape (9,)."""
        return self.weight * self.b_raw

    def add(self, calY: np.ndarray, calT: np.ndarray, t: float) -> bool:
        """Offer the point (𝒴, 𝒯) taken at time t [s]; returns whether it was added."""
        if self.frozen:
            return False
        self.S_raw += calY.T @ calY
        self.b_raw += calT @ calY
        self.c_raw += float(calT @ calT)
        self.points += 1
        if self.excitation_time is None and self._reached():
            self.excitation_time = t
            if self.policy.name == "paper":
                self.frozen = True
        return True

    def _reached(self) -> bool:
        """λ_min(S) >= lambda_stop, by a Cholesky factorization of S − λ_stop I (after the
        necessary condition trace(S) >= 9 λ_stop)."""
        if self.S_raw.trace() < N_THETA * self._stop_raw:
            return False
        _, info = _dpotrf(self.S_raw - self._shift, lower=0, clean=0)
        return info == 0

    def lambda_min(self) -> float:
        """λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ}."""
        return self.weight * lambda_min(self.S_raw)

    @property
    def c(self) -> float:
        """Σ wᵢ 𝒯ᵢᵀ𝒯ᵢ [N²·m²·s²]."""
        return self.weight * self.c_raw

    def covariance(self, theta: np.ndarray) -> np.ndarray | None:
        """Least-squares covariance of θ from the stack's residuals at ``theta``:
        σ² (Σ 𝒴ᵢᵀ𝒴ᵢ)⁻¹ with σ² = Σ ‖𝒯ᵢ − 𝒴ᵢθ‖² / (2N − 9). Overlapping windows are
        correlated, so this is optimistic by up to the number of samples per window."""
        if self.points <= N_THETA:
            return None
        rss = self.c_raw - 2.0 * float(theta @ self.b_raw) + float(theta @ self.S_raw @ theta)
        try:
            inv = np.linalg.inv(self.S_raw)
        except np.linalg.LinAlgError:
            return None
        return max(rss, 0.0) / (2 * self.points - N_THETA) * inv

    def residual(self, theta: np.ndarray) -> np.ndarray:
        """Σ wᵢ 𝒴ᵢᵀ(𝒯ᵢ − 𝒴ᵢ θ) = b − S θ (the ICL term of eq. 26 before k_icl Γ)."""
        return self.weight * (self.b_raw - self.S_raw @ theta)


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
        self._skip_reversals = policy.skips_reversals
        # Implicit step, written symmetric positive definite for a Cholesky solve:
        # (Γ⁻¹ + h k_icl S) θ̂⁺ = Γ⁻¹ θ̂ + h (Y2ᵀ r + k_icl b).
        self._Ginv = np.linalg.inv(self.gamma)
        self._Ginv = 0.5 * (self._Ginv + self._Ginv.T)
        self._scalar_gamma = bool(np.allclose(self.gamma, self.gamma[0, 0] * np.eye(N_THETA)))
        self._g0 = float(self.gamma[0, 0])
        self._hkw = self.dt * self.k_icl * self.stack.weight
        self._factor: np.ndarray | None = None  # Cholesky factor while S is unchanged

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
        if data is not None and not (self._skip_reversals and self.window.reversals > 0):
            changed = self.stack.add(data[0], data[1], t)
        stack = self.stack
        th = self.theta_hat
        h = self.dt
        if self.implicit:
            Ginv_th = th / self._g0 if self._scalar_gamma else self._Ginv @ th
            rhs = Ginv_th + h * gradient + self._hkw * stack.b_raw
            if changed or self._factor is None:
                c, info = _dpotrf(self._Ginv + self._hkw * stack.S_raw, lower=0, clean=0)
                if info != 0:
                    raise np.linalg.LinAlgError("Γ⁻¹ + h k_icl S is not positive definite")
                self._factor = c
            th_new, _ = _dpotrs(self._factor, rhs, lower=0)
        else:
            th_new = (
                th
                + h * (self.gamma @ gradient)
                + self._hkw * (self.gamma @ (stack.b_raw - stack.S_raw @ th))
            )
        self.theta_hat = th_new
        return th_new
