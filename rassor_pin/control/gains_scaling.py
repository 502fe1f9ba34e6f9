"""Default gains of any robot, scaled from the robot itself.

The paper's gains (k = 50 N·m·s/rad, Γ = 50 I, k_icl = 0.05) are tuned for a 13 kg, 0.3 m arm
under lunar gravity; on a 1-tonne excavator k = 50 is no feedback at all, and on a 7-joint
manipulator's wrist (M_77 ≈ 0.01 kg·m²) it is an unstable discrete loop. :func:`default_gains`
scales them from the robot's own joint-space inertia M(q), its effort limits and the control
rate (M̄ = the largest M_ii(q) over random states within the position limits, M_i = the
smallest effective inertia 1/(M(q)⁻¹)_ii of joint i — its inertia when every other joint is
free —, h = 1/rate):

* **Feedback** (:func:`feedback_gains`) k_i = min(ω_k M̄, κ M_i / h, τ_max,i / r_sat), then
  all scaled down together if h λ_max(M(q)⁻¹ K) exceeds :data:`KAPPA_LOOP` at a reference
  state. ω_k = :data:`OMEGA_K` is the paper's k on its RASSOR as a bandwidth (50 / M̄_RASSOR,
  M̄_RASSOR = 1.679 kg·m², the arm joint at full reach); κ = :data:`KAPPA` keeps each joint's
  discrete loop r_{k+1} ≈ (1 − h k_i / M_i) r_k well inside its stability bound (< 2) and
  non-ringing (< 1); r_sat = :data:`R_SAT` is the filtered error at which feedback alone
  reaches the effort limit.
  For the paper's RASSOR at 1 kHz this gives k = (50, 9.08) N·m·s/rad, not the paper's
  (50, 50): the arm joint matches by the calibration, but the drum's effective inertia falls
  to 0.0182 kg·m² where its centre of mass is across the arm (M_22 − M_12²/M_11), and there
  the paper's k = 50 gives h λ_max(M⁻¹ K) = 2.84 > 2 — a discretely unstable loop at 1 kHz
  that the paper's trajectory avoids (at most 1.14 along it; measured on random states within the
  limits; rassor_full's rear drum, on a generic trajectory, does diverge with k = 50).
  A robot of the paper's structure, in the paper's θ, takes Table 1 itself (:class:`Gains`
  ()): the paper route's reproduction; any other robot or parameterization the scaled gains.
* **α** = 1 /s (the paper's): it sets the error filter r = ė + α e, a property of the
  trajectory's time scale (rad/s), not of the robot's size.
* **Γ** = γ₀ diag(1/s_j²), s_j the RMS of base-parameter column j of Y1 over the same states
  (the torque per unit of parameter j): in the normalised parameters s_j θ_j [N·m] Γ is γ₀ I,
  so no parameter's unit decides its adaptation speed. γ₀ (:func:`adaptation_gain`) places
  the gradient loop M ṙ = −K r + Y2 θ̃, θ̃̇ = −Γ Y2ᵀ r at critical damping or below at every
  reference state (Y1 standing for Y2).
  The paper's Γ = 50 I acts on the 9-parameter θ, not on base parameters, so it does not
  carry over; a scenario can still give Γ.
* **k_icl** makes the ICL term's rate k_icl γ₀ w Δt² [1/s per second of data, per unit of
  the normalised Gram matrix] equal :data:`ICL_RATE`: with the implicit update any rate is
  stable, and a high one makes θ̂ the running least-squares fit of the stack within a few
  windows of excitation.
* Δt = 0.2 s and the cumulative policy (data_gain 1e5 /s), as the paper's arm.
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics.parameterization import random_states
from ..dynamics.regressor import Regressor
from ..model.robot import RobotModel
from .gains import PAPER_K, Gains
from .icl import StackPolicy

__all__ = [
    "ICL_RATE",
    "KAPPA",
    "OMEGA_K",
    "R_SAT",
    "default_gains",
    "inertia_range",
]

PAPER_INERTIA = 1.679254
"""max_q M_11(q) of the paper's RASSOR (urdf/rassor.urdf, 3 kg regolith) [kg·m²]."""
OMEGA_K = PAPER_K / PAPER_INERTIA
"""The paper's k as a bandwidth k / M̄ [rad/s] (29.8 rad/s)."""
KAPPA = 0.5
"""Largest h k_i / M_i allowed per joint, M_i its smallest effective inertia (discrete
stability of the r-loop r_{k+1} ≈ (1 − h k_i / M_i) r_k needs < 2, no ringing < 1)."""
KAPPA_LOOP = 1.0
"""Largest h λ_max(M(q)⁻¹ K) allowed over the reference states (the coupled loop)."""
R_SAT = 0.5
"""Filtered error r [rad/s] at which k_i r alone reaches the joint's effort limit."""
ICL_RATE = 1e4
"""k_icl γ₀ w Δt² of the defaults [1/s²]: the ICL term's convergence rate per second of
data and unit of the normalised Gram matrix."""
N_STATES = 200
"""Random states of the inertia and column-scale statistics (seed 0)."""


