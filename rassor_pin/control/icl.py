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

from ..params import N_THETA
from . import _icl_kernels as _k

__all__ = [
    "POLICIES",
    "HistoryStack",
    "ICLEstimator",
    "IntegralWindow",
    "StackPolicy",
    "lambda_min",
    "mask_reversals",
    "window_batch",
    "window_samples",
]

POLICIES = ("paper", "cumulative")
"""Names of the history-stack policies, see :class:`StackPolicy`."""


def window_samples(window: float, dt: float) -> int:
    """Periods per window, n = Δt / h.

    Raises:
        ValueError: h <= 0, or Δt not a whole number (>= 1) of periods (to 1e-9 relative).
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"sample period dt = {dt!r} s must be > 0")
    n = round(window / dt)
    if n < 1 or abs(n * dt - window) > 1e-9 * max(window, dt):
        raise ValueError(
            f"window Δt = {window!r} s must be a whole number (>= 1) of sample periods "
            f"dt = {dt!r} s; choose Δt = {max(n, 1) * dt:g} s or another rate"
        )
    return int(n)


def _f64(x: np.ndarray) -> np.ndarray:
    """x as a float64 array (no copy when it already is one)."""
    return x if type(x) is np.ndarray and x.dtype == np.float64 else np.asarray(x, float)


def lambda_min(S: np.ndarray) -> float:
    """Smallest eigenvalue of a symmetric matrix."""
    return float(np.linalg.eigvalsh(S)[0])


class IntegralWindow:
    """The moving integral window of length Δt over fixed-rate samples (eqs 19–25).

    O(1) work per sample: rings of the last n + 1 momentum regressors and of the last n
    per-period integrals of Y4 and τ, with running sums refreshed once per window.

    Args:
        window: Δt [s].
        dt: Sample period h [s]; Δt must be a whole number of periods (to 1e-9 relative).

    Raises:
        ValueError: Δt < h or not a multiple of h.
    """

    def __init__(self, window: float, dt: float) -> None:
        n = window_samples(window, dt)
        self.window = float(window)
        self.dt = float(dt)
        self.n = n
        self._P = np.zeros((n + 1, 2, N_THETA))  # momentum regressors, ring of n + 1
        self._dY = np.zeros((n, 2, N_THETA))  # ∫Y4 over each period, ring of n
        self._dT = np.zeros((n, 2))  # ∫τ over each period
        self._cross = np.zeros((n, 2), dtype=np.bool_)  # a joint's q̇ changed sign in a period
        self._sumY = np.zeros((2, N_THETA))
        self._sumT = np.zeros(2)
        self._prev_Y4 = np.zeros((2, N_THETA))
        self._prev_dq = np.zeros(2)
        self._ints = np.zeros(4, dtype=np.int64)  # count, reversals 1, has_prev, reversals 2
        self.calY = np.zeros((2, N_THETA))  # the last full window's 𝒴
        self.calT = np.zeros(2)  # ... and 𝒯

    @property
    def count(self) -> int:
        """Samples pushed."""
        return int(self._ints[0])

    @property
    def reversals(self) -> int:
        """Periods inside the current window in which a joint's q̇ changed sign, summed over
        the joints."""
        return int(self._ints[1] + self._ints[3])

    @property
    def reversals_per_joint(self) -> tuple[int, int]:
        """The same per joint."""
        return int(self._ints[1]), int(self._ints[3])

    @property
    def full(self) -> bool:
        """Whether Δt of data is in the window (t > Δt in eq. 19)."""
        return self.count > self.n

    def push_inplace(
        self, momentum: np.ndarray, Y4: np.ndarray, dq: np.ndarray, tau_interval: np.ndarray
    ) -> bool:
        """Like :meth:`push`, leaving (𝒴, 𝒯) in :attr:`calY`, :attr:`calT`; returns
        whether they hold a full window."""
        return bool(
            _k.window_push(
                self._P,
                self._dY,
                self._dT,
                self._cross,
                self._sumY,
                self._sumT,
                self._prev_Y4,
                self._prev_dq,
                self._ints,
                self.dt,
                momentum,
                Y4,
                np.asarray(dq, dtype=float),
                np.asarray(tau_interval, dtype=float),
                self.calY,
                self.calT,
            )
        )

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
        if self.push_inplace(momentum, Y4, dq, tau_interval):
            return self.calY.copy(), self.calT.copy()
        return None


def window_batch(
    momentum: np.ndarray,
    Y4: np.ndarray,
    dq: np.ndarray,
    tau_interval: np.ndarray,
    n: int,
    h: float,
    first: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorized :class:`IntegralWindow`: (𝒴, 𝒯, reversals) of every full window of a log.

    The same arithmetic as :meth:`IntegralWindow.push` (trapezoidal ∫Y4, the Coulomb columns
    integrated exactly across a sign change of a linearly interpolated q̇, ∫τ = h Σ τ under a
    zero-order hold), for offline replays of recorded data.

    Args:
        momentum: M(q_k) q̇_k regressors, shape (N, 2, 9).
        Y4: Y4(q_k, q̇_k), shape (N, 2, 9).
        dq: q̇_k [rad/s], shape (N, 2).
        tau_interval: Torque applied over [t_j, t_{j+1}] [N·m], shape (N − 1, 2).
        n: Periods per window (:func:`window_samples`).
        h: Sample period [s].
        first: First sample whose window is returned (default n; must be >= n).

    Returns:
        𝒴 (m, 2, 9), 𝒯 (m, 2) [N·m·s] and, per joint, the number of periods with a velocity
        sign change in each window (m, 2), for the windows ending at samples first … N − 1.
    """
    first = n if first is None else first
    inc = 0.5 * h * (Y4[:-1] + Y4[1:])  # period j → j + 1, stored at j
    crossed = np.zeros((inc.shape[0], 2), dtype=np.int64)
    for i in (0, 1):
        a, c = dq[:-1, i], dq[1:, i]
        sw = ((a < 0.0) & (c > 0.0)) | ((c < 0.0) & (a > 0.0)) | ((a == 0.0) != (c == 0.0))
        if np.any(sw):
            aa, cc = a[sw], c[sw]
            fr = np.abs(aa) / (np.abs(aa) + np.abs(cc))
            inc[sw, i, 7 + i] = h * (fr * np.sign(aa) + (1.0 - fr) * np.sign(cc))
            crossed[:, i] = sw
    dT = h * np.asarray(tau_interval, dtype=float)
    cY = np.concatenate([np.zeros((1, 2, N_THETA)), np.cumsum(inc, axis=0)])
    cT = np.concatenate([np.zeros((1, 2)), np.cumsum(dT, axis=0)])
    cR = np.concatenate([np.zeros((1, 2), dtype=np.int64), np.cumsum(crossed, axis=0)])
    ks = np.arange(first, momentum.shape[0])
    calY = momentum[ks] - momentum[ks - n] + (cY[ks] - cY[ks - n])
    calT = cT[ks] - cT[ks - n]
    return calY, calT, cR[ks] - cR[ks - n]


