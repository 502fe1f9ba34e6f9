"""How well a desired trajectory excites the ICL history stack, along q = q_d (paper §III–IV).

The convergence rate of the ICL estimator is bounded by k_icl λ_min{Γ} λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ}
(Theorem 2, eq. 32), so the excitation that a trajectory can give is a property of the
trajectory alone once the robot tracks it: evaluate the regressors along q = q_d, q̇ = q̇_d
(no tracking error) and build the same stack the estimator would build.

For every sample t_k at the rate of the stack (eq. 25),

    𝒴_k = P(t_k) − P(t_k − Δt) + ∫_{t_k − Δt}^{t_k} Y4 dσ,

with P the momentum regressor (the two halves of Y3, eq. 23) and ∫ Y4 the cumulative
trapezoid of Y4 (eq. 24) — the Coulomb columns sgn(q̇) integrated exactly for a q̇ linear
between samples, as :class:`rassor_pin.control.icl.IntegralWindow` does. Then Σ(t) = Σ_{t_k <= t}
w 𝒴_kᵀ𝒴_k with the weight w of a :class:`rassor_pin.control.icl.StackPolicy` (default: w = 1 per
1 kHz sample, so Σ is 1000 × the time integral of 𝒴ᵀ𝒴 [1/s]); a policy that skips windows
containing a velocity reversal skips them here too.

Everything is vectorized over the samples (closed-form batch regressors of
:mod:`rassor_pin.dynamics.paper`, valid for every URDF that :func:`rassor_pin.model.loading.load_model`
accepts): a 20 s trajectory at 1 kHz takes a few milliseconds, fast enough for the
optimizer of :mod:`rassor_pin.design.trajectory_design`.

The columns of 𝒴 have very different scales (the Coulomb columns are O(Δt), the G2 column
is O(Δt · drum tilt)), so besides λ_min of the raw Σ — the quantity that sets the
convergence rate — the result also reports λ_min of the column-normalized
D^{-1/2} Σ D^{-1/2} (D = diag Σ), a scale-free measure of collinearity in [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.icl import (
    StackPolicy,
    excitation_time,
    mask_reversals,
    window_batch,
    window_reversals,
    window_samples,
)
from ..control.trajectory import CosineTrajectory
from ..dynamics.paper import batch_momentum_regressor, batch_Y4
from ..params import I_G2, I_P2, N_THETA, THETA_NAMES

__all__ = [
    "REFERENCE_RATE",
    "Excitation",
    "MassErrorPrediction",
    "excitation",
    "integral_regressors",
    "mass_error_prediction",
    "mass_gradient",
    "noise_matrix",
    "reversal_windows",
    "stack_weight",
]

REFERENCE_RATE = 1000.0
"""The default stack has weight 1 per sample at this rate [Hz] (the paper's 1 kHz, §V)."""


def stack_weight(rate: float, policy: StackPolicy | None = None) -> float:
    """Weight w of each stack point at ``rate`` [Hz].

    ``None``: 1 per sample at :data:`REFERENCE_RATE` (w = 1000/rate), i.e. the paper's stack
    at 1 kHz, whatever the rate used to evaluate it. A policy: its own
    :meth:`~rassor_pin.control.icl.StackPolicy.weight`.
    """
    if policy is None:
        return REFERENCE_RATE / rate
    return policy.weight(1.0 / rate)


def _trajectory_data(
    q: np.ndarray, dq: np.ndarray, dt: float, window: float, first: int | None
) -> tuple[np.ndarray, np.ndarray, int]:
    """(𝒴, per-joint reversals, n) of the windows along (q, q̇) = (q_d, q̇_d)."""
    n = window_samples(window, dt)
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    dq = np.asarray(dq, dtype=float).reshape(-1, 2)
    start = n + 1 if first is None else first
    if q.shape[0] <= start:
        return np.zeros((0, 2, N_THETA)), np.zeros((0, 2), dtype=np.int64), n
    P, Y4 = batch_momentum_regressor(q, dq), batch_Y4(q, dq)
    no_torque = np.zeros((q.shape[0] - 1, 2))
    calY, _, rev = window_batch(P, Y4, dq, no_torque, n, dt, first)
    return calY, rev, n


def integral_regressors(
    q: np.ndarray, dq: np.ndarray, dt: float, window: float, first: int | None = None
) -> np.ndarray:
    """𝒴_k of eq. (25) along (q, q̇): :func:`rassor_pin.control.icl.window_batch` on the
    closed-form batch regressors.

    Args:
        q, dq: Joint angles [rad] and rates [rad/s] at t_k = k·dt, shape (N, 2).
        dt: Sample period [s].
        window: Δt [s], a whole number n of periods.
        first: First window end (default n + 1: t > Δt, as the history stack).

    Returns:
        𝒴 of the windows ending at t_first, ..., t_{N−1}, shape (N − first, 2, 9).
    """
    return _trajectory_data(q, dq, dt, window, first)[0]


def reversal_windows(
    dq: np.ndarray, dt: float, window: float, first: int | None = None
) -> np.ndarray:
    """Whether a joint's velocity changes sign (or starts or stops) inside the window ending
    at each of t_first, ..., t_{N−1} (:func:`rassor_pin.control.icl.window_reversals`, any
    joint); shape (N − first,)."""
    n = window_samples(window, dt)
    dq = np.asarray(dq, dtype=float).reshape(-1, 2)
    if dq.shape[0] <= (n + 1 if first is None else first):
        return np.zeros(0, dtype=bool)
    return np.asarray(window_reversals(dq, n, first).any(axis=1), dtype=bool)


def _normalized(S: np.ndarray) -> np.ndarray:
    d = np.sqrt(np.clip(np.diagonal(S, axis1=-2, axis2=-1), 1e-300, None))
    return S / (d[..., :, None] * d[..., None, :])


@dataclass(frozen=True, eq=False)
class Excitation:
    """The stack Σ(t) = Σ w 𝒴ᵢᵀ𝒴ᵢ along q = q_d and what it says about identifiability.

    Attributes:
        t: Times at which Σ is summarized [s], shape (k,).
        lambda_min: λ_min{Σ(t)} (units of Σ: w × (units of 𝒴)²), shape (k,).
        lambda_min_normalized: λ_min of D^{-1/2} Σ D^{-1/2}, D = diag Σ (in [0, 1]), (k,).
        condition: λ_max/λ_min of Σ(t) (inf while singular), shape (k,).
        S: Σ at the horizon, shape (9, 9).
        horizon: Last time [s].
        threshold: The λ_min threshold [units of Σ].
        time_to_threshold: First time λ_min{Σ(t)} >= threshold [s] (λ_min never decreases as
            data are added), or ``None``.
        weakest_direction: Unit eigenvector of λ_min{Σ(horizon)} (sign: largest entry > 0),
            ordered as θ = [p1, p2, p3, G1, G2, fv1, fv2, fs1, fs2].
        rate: Sample rate of the stack [Hz].
        window: Δt [s].
        weight: Weight w of each stack point.
        points: Stack points at the horizon.
        skipped: Windows with at least one row (joint) left out because that joint's velocity
            reverses inside it (the stack's ``skip_reversals``); ``points`` counts the windows
            with at least one row kept.
    """

    t: np.ndarray
    lambda_min: np.ndarray
    lambda_min_normalized: np.ndarray
    condition: np.ndarray
    S: np.ndarray
    horizon: float
    threshold: float
    time_to_threshold: float | None
    weakest_direction: np.ndarray
    rate: float
    window: float
    weight: float
    points: int
    skipped: int

    @property
    def lambda_min_final(self) -> float:
        """λ_min{Σ} at the horizon."""
        return float(self.lambda_min[-1]) if self.lambda_min.size else 0.0

    @property
    def condition_final(self) -> float:
        """Condition number of Σ at the horizon."""
        return float(self.condition[-1]) if self.condition.size else math.inf

    @property
    def lambda_min_normalized_final(self) -> float:
        """Column-normalized λ_min at the horizon."""
        return float(self.lambda_min_normalized[-1]) if self.lambda_min_normalized.size else 0.0

    def lambda_min_at(self, t: float) -> float:
        """λ_min{Σ} at the last summary time <= t [s] (0 before the first point)."""
        i = int(np.searchsorted(self.t, t + 1e-12, side="right")) - 1
        return float(self.lambda_min[i]) if i >= 0 else 0.0

    def weakest_direction_dict(self) -> dict[str, float]:
        """The weakest parameter direction keyed by θ names."""
        return {n: float(v) for n, v in zip(THETA_NAMES, self.weakest_direction, strict=True)}

    def describe_weakest(self, tol: float = 0.05) -> str:
        """The weakest direction as text, e.g. ``"0.71 p1 + 0.70 p2 − 0.05 G2"``."""
        parts = []
        order = np.argsort(-np.abs(self.weakest_direction))
        for i in order:
            v = float(self.weakest_direction[i])
            if abs(v) < tol:
                continue
            sign = "−" if v < 0 else "+"
            parts.append(f"{sign} {abs(v):.2f} {THETA_NAMES[i]}")
        text = " ".join(parts)
        return text[2:] if text.startswith("+ ") else text

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary (no time series)."""
        return {
            "horizon_s": self.horizon,
            "lambda_min": self.lambda_min_final,
            "lambda_min_normalized": self.lambda_min_normalized_final,
            "condition": self.condition_final,
            "threshold": self.threshold,
            "time_to_threshold_s": self.time_to_threshold,
            "weakest_direction": self.weakest_direction_dict(),
            "rate_hz": self.rate,
            "window_s": self.window,
            "weight": self.weight,
            "points": self.points,
            "skipped_reversal_windows": self.skipped,
        }


def excitation(
    trajectory: CosineTrajectory,
    *,
    horizon: float = 20.0,
    rate: float = REFERENCE_RATE,
    window: float = 0.2,
    policy: StackPolicy | None = None,
    threshold: float = 1.0,
    every: int = 10,
) -> Excitation:
    """The excitation of ``trajectory`` along q = q_d over [0, horizon].

    Args:
        trajectory: Desired trajectory q_d(t).
        horizon: Duration [s] (> window).
        rate: Sample rate of the stack [Hz]; Δt must be a whole number of periods.
        window: Δt of eq. (25) [s].
        policy: Weighting (and reversal skipping) of the stack; ``None``: weight 1 per
            1 kHz sample, no skipping (see :func:`stack_weight`).
        threshold: λ_min threshold for :attr:`Excitation.time_to_threshold` [units of Σ].
        every: Summarize Σ(t) every this many samples (and at the horizon).

    Raises:
        ValueError: horizon <= window, bad rate/window, every < 1, threshold <= 0.
    """
    if not (rate > 0 and math.isfinite(rate)):
        raise ValueError(f"rate = {rate!r} Hz must be > 0")
    if not (math.isfinite(horizon) and horizon > window):
        raise ValueError(f"horizon = {horizon!r} s must exceed the window Δt = {window!r} s")
    if every < 1:
        raise ValueError(f"every = {every!r} must be >= 1")
    if not (threshold > 0 and math.isfinite(threshold)):
        raise ValueError(f"threshold = {threshold!r} must be > 0")
    dt = 1.0 / rate
    n = int(math.floor(horizon * rate + 1e-9)) + 1
    t_all = np.arange(n) * dt
    q, dq, _ = trajectory.evaluate(t_all)
    calY, rev, m = _trajectory_data(q, dq, dt, window, None)
    w = stack_weight(rate, policy)
    if policy is not None and policy.skips_reversals:
        Yw, _, rows, keep = mask_reversals(calY, np.zeros(rev.shape), rev)
    else:
        Yw, rows, keep = calY, np.ones(rev.shape, bool), np.ones(len(calY), bool)
    skip = ~rows.all(axis=1)
    t_pts = t_all[m + 1 :]
    S_sel, idx = _block_sums(Yw, w, every)
    eig = np.linalg.eigvalsh(S_sel)
    lam = eig[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(lam > 0, eig[:, -1] / np.where(lam > 0, lam, 1.0), math.inf)
    lam_n = np.linalg.eigvalsh(_normalized(S_sel))[:, 0]
    S_final = S_sel[-1]
    _, vecs = np.linalg.eigh(S_final)
    v = vecs[:, 0]
    if v[np.argmax(np.abs(v))] < 0:
        v = -v
    t_hit = _first_crossing(Yw, w, S_sel, lam, idx, every, t_pts, threshold)
    return Excitation(
        t=t_pts[idx],
        lambda_min=lam,
        lambda_min_normalized=lam_n,
        condition=cond,
        S=S_final,
        horizon=float(t_all[-1]),
        threshold=float(threshold),
        time_to_threshold=t_hit,
        weakest_direction=v,
        rate=float(rate),
        window=float(window),
        weight=float(w),
        points=int(keep.sum()),
        skipped=int(skip.sum()),
    )


def _block_sums(Yw: np.ndarray, w: float, every: int) -> tuple[np.ndarray, np.ndarray]:
    """Σ(t) at the end of each block of ``every`` points (memory O(points / every)), and the
    index of each block's last point."""
    npts = Yw.shape[0]
    nb = -(-npts // every)
    pad = np.zeros((nb * every, *Yw.shape[1:]))
    pad[:npts] = Yw
    blocks = pad.reshape(nb, every * Yw.shape[1], Yw.shape[2])
    S_sel = np.cumsum(np.einsum("bki,bkj->bij", blocks, blocks), axis=0) * w
    idx = np.minimum(np.arange(1, nb + 1) * every - 1, npts - 1)
    return 0.5 * (S_sel + np.swapaxes(S_sel, 1, 2)), idx


def _first_crossing(
    Yw: np.ndarray,
    w: float,
    S_sel: np.ndarray,
    lam: np.ndarray,
    idx: np.ndarray,
    every: int,
    t_pts: np.ndarray,
    threshold: float,
) -> float | None:
    """First time λ_min reaches the threshold, at full resolution inside the first block that
    reaches it (:func:`rassor_pin.control.icl.excitation_time` on that block's points)."""
    above = np.flatnonzero(lam >= threshold)
    if not above.size:
        return None
    j = int(above[0])
    lo, hi = j * every, int(idx[j])
    S0 = S_sel[j - 1] if j > 0 else np.zeros(S_sel.shape[1:])
    Y = Yw[lo : hi + 1]
    cand = S0 + w * np.cumsum(np.einsum("kri,krj->kij", Y, Y), 0)
    lam_c = np.linalg.eigvalsh(0.5 * (cand + np.swapaxes(cand, 1, 2)))[:, 0]
    hit = excitation_time(t_pts[lo : hi + 1], lam_c, threshold)
    return float(t_pts[hi]) if hit is None else hit


@dataclass(frozen=True)
class MassErrorPrediction:
    """Predicted error of eq. (17) from the stack along q = q_d under white sensor noise.

    Attributes:
        bias_kg: Errors-in-variables bias ∇mᵀ b, b = −(Σ + N)⁻¹ N θ [kg]: noise on q̇
            enters 𝒴 through the momentum regressor (eq. 23) and inflates Σ by N; it does
            not average out with more data.
        std_kg: One-sigma scatter from torque noise, √((Δt σ_τ)² ∇mᵀ Σ⁻¹ ∇m) [kg]
            (shrinks as 1/√t).
        theta_bias: b, shape (9,).
        horizon: Time [s].
    """

    bias_kg: float
    std_kg: float
    theta_bias: np.ndarray
    horizon: float

    @property
    def rms_kg(self) -> float:
        """√(bias² + std²) [kg]."""
        return math.hypot(self.bias_kg, self.std_kg)


def noise_matrix(q: np.ndarray, counts: np.ndarray, dq_noise_std: float) -> np.ndarray:
    """N = σ² Σ_j c_j (J1ᵀJ1 + J2ᵀJ2)(q_j), J_i = ∂P/∂q̇_i the momentum regressor's
    sensitivity to the noise on q̇_i, c_j how often sample j is a window end; (9, 9)."""
    c2 = np.cos(np.asarray(q, dtype=float).reshape(-1, 2)[:, 1])
    c = np.asarray(counts, dtype=float)
    N = np.zeros((N_THETA, N_THETA))
    N[0, 0] = c.sum()
    N[1, 1] = 3 * c.sum()
    N[0, 2] = N[2, 0] = N[1, 2] = N[2, 1] = 2 * float(c @ c2)
    N[2, 2] = 6 * float(c @ c2**2)
    return dq_noise_std**2 * N


def mass_gradient(theta: np.ndarray, g: float) -> np.ndarray:
    """∇θ of eq. (17), m̂_reg = Ĝ2² / (p̂2 g²) − m_ex, at θ; shape (9,)."""
    p2, G2 = float(theta[I_P2]), float(theta[I_G2])
    out = np.zeros(N_THETA)
    out[I_P2] = -(G2**2) / (p2**2 * g**2)
    out[I_G2] = 2 * G2 / (p2 * g**2)
    return out


def mass_error_prediction(
    trajectory: CosineTrajectory,
    theta: np.ndarray,
    g: float,
    *,
    horizon: float = 20.0,
    dq_noise_std: float = 1e-3,
    tau_noise_std: float = 0.01,
    rate: float = REFERENCE_RATE,
    window: float = 0.2,
    skip_reversals: bool = True,
) -> MassErrorPrediction:
    """Bias and scatter of eq. (17) for a least-squares fit of the stack along q = q_d.

    The ICL law (26) drives θ̂ to Σ⁻¹ Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ of the measured stack; with white noise
    of σ_q̇ [rad/s] on q̇ and σ_τ [N·m] on τ (per sample at ``rate``) this is
    θ − (Σ + N)⁻¹ N θ on average, with covariance ≈ (Δt σ_τ)² Σ⁻¹ (Σ of weight 1 per sample,
    𝒴 slowly varying over a window). A first-order prediction: tracking errors, the
    update's gradient term and noise on q are left out.

    Args:
        trajectory: q_d(t).
        theta: True θ.
        g: Gravity [m/s²].
        horizon: Duration of data [s].
        dq_noise_std, tau_noise_std: Noise levels per sample.
        rate: Sample rate [Hz].
        window: Δt [s].
        skip_reversals: Leave out windows with a velocity reversal (the default stack).
    """
    dt = 1.0 / rate
    n = int(math.floor(horizon * rate + 1e-9)) + 1
    t = np.arange(n) * dt
    q, dq, _ = trajectory.evaluate(t)
    calY, rev, m = _trajectory_data(q, dq, dt, window, None)
    keep = ~rev.any(axis=1) if skip_reversals else np.ones(len(calY), bool)
    Y = calY[keep].reshape(-1, N_THETA)
    S = Y.T @ Y
    counts = np.zeros(n)
    kept = np.flatnonzero(keep) + m + 1  # window ends (the first at t_{m+1} > Δt)
    np.add.at(counts, kept, 1.0)
    np.add.at(counts, kept - m, 1.0)
    N = noise_matrix(q, counts, dq_noise_std)
    th = np.asarray(theta, dtype=float)
    gm = mass_gradient(th, g)
    b = -np.linalg.lstsq(S + N, N @ th, rcond=None)[0]
    var = (window * tau_noise_std) ** 2 * float(gm @ np.linalg.lstsq(S, gm, rcond=None)[0])
    return MassErrorPrediction(float(gm @ b), math.sqrt(max(var, 0.0)), b, float(t[-1]))
