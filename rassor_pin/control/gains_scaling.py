"""Gains of the general controller, and defaults scaled from the robot itself.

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
  :class:`GeneralGains` () is the paper's Table 1 for whoever wants it.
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
* Δt = 0.2 s and the cumulative policy (data_gain 1e5 /s) as the 2-joint route.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..dynamics.base_params import BaseParameters, random_states
from .icl import StackPolicy

__all__ = [
    "ICL_RATE",
    "KAPPA",
    "OMEGA_K",
    "R_SAT",
    "GeneralGains",
    "default_gains",
    "inertia_range",
]

PAPER_K = 50.0
"""The paper's feedback gain k [N·m·s/rad] (Table 1)."""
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


def _gains_number(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} = {value!r} must be a finite number")
    if value <= 0:
        raise ValueError(f"{name} = {value!r} must be > 0")
    return float(value)


@dataclass(frozen=True)
class GeneralGains:
    """Gains of :class:`~rassor_pin.control.general_controller.GeneralICLController`.

    Attributes:
        k: Feedback gain: one number for every joint, or one per joint [N·m·s/rad or N·s/m].
        alpha: α of r = ė + α e [1/s].
        gamma: Γ: a scalar (γ I), p diagonal entries, or a p×p matrix (p base parameters).
        k_icl: k_icl of the ICL term.
        window: Δt of the integral window [s].
        policy: History-stack policy.
    """

    k: float | tuple[float, ...] = PAPER_K
    alpha: float = 1.0
    gamma: float | tuple[float, ...] | tuple[tuple[float, ...], ...] = 50.0
    k_icl: float = 0.05
    window: float = 0.2
    policy: StackPolicy = field(default_factory=StackPolicy)

    def __post_init__(self) -> None:
        for name in ("alpha", "k_icl", "window"):
            _gains_number(name, getattr(self, name))
        ks = (self.k,) if isinstance(self.k, int | float) else tuple(self.k)
        for i, k in enumerate(ks):
            _gains_number(f"k[{i}]", k)

    def k_vector(self, n: int) -> np.ndarray:
        """K's diagonal for n joints."""
        if isinstance(self.k, int | float):
            return np.full(n, float(self.k))
        k = np.asarray(self.k, dtype=float)
        if k.shape != (n,):
            raise ValueError(f"k has {k.size} entries; the robot has {n} joints")
        return k

    def gamma_matrix(self, p: int) -> np.ndarray:
        """Γ as a p×p matrix; checks it is symmetric positive definite."""
        g = np.asarray(self.gamma, dtype=float)
        if g.ndim == 0:
            G = float(g) * np.eye(p)
        elif g.shape == (p,):
            G = np.diag(g)
        elif g.shape == (p, p):
            G = g
        else:
            raise ValueError(f"gamma must be a scalar, {p} numbers or {p}×{p}, got {g.shape}")
        if not np.allclose(G, G.T) or np.linalg.eigvalsh(0.5 * (G + G.T))[0] <= 0:
            raise ValueError("gamma (Γ) must be symmetric positive definite")
        return G

    def to_dict(self) -> dict[str, Any]:
        """The scenario-file form of ``[gains]``."""
        out: dict[str, Any] = {
            "k": self.k if isinstance(self.k, int | float) else list(self.k),
            "alpha": self.alpha,
            "gamma": self.gamma if isinstance(self.gamma, int | float) else _tolist(self.gamma),
            "k_icl": self.k_icl,
            "window": self.window,
            "policy": self.policy.name,
            "lambda_stop": self.policy.lambda_stop,
            "data_gain": self.policy.data_gain,
        }
        if self.policy.skip_reversals is not None:
            out["skip_reversals"] = self.policy.skip_reversals
        return out


def _tolist(x: Sequence[Any]) -> Any:
    return np.asarray(x, dtype=float).tolist()


