"""The noise in a history stack, the σ of its fit and the Cramér–Rao bound of its masses.

**Data model.** Over control period j the measured torque is
τ_j = Ȳ_j θ + B_j β + a_j, with Ȳ_j = (1/h) ∫ Y1 dσ over the period (exact under the zero-order
hold; :func:`~rassor_pin.control.icl.window_batch` of one period), B_j the nuisance columns
(a torque offset per joint: 1; a drift: t_j) and a_j the torque-equivalent noise of the
sensors: a_j = ε_τ − (∂τ/∂q) δq − (∂τ/∂q̇) δq̇, white per joint with variance

    Λ_i = σ_τ,i² + ⟨(∂τ_i/∂q)²⟩ (σ_q² + Δ²/12) + ⟨(∂τ_i/∂q̇)²⟩ σ_q̇²

(Δ²/12 is an encoder count's quantization; the derivatives are of the friction, gravity
and Coriolis torques). Velocity noise also enters the boundary momentum
M(q) q̇ of a window, but as a difference M δq̇_k − M δq̇_{k−n}: its spectrum vanishes at the
regressor's frequencies, so it adds nothing to Λ; it biases the fit (errors in variables:
E[δ𝒴ᵀδ𝒴], removed from S by the fit) and adds a term of its own to the fit's covariance
where the regressor changes within a window (:func:`velocity_moment`).

**Cramér–Rao bound.** With θ = A z + c (:class:`~rassor_pin.estimation.payload_model.PayloadModel`)
and x = [z; β], the Fisher information of the periods is F = Σ_i Aaᵀ F_i Aa / Λ_i with
F_i = Σ_j Ūa_{j,i}ᵀ Ūa_{j,i} (Ūa = [Ȳ | B], row i), and any unbiased estimate of a mass
m = J x has Var ≥ J F⁻¹ Jᵀ. Written in blocks x = [m-direction; the rest ν] (the payload's
other coordinates, the friction, the sensor offsets and drift: nuisances estimated alongside),
J F⁻¹ Jᵀ is the inverse of the Schur complement F_mm − F_mν F_νν⁻¹ F_νm: marginalizing the
nuisances costs exactly the information they share with the mass (:func:`mass_bounds`).
The regressor follows the measured trajectory, smoothed (:func:`period_regressors`); Λ_i is
the fit's own estimate (below). ``crb_std_kg`` counts the periods the stack's kept windows
cover, ``details["crb_all_data_kg"]`` all. Windows of Δt average away what changes faster:
the paper's start (a 55 N·m step on an arm at rest) holds most of a 10 s run's information in
its first 50 ms, where Δt windows err ~5× the bound and one-period windows (exact rates,
:func:`~rassor_pin.estimation.windows.efficient_stack`) ~1.4× (the smoothing spreads the
step into covered periods: the bound is low there).

**σ of the fit.** The stack's windows are weighted sums 𝒯_k = Σ_j K_{j−k} τ_j over their
periods (K = h over Δt, or the Hann weights of the velocity-free windows), so the estimate
x̂ = H⁻¹ Aaᵀ w Σ_k 𝒴a_kᵀ 𝒯_k has Cov = H⁻¹ Aaᵀ (Σ_i Λ_i Ω_i) Aa H⁻¹ with Ω_i = w² Σ_j u_{j,i}
u_{j,i}ᵀ, u_j = Σ_k K_{j−k} 𝒴a_k: the exact overlap structure, no "independent windows". Λ_i
comes from the fit's residuals summed over batches of :data:`BATCH_WINDOWS` window lengths
(their low-frequency content, where Λ lives): E[Σ_b R_b²] = Λ_i c_i with c_i = Σ_b Σ_j
(Σ_{k∈b} K_{j−k})², corrected for the unknowns the fit absorbs (:func:`noise_levels`). The
rate and position noise that only a batch's edges do not cancel adds ≲ 10 % to Λ.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.icl import StackData, window_batch
from ..dynamics.regressor import Regressor

__all__ = ["NoisyStack", "StackNoise", "mass_bounds", "merge", "run_noise", "spd_solve"]

BATCH_WINDOWS = 2
"""Batch length of the noise-level estimate, in window lengths: the windows of two batches
apart share no period, and the high-frequency noise left at a batch's edges is diluted 2×."""
MIN_DOF = 8
"""Fewest residual degrees of freedom (joint-batches − unknowns) from which the noise level is
estimated: below, a χ² of so few terms is off by a factor 2 one time in ten, and the σ falls
back on the windows' own residual variance (an upper bound, :func:`noise_levels`)."""
SMOOTH_SAMPLES = 21
"""Savitzky–Golay span of the trajectory the bound's regressor follows when rates are measured:
cubic over 21 ms at 1 kHz follows the paper's start-up transient (time constant ~20 ms) and
cuts 1e-3 rad/s of rate noise to 4 % of the regressor's accelerations."""
STRIDE = 4
"""The bound's information and the rate-noise moment are sums of smooth functions of the
trajectory over every period; they are summed over every STRIDE-th one (× STRIDE): at 1 kHz
4 ms is a fifth of the fastest transient's time constant, the sums change by < 1 %."""
RCOND = 1e-12
"""Reciprocal condition number of the Jacobi-scaled normal matrix below which it is singular."""
MAD_SIGMA = 1.4826
"""σ of a Gaussian per median absolute deviation."""


