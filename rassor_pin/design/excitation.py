"""How well a desired trajectory identifies the payload masses, along q = q_d (paper §III–IV).

Once the robot tracks q_d the ICL stack is a property of the trajectory alone. Along q = q_d
every window end t_k gives (eq. 25) 𝒴_k = P(t_k) − P(t_k − Δt) + ∫_{t_k − Δt}^{t_k} Y4 dσ (P, Y4:
the robot's :class:`~rassor_pin.dynamics.regressor.Regressor`; windowed by
:func:`rassor_pin.control.icl.window_batch`, the rows of a joint reversing inside the window left
out as the default :class:`~rassor_pin.control.icl.StackPolicy` does), and
Σ(t) = Σ_{t_k <= t} w 𝒴_kᵀ𝒴_k with w = 1 per 1 kHz sample (:data:`REFERENCE_RATE`).

The payload fit (:class:`~rassor_pin.estimation.payload_model.PayloadModel`) writes θ = A z + c,
so its unknowns z (payload coordinates, friction) have the stack Σ_z = Aᵀ Σ A. Under white
torque noise σ_τ per 1 kHz sample the least-squares z has covariance ≈ (Δt σ_τ)² Σ_z⁻¹ (windows
overlapping by Δt, 𝒴 slowly varying over one), so payload l's mass m_l = J_l z has

    σ_l = Δt σ_τ √(J_l Σ_z⁻¹ J_lᵀ)          (:func:`mass_sigmas`):

in kg whatever the coordinates of the other unknowns, the marginal over all of them, infinite
exactly when the mass is not identifiable. It is what the design minimises.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..control.icl import StackPolicy, mask_reversals, window_batch, window_samples
from ..control.trajectory import CosineTrajectory
from ..estimation.physical import RCOND
from .response import PayloadResponse

__all__ = ["REFERENCE_RATE", "Excitation", "excitation", "mass_sigmas", "stacks"]

REFERENCE_RATE = 1000.0
"""Σ has weight 1 per sample at this rate [Hz] (the paper's 1 kHz, §V)."""


def stacks(Y: np.ndarray, ends: np.ndarray, weight: float) -> np.ndarray:
    """weight · Σ_{k <= e} Y_kᵀY_k at each of the non-decreasing indices ``ends``, Y of shape
    (m, N, n) → (len(ends), n, n): one matrix product per block between two ends."""
    edges = np.r_[0, np.asarray(ends) + 1]
    blocks = [Y[a:b].reshape(-1, Y.shape[-1]) for a, b in itertools.pairwise(edges)]
    S = weight * np.cumsum([B.T @ B for B in blocks], axis=0)
    return 0.5 * (S + np.swapaxes(S, 1, 2))


def mass_sigmas(
    S_z: np.ndarray, J: np.ndarray, window: float, tau_noise_std: float = 1.0
) -> np.ndarray:
    """σ of each payload mass [kg] from Σ_z (..., n_z, n_z) → (..., P) under torque noise
    ``tau_noise_std`` per 1 kHz sample (module doc); inf where the Jacobi-scaled Σ_z has
    λ_min / λ_max below the fit's :data:`~rassor_pin.estimation.physical.RCOND`. One batched
    eigvalsh and solve (an eigh per matrix costs ~40× more with threaded BLAS on small ones)."""
    S = np.asarray(S_z, dtype=float)
    d = np.sqrt(np.clip(np.diagonal(S, axis1=-2, axis2=-1), 0.0, None))
    ok = np.all(d > 0, axis=-1) & np.all(np.isfinite(S), axis=(-2, -1))
    d = np.where(ok[..., None], d, 1.0)
    eye = np.eye(S.shape[-1])
    Sn = np.where(ok[..., None, None], S / (d[..., :, None] * d[..., None, :]), eye)
    w = np.linalg.eigvalsh(Sn)
    ok &= (w[..., -1] > 0) & (w[..., 0] >= RCOND * w[..., -1])
    X = np.swapaxes(J / d[..., None, :], -1, -2)
    quad = np.sum(X * np.linalg.solve(np.where(ok[..., None, None], Sn, eye), X), axis=-2)
    return np.where(ok[..., None], window * tau_noise_std * np.sqrt(quad), np.inf)


@dataclass(frozen=True, eq=False)
class Excitation:
    """The stack along q = q_d of one trajectory and what it predicts for the payloads: at the
    summary times ``t`` [s] (k,), ``sigma`` (k, P) of each payload mass per unit torque noise [kg
    per N·m or N] (inf while not identifiable) and ``lambda_min`` (k,) of Σ_z; the payload
    ``links`` and their URDF ``nominal_masses`` [kg]; Σ (``S``, the parameterization's columns)
    and ``S_z`` at the ``horizon`` [s]; ``rate`` [Hz], ``window`` Δt [s]; ``points``: windows with
    a row kept, ``skipped_rows``: rows left out (velocity reversals)."""

    t: np.ndarray
    sigma: np.ndarray
    lambda_min: np.ndarray
    links: tuple[str, ...]
    nominal_masses: np.ndarray
    S: np.ndarray
    S_z: np.ndarray
    horizon: float
    rate: float
    window: float
    points: int
    skipped_rows: int

    @property
    def sigma_final(self) -> dict[str, float]:
        """Link → σ at the horizon [kg per unit torque noise]."""
        return {n: float(s) for n, s in zip(self.links, self.sigma[-1], strict=True)}

    @property
    def identifiable_from(self) -> float | None:
        """First summary time at which every payload mass is identifiable [s], or ``None``."""
        ok = np.flatnonzero(np.all(np.isfinite(self.sigma), axis=1))
        return float(self.t[ok[0]]) if ok.size else None

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary (no time series; inf → ``None``)."""
        sigma = {k: (v if math.isfinite(v) else None) for k, v in self.sigma_final.items()}
        return {
            "horizon_s": self.horizon,
            "sigma_kg_per_unit_torque_noise": sigma,
            "lambda_min_payload": float(self.lambda_min[-1]) if self.lambda_min.size else 0.0,
            "identifiable_from_s": self.identifiable_from,
            "rate_hz": self.rate,
            "window_s": self.window,
            "points": self.points,
            "skipped_reversal_rows": self.skipped_rows,
        }


def excitation(
    trajectory: CosineTrajectory,
    response: PayloadResponse,
    *,
    horizon: float = 5.0,
    rate: float = REFERENCE_RATE,
    window: float = 0.2,
    policy: StackPolicy | None = None,
    every: int = 20,
    offsets: bool = True,
) -> Excitation:
    """The stack of ``trajectory`` (q_d of the robot's joints) along q = q_d over [0, horizon]
    (module doc) at ``rate`` [Hz], Σ(t) summarized every ``every`` samples and at the horizon;
    ``policy`` says which rows enter (default: reversing rows left out), the weight is always
    1 per 1 kHz sample; ``offsets``: a torque offset per joint among the unknowns, as the
    default estimator fits (Σ_z then has N more columns).

    Raises:
        ValueError: horizon <= window Δt [s], or Δt not a whole number of periods.
    """
    dt = 1.0 / rate
    n = window_samples(window, dt)
    t = np.arange(int(math.floor(horizon * rate + 1e-9)) + 1) * dt
    if t.size <= n + 1:
        raise ValueError(f"horizon = {horizon!r} s must exceed the window Δt = {window!r} s")
    q, dq, _ = trajectory.evaluate(t)
    reg = response.regressor
    mom, Y4 = reg.momentum_y4_batch(q, dq)
    tau = np.zeros((t.size - 1, reg.n))  # 𝒴 only: no torque
    calY, _, rev = window_batch(mom, Y4, dq, tau, n, dt, coulomb_columns=reg.param.coulomb_columns)
    rows = np.ones(rev.shape, dtype=bool)
    if (policy or StackPolicy()).skips_reversals:
        calY, _, rows, _ = mask_reversals(calY, np.zeros(rev.shape), rev)
    t = t[n + 1 :]  # window ends
    w = REFERENCE_RATE / rate
    A, J = response.model.A, response.mass_rows
    Yz = calY @ A
    if offsets:
        N = reg.n
        Yz = np.concatenate([Yz, window * np.eye(N)[None] * rows[:, :, None]], axis=2)
        J = np.hstack([J, np.zeros((J.shape[0], N))])
    m = Yz.shape[0]
    ends = np.unique(np.append(np.arange(every - 1, m, every), m - 1))
    S_z_t = stacks(Yz, ends, w)
    Yf = calY.reshape(-1, calY.shape[-1])
    return Excitation(
        t=t[ends],
        sigma=mass_sigmas(S_z_t, J, window),
        lambda_min=np.linalg.eigvalsh(S_z_t)[:, 0],
        links=response.links,
        nominal_masses=response.nominal_masses.copy(),
        S=w * (Yf.T @ Yf),
        S_z=S_z_t[-1],
        horizon=float(t[-1]),
        rate=float(rate),
        window=float(window),
        points=int(rows.any(axis=1).sum()),
        skipped_rows=int((~rows).sum()),
    )