def mask_reversals(
    calY: np.ndarray, calT: np.ndarray, reversals: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Zero the rows of joints that reversed inside their window (``skip_reversals``).

    Args:
        calY: 𝒴, shape (m, 2, 9).
        calT: 𝒯, shape (m, 2).
        reversals: Per-joint reversal counts from :func:`window_batch`, shape (m, 2).

    Returns:
        (𝒴, 𝒯, rows, keep): copies with those rows zeroed; ``rows`` (m, 2) is True for the
        rows kept, ``keep`` (m,) for the windows with at least one row left.
    """
    rows = np.asarray(reversals) == 0
    return calY * rows[:, :, None], calT * rows, rows, rows.any(axis=1)


@dataclass(frozen=True)
class StackPolicy:
    """How data enter the history stack.

    Attributes:
        skip_reversals: Leave out, from each window, the rows (joints) whose velocity changes
            sign inside it (the whole window if both do). Near q̇ = 0 Coulomb friction is
            set-valued (stiction, or chattering of the sgn(q̇) feed-forward), so samples
            cannot integrate it, and the unknown friction torque is in that joint's row of
            𝒯 only: such rows carry errors that a cumulative stack would keep forever, while
            the other joint's row stays exact (so a joint held still does not starve the
            stack). ``None``: on for ``"cumulative"``, off for ``"paper"`` (which takes every
            sample).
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
        self.points = 0
        self.frozen = False
        self.excitation_time: float | None = None
        self._stop_raw = policy.lambda_stop / self.weight

    @property
    def S(self) -> np.ndarray:
        """Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ, shape (9, 9)."""
        return self.weight * self.S_raw

    @property
    def b(self) -> np.ndarray:
        """Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ, shape (9,)."""
        return self.weight * self.b_raw

    def add(self, calY: np.ndarray, calT: np.ndarray, t: float) -> bool:
        """Offer the point (𝒴, 𝒯) taken at time t [s]; returns whether it was added.

        The excitation time is the first t at which λ_min(S) >= lambda_stop (tested by a
        Cholesky factorization of S − λ_stop I); the paper policy freezes there.
        """
        if self.frozen:
            return False
        reached = _k.stack_add(
            self.S_raw,
            self.b_raw,
            calY,
            calT,
            self.excitation_time is None,
            self._stop_raw,
        )
        self.points += 1
        if reached:
            self.excitation_time = t
            if self.policy.name == "paper":
                self.frozen = True
        return True

    def lambda_min(self) -> float:
        """λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ}."""
        return self.weight * lambda_min(self.S_raw)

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
        self._hkw = self.dt * self.k_icl * self.stack.weight
        self._L = np.zeros((N_THETA, N_THETA))  # Cholesky factor while S is unchanged
        self._factored = False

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
        win = self.window
        changed = False
        if win.push_inplace(momentum, Y4, dq, tau_interval):
            if self._skip_reversals and win.reversals > 0:
                r1, r2 = win.reversals_per_joint
                if not (r1 and r2):  # keep the row of the joint that did not reverse
                    calY, calT = win.calY.copy(), win.calT.copy()
                    i = 0 if r1 else 1
                    calY[i] = 0.0
                    calT[i] = 0.0
                    changed = self.stack.add(calY, calT, t)
            else:
                changed = self.stack.add(win.calY, win.calT, t)
        stack = self.stack
        th = self.theta_hat
        h = self.dt
        if self.implicit:
            th_new = np.empty(N_THETA)
            refactor = changed or not self._factored
            if not _k.implicit_step(
                self._Ginv,
                stack.S_raw,
                stack.b_raw,
                th,
                gradient,
                h,
                self._hkw,
                refactor,
                self._L,
                th_new,
            ):
                raise np.linalg.LinAlgError("Γ⁻¹ + h k_icl S is not positive definite")
            self._factored = True
        else:
            th_new = (
                th
                + h * (self.gamma @ gradient)
                + self._hkw * (self.gamma @ (stack.b_raw - stack.S_raw @ th))
            )
        self.theta_hat = th_new
        return th_new