@dataclass(frozen=True, eq=False)
class StackNoise:
    """What a stack's σ and bound need beyond S, b (columns: the stack's p + k).

    Attributes:
        batch_Y, batch_T: Σ 𝒴a, Σ 𝒯 over the batches, (B, N, q), (B, N).
        meat: Ω_i per joint (weights included), (N, q, q).
        c: Σ_b Σ_j (Σ_{k∈b} K_{j−k})² per joint (E[Σ_b R_b²] per unit Λ), (N,).
        rows_S, rows_b, rows_tss, rows_K2: Per-joint normal sums, Σ 𝒯², and Σ_k Σ K² (for
            the windows' residual variance), (N, q, q), (N, q), (N,), (N,).
        fisher: F_i per joint (unit noise) over the periods the windows use, (N, q, q), or
            ``None``; fisher_all: the same over every period of the data.
        eiv: E[δ𝒴ᵀ δ𝒴] of the rate noise, weighted, (q, q), or ``None``.
        vel_meat: The rate noise's meat as a quadratic form in θ, (q, p, q, p), or ``None``
            (:func:`velocity_moment`).
    """

    batch_Y: np.ndarray
    batch_T: np.ndarray
    meat: np.ndarray
    c: np.ndarray
    rows_S: np.ndarray
    rows_b: np.ndarray
    rows_tss: np.ndarray
    rows_K2: np.ndarray
    fisher: np.ndarray | None = None
    fisher_all: np.ndarray | None = None
    eiv: np.ndarray | None = None
    vel_meat: np.ndarray | None = None

    def columns(self, idx: np.ndarray) -> StackNoise:
        """The same for the columns ``idx`` of the stack."""
        sq = np.ix_(np.arange(self.meat.shape[0]), idx, idx)
        return dataclasses.replace(
            self,
            batch_Y=self.batch_Y[:, :, idx],
            meat=self.meat[sq],
            rows_S=self.rows_S[sq],
            rows_b=self.rows_b[:, idx],
            fisher=None if self.fisher is None else self.fisher[sq],
            fisher_all=None if self.fisher_all is None else self.fisher_all[sq],
            eiv=None if self.eiv is None else self.eiv[np.ix_(idx, idx)],
            vel_meat=None if self.vel_meat is None else self.vel_meat[idx][:, :, idx],
        )