def inertia_range(base: BaseParameters, n_states: int = N_STATES) -> tuple[np.ndarray, ...]:
    """Statistics of M(q) over random states within the position limits (seed 0):
    (M_i = min_q 1/(M⁻¹)_ii — joint i's effective inertia with every other joint free —,
    max_q M_ii, and the stack of M⁻¹ of shape (n_states, N, N))."""
    import pinocchio as pin

    robot = base.robot
    q, _, _ = _reference_states(base, n_states)
    data = robot.model.createData()
    Minv = np.empty((n_states, robot.nv, robot.nv))
    diag = np.empty((n_states, robot.nv))
    for i, qk in enumerate(q):
        M = pin.crba(robot.model, data, qk)
        M = np.triu(M) + np.triu(M, 1).T
        diag[i] = np.diag(M)
        Minv[i] = np.linalg.inv(M)
    eff = 1.0 / np.einsum("sii->si", Minv)
    return eff.min(axis=0), diag.max(axis=0), Minv


def feedback_gains(base: BaseParameters, h: float) -> np.ndarray:
    """k_i of the module doc: the paper's bandwidth, capped per joint by the discrete loop
    and the effort limit, then scaled down together if h λ_max(M⁻¹ K) > :data:`KAPPA_LOOP`."""
    m_eff, m_diag, Minv = inertia_range(base)
    effort = np.asarray(base.robot.effort_limit, dtype=float)
    k = np.minimum(OMEGA_K * float(m_diag.max()), KAPPA * m_eff / h)
    k = np.where(effort > 0, np.minimum(k, effort / R_SAT), k)
    worst = max(float(np.linalg.eigvals(Mi * k).real.max()) for Mi in Minv) * h
    return k * min(1.0, KAPPA_LOOP / worst)


def _reference_states(base: BaseParameters, n_states: int) -> tuple[np.ndarray, ...]:
    q, dq, ddq = random_states(base.robot, n_states, np.random.default_rng(0))
    return q, dq, ddq


def column_scales(base: BaseParameters, n_states: int = N_STATES) -> np.ndarray:
    """s_j = RMS over random states of ‖Y1[:, j]‖ (the torque vector per unit of base
    parameter j); 1 where a column is 0."""
    from ..dynamics.general import GeneralRegressor

    Y = GeneralRegressor(base).Y1_batch(*_reference_states(base, n_states))
    s = np.sqrt(np.mean(np.sum(Y**2, axis=1), axis=0))
    return np.where(s > 0, s, 1.0)


def adaptation_gain(base: BaseParameters, k: np.ndarray, scales: np.ndarray) -> float:
    """γ₀: the largest gain for which the gradient loop M ṙ = −K r + Y θ̃, θ̃̇ = −Γ Yᵀ r,
    Γ = γ₀ diag(1/s²), is critically damped or slower at every reference state:
    γ₀ λ_max(M^-½ Y diag(1/s²) Yᵀ M^-½) <= λ_min(M^-½ K M^-½)² / 4."""
    import pinocchio as pin

    from ..dynamics.general import GeneralRegressor

    q, dq, ddq = _reference_states(base, N_STATES)
    reg = GeneralRegressor(base)
    data = base.robot.model.createData()
    best = math.inf
    for i in range(q.shape[0]):
        M = pin.crba(base.robot.model, data, q[i])
        M = np.triu(M) + np.triu(M, 1).T
        L = np.linalg.cholesky(M)
        Y = np.linalg.solve(L, reg.Y1(q[i], dq[i], ddq[i]) / scales)
        Kn = np.linalg.solve(L, np.linalg.solve(L, np.diag(k)).T)
        kmin = float(np.linalg.eigvalsh(0.5 * (Kn + Kn.T))[0])
        best = min(best, kmin**2 / (4.0 * float(np.linalg.eigvalsh(Y @ Y.T)[-1])))
    return best


def default_gains(
    base: BaseParameters,
    rate: float = 1000.0,
    *,
    window: float = 0.2,
    policy: StackPolicy | None = None,
) -> GeneralGains:
    """Gains scaled from the robot's M(q), effort limits and the control rate (module doc)."""
    h = 1.0 / _gains_number("rate", rate)
    k = feedback_gains(base, h)
    s = column_scales(base)
    gamma0 = adaptation_gain(base, k, s)
    policy = policy or StackPolicy()
    k_icl = ICL_RATE / (gamma0 * policy.data_gain * window**2)
    return GeneralGains(
        k=tuple(float(x) for x in k),
        alpha=1.0,
        gamma=tuple(float(x) for x in gamma0 / s**2),
        k_icl=float(k_icl),
        window=window,
        policy=policy,
    )