def _states(robot: RobotModel, n_states: int = N_STATES) -> tuple[np.ndarray, ...]:
    return random_states(robot, n_states, np.random.default_rng(0))


def inertia_range(reg: Regressor, n_states: int = N_STATES) -> tuple[np.ndarray, ...]:
    """Statistics of M(q) over random states within the position limits (seed 0):
    (M_i = min_q 1/(M⁻¹)_ii — joint i's effective inertia with every other joint free —,
    max_q M_ii, and the stack of M⁻¹ of shape (n_states, N, N))."""
    q, _, _ = _states(reg.robot, n_states)
    Minv = np.empty((n_states, reg.n, reg.n))
    diag = np.empty((n_states, reg.n))
    for i, qk in enumerate(q):
        M = reg.mass_matrix(qk)
        diag[i] = np.diag(M)
        Minv[i] = np.linalg.inv(M)
    eff = 1.0 / np.einsum("sii->si", Minv)
    return eff.min(axis=0), diag.max(axis=0), Minv


def feedback_gains(reg: Regressor, h: float) -> np.ndarray:
    """k_i of the module doc: the paper's bandwidth, capped per joint by the discrete loop
    and the effort limit, then scaled down together if h λ_max(M⁻¹ K) > :data:`KAPPA_LOOP`."""
    m_eff, m_diag, Minv = inertia_range(reg)
    effort = reg.robot.effort_limit
    k = np.minimum(OMEGA_K * float(m_diag.max()), KAPPA * m_eff / h)
    k = np.where(effort > 0, np.minimum(k, effort / R_SAT), k)
    worst = max(float(np.linalg.eigvals(Mi * k).real.max()) for Mi in Minv) * h
    return k * min(1.0, KAPPA_LOOP / worst)


def column_scales(reg: Regressor) -> np.ndarray:
    """s_j = RMS over random states of ‖Y1[:, j]‖ (the torque vector per unit of parameter
    j); 1 where a column is 0."""
    Y = reg.Y1_batch(*_states(reg.robot))
    s = np.sqrt(np.mean(np.sum(Y**2, axis=1), axis=0))
    return np.where(s > 0, s, 1.0)


def adaptation_gain(reg: Regressor, k: np.ndarray, scales: np.ndarray) -> float:
    """γ₀: the largest gain for which the gradient loop M ṙ = −K r + Y θ̃, θ̃̇ = −Γ Yᵀ r,
    Γ = γ₀ diag(1/s²), is critically damped or slower at every reference state:
    γ₀ λ_max(M^-½ Y diag(1/s²) Yᵀ M^-½) <= λ_min(M^-½ K M^-½)² / 4."""
    q, dq, ddq = _states(reg.robot)
    best = math.inf
    for i in range(q.shape[0]):
        L = np.linalg.cholesky(reg.mass_matrix(q[i]))
        Y = np.linalg.solve(L, reg.Y1(q[i], dq[i], ddq[i]) / scales)
        Kn = np.linalg.solve(L, np.linalg.solve(L, np.diag(k)).T)
        kmin = float(np.linalg.eigvalsh(0.5 * (Kn + Kn.T))[0])
        best = min(best, kmin**2 / (4.0 * float(np.linalg.eigvalsh(Y @ Y.T)[-1])))
    return best


def default_gains(
    reg: Regressor,
    rate: float = 1000.0,
    *,
    window: float = 0.2,
    policy: StackPolicy | None = None,
) -> Gains:
    """The default gains of ``reg``'s robot and parameterization: the paper's Table 1 for its
    θ, else scaled from the robot's M(q), effort limits and the control rate (module doc)."""
    policy = policy or StackPolicy()
    if reg.param.kind == "paper":
        return Gains(window=window, policy=policy)
    if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate = {rate!r} Hz must be > 0")
    h = 1.0 / float(rate)
    k = feedback_gains(reg, h)
    s = column_scales(reg)
    gamma0 = adaptation_gain(reg, k, s)
    k_icl = ICL_RATE / (gamma0 * policy.data_gain * window**2)
    return Gains(
        k=tuple(float(x) for x in k),
        alpha=1.0,
        gamma=tuple(float(x) for x in gamma0 / s**2),
        k_icl=float(k_icl),
        window=window,
        policy=policy,
    )