@dataclass(frozen=True, eq=False)
class NoisyStack(StackData):
    """A :class:`StackData` with its :class:`StackNoise` (``None``: the σ of the stack's
    residual alone)."""

    noise: StackNoise | None = None

    def theta_block(self) -> StackData:
        k = self.n_theta
        if not self.extra:
            return self
        noise = None if self.noise is None else self.noise.columns(np.arange(k))
        return dataclasses.replace(
            self, S=self.S[:k, :k].copy(), b=self.b[:k].copy(), extra=(), noise=noise
        )


def spd_solve(H: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Solve H x = r for a symmetric PSD H by Jacobi scaling + eigendecomposition.

    Returns (x, H⁻¹, rcond); rcond is the scaled matrix's λ_min / λ_max (x and H⁻¹ NaN when
    it is below :data:`RCOND`).
    """
    n = H.shape[0]
    d = np.sqrt(np.clip(np.diag(H), 0.0, None))
    if n == 0 or np.any(d == 0) or not np.all(np.isfinite(H)):
        return np.full(n, np.nan), np.full((n, n), np.nan), 0.0
    Hs = H / np.outer(d, d)
    w, V = np.linalg.eigh(0.5 * (Hs + Hs.T))
    rcond = float(w[0] / w[-1]) if w[-1] > 0 else 0.0
    if rcond < RCOND:
        return np.full(n, np.nan), np.full((n, n), np.nan), max(rcond, 0.0)
    H_inv = ((V / w) @ V.T) / np.outer(d, d)
    return H_inv @ r, H_inv, rcond


def _grid_conv(values: np.ndarray, ends: np.ndarray, kernel: np.ndarray, length: int) -> np.ndarray:
    """u_j = Σ_k K[j − ends_k + n] values_k for every period j < length (axis 0)."""
    from scipy.signal import fftconvolve

    n = kernel.size
    G = np.zeros((length + 1, *values.shape[1:]))
    np.add.at(G, ends, values)
    flat = G.reshape(G.shape[0], -1)
    C = fftconvolve(flat, kernel[:, None], mode="full", axes=0)
    return C[n : n + length].reshape(length, *values.shape[1:])


def stack_noise(
    Ya: np.ndarray,
    T: np.ndarray,
    ends: np.ndarray,
    kernel: np.ndarray,
    weight: float,
    periods: tuple[np.ndarray, np.ndarray] | None = None,
) -> StackNoise:
    """The :class:`StackNoise` of windows 𝒴a (m, N, q) (masked rows zero), 𝒯 (m, N) ending at
    samples ``ends`` (m,), each a K-weighted sum over its n = ``kernel.size`` periods.
    ``periods`` = (j, Ūa_j) of every :data:`STRIDE`-th period, (g,), (g, N, q): the bound's
    information, over the periods (rows) the kept windows cover, and (``fisher_all``) over all."""
    from scipy.signal import fftconvolve

    n, length = kernel.size, int(ends.max())
    u = _grid_conv(Ya, ends, kernel, length)  # (periods, N, q)
    meat = weight**2 * np.einsum("jri,jrk->rik", u, u)
    kept = np.any(Ya != 0.0, axis=2).astype(float)
    A = _grid_conv(kept, ends, kernel, length)
    fisher = fisher_all = None
    if periods is not None:
        j, U = periods
        ok = j < length
        j, U = j[ok], U[ok]
        fisher_all = STRIDE * np.einsum("jri,jrk->rik", U, U)
        Uc = U * (A[j] > 0)[:, :, None]
        fisher = STRIDE * np.einsum("jri,jrk->rik", Uc, Uc)
    L = BATCH_WINDOWS * n
    bid = (ends - ends[0]) // L
    B = int(bid[-1]) + 1
    bY = np.zeros((B, *Ya.shape[1:]))
    bT = np.zeros((B, T.shape[1]))
    np.add.at(bY, bid, Ya)
    np.add.at(bT, bid, T)
    blocks = np.zeros((B * L, kept.shape[1]))
    blocks[ends - ends[0]] = kept
    Ab = fftconvolve(blocks.reshape(B, L, -1), kernel[None, :, None], axes=1)
    return StackNoise(
        bY,
        bT,
        meat,
        np.einsum("bjr,bjr->r", Ab, Ab),
        np.einsum("kri,krj->rij", Ya, Ya),
        np.einsum("kri,kr->ri", Ya, T),
        np.einsum("kr,kr->r", T, T),
        kept.sum(axis=0) * float(kernel @ kernel),
        fisher,
        fisher_all,
    )


def noise_levels(noise: StackNoise, xa: np.ndarray, unknowns: int) -> np.ndarray:
    """Λ_i [(N·m)²] per joint from the residuals of x_a (module doc); when the batches leave
    fewer than :data:`MIN_DOF` degrees of freedom, the windows' residual variance Σ r² / Σ K²
    instead (every residual counted as integrand noise: an upper bound)."""
    R = noise.batch_T - noise.batch_Y @ xa  # (B, N)
    used = np.any(noise.batch_Y != 0.0, axis=2)
    dof = int(used.sum()) - unknowns
    rss = noise.rows_tss - 2 * noise.rows_b @ xa + np.einsum("i,rij,j->r", xa, noise.rows_S, xa)
    upper = np.maximum(rss, 0.0) / np.maximum(noise.rows_K2, 1e-300)
    if dof < MIN_DOF:
        return upper
    lam = np.sum(R * R, axis=0) / np.maximum(noise.c, 1e-300) * (used.sum() / dof)
    return np.minimum(lam, upper)


def mass_bounds(J: np.ndarray, info: np.ndarray) -> np.ndarray:
    """√(J F⁻¹ Jᵀ) per row of J (the Schur-complement bound of the module doc), NaN where F
    is singular."""
    _, F_inv, rcond = spd_solve(info, np.zeros(info.shape[0]))
    if rcond <= 0:
        return np.full(J.shape[0], math.nan)
    return np.sqrt(np.maximum(np.einsum("ki,ij,kj->k", J, F_inv, J), 0.0))


def rate_noise(dq: np.ndarray) -> np.ndarray:
    """σ of white noise on measured rates, per joint, from their second differences
    (Var Δ²δ = 6 σ²; a smooth rate's own Δ² is h² q⃛, negligible), robustly (MAD)."""
    d2 = np.diff(np.asarray(dq, dtype=float), 2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return MAD_SIGMA * mad / math.sqrt(6.0)


def velocity_moment(
    reg: Regressor, run: tuple[np.ndarray, np.ndarray], Ya: np.ndarray, ends: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """The rate noise of :func:`rate_noise` in the windows' boundary momenta M(q_e) q̇_e −
    M(q_{e−n}) q̇_{e−n}: E[δ𝒴ᵀ δ𝒴] summed over the windows (p + k)², and the tensor T with
    Σ_s (score of δq̇_s)(…)ᵀ = T[:, i, :, j] θ_i θ_j ((p + k, p, p + k, p), a noise sample at s
    ending one window and starting the one n later: 𝒴a_s − 𝒴a_{s+n} times M(q_s))."""
    q, dq = run
    sig = rate_noise(dq)
    G = np.zeros((int(ends.max()) + n + 1, *Ya.shape[1:]))
    G[ends] = Ya
    at = ends[::STRIDE]
    D = G[at] - G[at + n]
    rows = (Ya[::STRIDE] != 0.0).any(axis=2)
    eiv = np.zeros((Ya.shape[2], Ya.shape[2]))
    T = np.zeros((Ya.shape[2], reg.p, Ya.shape[2], reg.p))
    for i in np.flatnonzero(sig > 0):
        e = np.zeros((at.size, reg.n))
        e[:, i] = 1.0
        P = reg.momentum_y4_batch(q[at], dq[at], u=e)[0]  # M(q) e_i
        Pm = P * rows[:, :, None]
        eiv[: reg.p, : reg.p] += 2 * STRIDE * sig[i] ** 2 * np.einsum("kri,krj->ij", Pm, Pm)
        X = np.einsum("kra,krb->kab", D, P)
        X2 = X.reshape(X.shape[0], -1)  # Σ_k X_k ⊗ X_k as one matrix product (BLAS)
        T += STRIDE * sig[i] ** 2 * (X2.T @ X2).reshape(T.shape)
    return eiv, T


def period_regressors(
    reg: Regressor, t: np.ndarray, q: np.ndarray, dq: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """(j, Ȳ_j) of every :data:`STRIDE`-th period j along the measured trajectory, smoothed:
    cubic Savitzky–Golay over :data:`SMOOTH_SAMPLES` of q and the measured rates, or the
    smoothing module's fit of q when there are none; shapes (g,), (g, N, p)."""
    from scipy.signal import savgol_filter

    from . import smoothing

    h = float(t[1] - t[0])
    if dq is None:
        qs, vs, _ = smoothing.smooth_log(t, q)
    else:
        m = min(SMOOTH_SAMPLES, q.shape[0] - (1 - q.shape[0] % 2))
        qs, vs = (savgol_filter(x, m, 3, axis=0) for x in (q, dq))
    j = np.arange(0, q.shape[0] - 1, STRIDE)
    pairs = np.stack([j, j + 1], axis=1).reshape(-1)
    P, Y4 = reg.momentum_y4_batch(qs[pairs], vs[pairs])
    Y, _, _ = window_batch(
        P, Y4, vs[pairs], np.zeros((pairs.size - 1, reg.n)), 1, h, 1, reg.param.coulomb_columns
    )
    return j, Y[::2] / h


def augmented(Ybar: np.ndarray, t: np.ndarray, offsets: bool, drift: bool) -> np.ndarray:
    """Ūa = [Ȳ | 1 | t] per period (nuisance columns as asked), (g, N, p + k)."""
    g, N, _ = Ybar.shape
    cols = [Ybar]
    if offsets:
        cols.append(np.broadcast_to(np.eye(N), (g, N, N)))
    if drift:
        cols.append(np.eye(N)[None] * t[:, None, None])
    return np.concatenate(cols, axis=2)


def run_noise(
    reg: Regressor,
    run: tuple[np.ndarray, np.ndarray, np.ndarray | None],
    windows: tuple[np.ndarray, np.ndarray, np.ndarray],
    kernel: np.ndarray,
    weight: float,
    nuisance: tuple[bool, bool],
    rates_in_windows: bool,
) -> StackNoise:
    """The :class:`StackNoise` of a measured run (t, q, q̇ or ``None``) and the windows built
    from it (𝒴a with its masked rows zero, 𝒯, ends), with the per-period regressors of the
    bound and, when the windows' boundary momenta use the measured rates, their rate-noise
    moment (weighted, zero on the nuisance columns)."""
    t, q, dq = run
    Ya, T, ends = windows
    j, Ybar = period_regressors(reg, t, q, dq)
    noise = stack_noise(Ya, T, ends, kernel, weight, (j, augmented(Ybar, t[j + 1], *nuisance)))
    if not (rates_in_windows and dq is not None):
        return noise
    eiv, vel = velocity_moment(reg, (q, dq), Ya, ends, kernel.size)
    return dataclasses.replace(noise, eiv=weight * eiv, vel_meat=weight**2 * vel)


def merge(a: StackNoise | None, b: StackNoise | None) -> StackNoise | None:
    """The :class:`StackNoise` of two independent pieces of data (log segments)."""
    if a is None or b is None:
        return a or b
    out: dict[str, Any] = {}
    for f in dataclasses.fields(StackNoise):
        x, y = getattr(a, f.name), getattr(b, f.name)
        batch = f.name.startswith("batch_")
        out[f.name] = None if x is None or y is None else np.concatenate([x, y]) if batch else x + y
    return StackNoise(**out)
