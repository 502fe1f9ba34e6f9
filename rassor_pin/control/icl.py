"""Integral concurrent learning (paper §III): the integral window, the history stack and the
update law (26). The one implementation of the ICL maths; every other module (the offline
replays of :mod:`rassor_pin.estimation`, the excitation design of :mod:`rassor_pin.design`)
calls it.

* :class:`IntegralWindow` turns samples into (𝒴, 𝒯) over the last Δt (eqs 19–25) without
  q̈: 𝒴(t) = Y3(q(t), q̇(t), q(t − Δt), q̇(t − Δt)) + ∫ Y4 dσ, 𝒯(t) = ∫ τ dσ, for t > Δt
  (eq. 19: 𝒴 = 0 on [0, Δt], so the first point is the window ending one period after Δt).
  :func:`window_batch` is its vectorized twin for recorded data (tested equal).
* :class:`HistoryStack` accumulates Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ under a
  :class:`StackPolicy`, and watches λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ}; :meth:`HistoryStack.snapshot` gives the
  :class:`StackData` the estimators read.
* :class:`ICLEstimator` integrates θ̂̇ = Γ Y2ᵀ r + k_icl Γ Σ 𝒴ᵢᵀ(𝒯ᵢ − 𝒴ᵢ θ̂) (eq. 26) with
  the linear ICL term implicit (backward Euler), so it is stable for any stack size, data
  rate and duration: as data accumulates k_icl Γ Σ grows without bound and an explicit step
  h would diverge once h·k_icl·λ_max(Γ Σ) > 2.

Quadrature: τ is held constant over each control period (zero-order hold), so
∫ τ = h Σ τ_j is exact. Y4 is integrated by the trapezoidal rule, except the Coulomb columns
sgn(q̇), which are integrated exactly for a q̇ linear between samples (a sign change inside a
period is located, instead of being averaged to 0): :func:`coulomb_integrals`.

Shapes are general: ``n_joints`` rows (joints) and ``n_params`` columns, with the Coulomb
column of each joint given (default: the paper's θ, 2 × 9, columns
:data:`rassor_pin.params.COULOMB_COLUMNS`). The streaming classes work in one preallocated
:class:`Workspace`: a control step allocates nothing. The vectorized twins live in
:mod:`rassor_pin.control.icl_batch`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..params import COULOMB_COLUMNS, N_JOINTS, N_THETA
from . import _icl_kernels as _k
from .icl_batch import (
    coulomb_integrals,
    mask_reversals,
    sign_changes,
    window_batch,
    window_reversals,
)

__all__ = [
    "POLICIES",
    "HistoryStack",
    "ICLEstimator",
    "IntegralWindow",
    "StackData",
    "StackPolicy",
    "Workspace",
    "coulomb_integrals",
    "excitation_time",
    "is_excited",
    "lambda_min",
    "mask_reversals",
    "sign_changes",
    "window_batch",
    "window_reversals",
    "window_samples",
]

POLICIES = ("paper", "cumulative")
"""Names of the history-stack policies, see :class:`StackPolicy`."""

WINDOW_TOL = 1e-9
"""Relative tolerance to which Δt must be a whole number of sample periods."""


def window_samples(window: float, dt: float) -> int:
    """Periods per window, n = Δt / h; ValueError if h <= 0 or Δt is not a whole number (>= 1)
    of periods (to :data:`WINDOW_TOL`)."""
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"sample period dt = {dt!r} s must be > 0")
    if not (window > 0 and math.isfinite(window)):
        raise ValueError(f"window Δt = {window!r} s must be > 0")
    n = round(window / dt)
    if n < 1 or abs(n * dt - window) > WINDOW_TOL * max(window, dt):
        raise ValueError(
            f"window Δt = {window!r} s must be a whole number (>= 1) of sample periods "
            f"dt = {dt!r} s; choose Δt = {max(n, 1) * dt:g} s or another rate"
        )
    return int(n)


def lambda_min(S: np.ndarray) -> float:
    """Smallest eigenvalue of a symmetric matrix."""
    return float(np.linalg.eigvalsh(S)[0])


def is_excited(S: np.ndarray, threshold: float) -> bool:
    """λ_min(S) >= threshold, by a Cholesky factorization of S − threshold·I (the test the
    stack runs after every point)."""
    n = np.shape(S)[0]
    buf = np.zeros(3 * n * n)
    buf[: n * n] = np.ravel(S)
    return bool(_k.is_above(buf, 0, float(threshold), n * n, 2 * n * n, n))


def excitation_time(t: np.ndarray, lam: np.ndarray, threshold: float) -> float | None:
    """First time at which λ_min reaches ``threshold`` (``None`` if never). λ_min of a growing
    stack never decreases, so this is also the time from which it stays above."""
    hit = np.flatnonzero(np.asarray(lam) >= threshold)
    return float(np.asarray(t)[hit[0]]) if hit.size else None


@dataclass(frozen=True)
class StackPolicy:
    """How data enter the history stack.

    ``"paper"``: a point every sample, of weight 1, until λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ} reaches
    ``lambda_stop`` (units of Σ), then frozen (§V). ``"cumulative"`` (default, meant for the
    implicit update): a point every sample of weight ``data_gain``·h [1/s · s], so Σ is a time
    integral independent of the data rate, never frozen (``lambda_stop`` only marks the
    excitation time). ``skip_reversals`` leaves out of each window the rows of joints whose
    q̇ changes sign inside it: near q̇ = 0 Coulomb friction is set-valued (stiction, chattering
    sgn(q̇) feed-forward) and cannot be integrated from samples, and its error sits in that
    joint's row of 𝒯 only, which a cumulative stack would keep forever; the other rows stay
    exact. ``None``: on for ``"cumulative"``, off for ``"paper"``.
    """

    name: str = "cumulative"
    lambda_stop: float = 20.0
    data_gain: float = 1e5
    skip_reversals: bool | None = None

    def __post_init__(self) -> None:
        if self.name not in POLICIES:
            raise ValueError(f"policy {self.name!r} is not one of {POLICIES}")
        if not (self.lambda_stop > 0 and math.isfinite(self.lambda_stop)):
            raise ValueError(f"lambda_stop = {self.lambda_stop!r} must be > 0")
        if not (self.data_gain > 0 and math.isfinite(self.data_gain)):
            raise ValueError(f"data_gain = {self.data_gain!r} 1/s must be > 0")

    @property
    def skips_reversals(self) -> bool:
        """Whether rows containing a velocity reversal are left out."""
        if self.skip_reversals is None:
            return self.name != "paper"
        return self.skip_reversals

    @property
    def freezes(self) -> bool:
        """Whether the stack stops taking data once excited (the paper policy)."""
        return self.name == "paper"

    def weight(self, h: float) -> float:
        """Weight w of each point at sample period h [s]: 1 (paper) or data_gain·h."""
        return 1.0 if self.name == "paper" else self.data_gain * h

    def reached(self, lam: float) -> bool:
        """Whether λ_min = ``lam`` of the weighted stack has reached ``lambda_stop``."""
        return lam >= self.lambda_stop


@dataclass(frozen=True, eq=False)
class StackData:
    """The normal equations of the ICL data: S = Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ, b = Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ over ``points``
    windows of weight ``weight``. The first ``n_theta`` columns are the model's parameters;
    ``extra`` names k nuisance columns after them (SI unit in the name; e.g. a torque offset per
    joint, 𝒴 column Δt on its row). ``tss`` = Σ wᵢ 𝒯ᵢᵀ𝒯ᵢ and ``rows`` (joint equations in the
    sums) give the residual variance when known; ``overlap``: points per independent window
    (n when every sample ends a window of n periods: overlapping residuals are correlated).
    """

    S: np.ndarray
    b: np.ndarray
    points: int
    extra: tuple[str, ...] = ()
    tss: float | None = None
    weight: float = 1.0
    overlap: float = 1.0
    rows: int | None = None

    def __post_init__(self) -> None:
        n = self.S.shape[0] if self.S.ndim == 2 else -1
        if self.S.shape != (n, n) or self.b.shape != (n,) or n <= len(self.extra):
            raise ValueError(
                f"stack S {self.S.shape} and b {self.b.shape} do not match a square system "
                f"with {len(self.extra)} extra columns {self.extra}"
            )

    @property
    def n_theta(self) -> int:
        """Columns of the model's parameters (before the nuisance columns)."""
        return self.S.shape[0] - len(self.extra)

    def theta_block(self) -> StackData:
        """The stack without its nuisance columns."""
        if not self.extra:
            return self
        k = self.n_theta
        return dataclasses.replace(self, S=self.S[:k, :k].copy(), b=self.b[:k].copy(), extra=())

    def lambda_min(self) -> float:
        """λ_min of the θ block."""
        k = self.n_theta
        return lambda_min(self.S[:k, :k])


class Workspace:
    """The preallocated state of a window, a stack and an update law (layout:
    :mod:`rassor_pin.control._icl_kernels`): 𝒴 of n_joints × n_params, n periods per window,
    sample period dt [s], the column of each joint's Coulomb term (``-1``: none)."""

    def __init__(
        self, n_joints: int, n_params: int, n: int, dt: float, coulomb_columns: Sequence[int]
    ) -> None:
        cols = np.asarray(coulomb_columns, dtype=np.int64).reshape(-1)
        if cols.size != n_joints or np.any(cols >= n_params) or np.any(cols < -1):
            raise ValueError(
                f"coulomb_columns {cols.tolist()} must give one column in [-1, {n_params}) "
                f"per joint ({n_joints} joints)"
            )
        starts = _k.offsets(n_joints, n_params, n)
        self.f = np.zeros(int(starts[-1]))
        self.i = np.zeros(_k.O_END + 2 * n_joints, dtype=np.int64)
        self.i[[_k.H_NJ, _k.H_NP, _k.H_N]] = (n_joints, n_params, n)
        self.i[_k.O_FIRST : _k.O_END] = starts[:-1]
        self.i[_k.O_END + n_joints :] = cols
        self.i[_k.H_CHECK] = 1
        self.f[_k.F_H] = dt
        self.shape = (n_joints, n_params)
        self.n = n
        self._starts = starts

    def view(self, name: str, *shape: int) -> np.ndarray:
        """The region ``name`` of the float buffer, as an array of ``shape`` (a view)."""
        k = _k.REGIONS.index(name)
        return self.f[self._starts[k] : self._starts[k + 1]].reshape(shape)

    def reversals(self) -> np.ndarray:
        """Per joint, the periods inside the current window in which q̇ changed sign (a copy)."""
        nj = self.shape[0]
        return self.i[_k.O_END : _k.O_END + nj].copy()

    def reset_window(self) -> None:
        """Empty the integral window (a new log segment); the stack is kept."""
        self.f[self._starts[0] : self._starts[_k.REGIONS.index("calY")]] = 0.0  # P … prevdq
        self.i[[_k.H_COUNT, _k.H_HAS_PREV]] = 0
        self.i[_k.O_END : _k.O_END + self.shape[0]] = 0


class IntegralWindow:
    """The moving integral window of length Δt [s] over samples every dt [s] (eqs 19–25; Δt a
    whole number of periods, else ValueError): O(1) work per sample (rings of the last n + 1
    momentum regressors and of the last n per-period integrals, running sums refreshed once
    per window). 𝒴 is n_joints × n_params (default the paper's 2 × 9, Coulomb columns θ's f_s1,
    f_s2); ``workspace`` shares an :class:`ICLEstimator`'s."""

    def __init__(
        self,
        window: float,
        dt: float,
        n_joints: int = N_JOINTS,
        n_params: int = N_THETA,
        coulomb_columns: Sequence[int] = COULOMB_COLUMNS,
        workspace: Workspace | None = None,
    ) -> None:
        n = window_samples(window, dt)
        self.window = float(window)
        self.dt = float(dt)
        self.n = n
        self.ws = workspace or Workspace(n_joints, n_params, n, dt, coulomb_columns)
        nj, npar = self.ws.shape
        self.calY = self.ws.view("calY", nj, npar)
        """𝒴 of the last full window (a view, overwritten by the next push)."""
        self.calT = self.ws.view("calT", nj)
        """𝒯 of the last full window (a view)."""

    @property
    def count(self) -> int:
        """Samples pushed."""
        return int(self.ws.i[_k.H_COUNT])

    @property
    def reversals(self) -> int:
        """Periods inside the current window in which a joint's q̇ changed sign, summed over
        the joints."""
        return int(self.ws.reversals().sum())

    @property
    def reversals_per_joint(self) -> tuple[int, ...]:
        """The same per joint."""
        return tuple(int(x) for x in self.ws.reversals())

    @property
    def full(self) -> bool:
        """Whether the last push gave a point (t > Δt in eq. 19)."""
        return self.count > self.n + 1

    def push_inplace(
        self, momentum: np.ndarray, Y4: np.ndarray, dq: np.ndarray, tau_interval: np.ndarray
    ) -> bool:
        """Like :meth:`push`, leaving (𝒴, 𝒯) in :attr:`calY`, :attr:`calT`; returns
        whether they hold a window."""
        return bool(_k.window_push(self.ws.f, self.ws.i, momentum, Y4, dq, tau_interval))

    def push(
        self, momentum: np.ndarray, Y4: np.ndarray, dq: np.ndarray, tau_interval: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Add the sample at t_k: the regressors of M(q_k) q̇_k and Y4(q_k, q̇_k) (n_joints,
        n_params), q̇_k and the torque applied over [t_{k−1}, t_k] (ignored for k = 0); returns
        copies of (𝒴_k, 𝒯_k) once t_k > Δt."""
        args = [np.ascontiguousarray(x, dtype=float) for x in (momentum, Y4, dq, tau_interval)]
        if self.push_inplace(*args):
            return self.calY.copy(), self.calT.copy()
        return None

    def reset(self) -> None:
        """Empty the window (e.g. at a gap in a log)."""
        self.ws.reset_window()


class HistoryStack:
    """Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ over the points a policy takes at sample period dt [s]
    (eq. 26). Every point has the same weight w (:meth:`StackPolicy.weight`), so the unweighted
    sums are kept and scaled on demand. ``workspace`` shares an :class:`ICLEstimator`'s."""

    def __init__(
        self,
        policy: StackPolicy,
        dt: float,
        n_joints: int = N_JOINTS,
        n_params: int = N_THETA,
        workspace: Workspace | None = None,
    ) -> None:
        self.policy = policy
        self.dt = dt
        self.weight = policy.weight(dt)
        self.ws = workspace or Workspace(n_joints, n_params, 1, dt, [-1] * n_joints)
        nj, npar = self.ws.shape
        self.S_raw = self.ws.view("S", npar, npar)
        """Unweighted Σ 𝒴ᵢᵀ𝒴ᵢ (a view of the workspace)."""
        self.b_raw = self.ws.view("b", npar)
        """Unweighted Σ 𝒴ᵢᵀ𝒯ᵢ (a view)."""
        self.excitation_time: float | None = None
        self.ws.f[_k.F_STOP] = policy.lambda_stop / self.weight
        self.ws.i[_k.H_FREEZE] = int(policy.freezes)
        self.ws.i[_k.H_SKIP] = int(policy.skips_reversals)
        self._keep = np.ones(nj, dtype=np.bool_)

    @property
    def points(self) -> int:
        """Points added."""
        return int(self.ws.i[_k.H_POINTS])

    @property
    def frozen(self) -> bool:
        """Whether the stack takes no more data (the paper policy, once excited)."""
        return bool(self.ws.i[_k.H_FROZEN])

    @property
    def S(self) -> np.ndarray:
        """Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ, shape (n_params, n_params)."""
        return self.weight * self.S_raw

    @property
    def b(self) -> np.ndarray:
        """Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ, shape (n_params,)."""
        return self.weight * self.b_raw

    def add(
        self, calY: np.ndarray, calT: np.ndarray, t: float, rows: np.ndarray | None = None
    ) -> bool:
        """Offer the point (𝒴, 𝒯) taken at time t [s], only the ``rows`` (bool per joint) if
        given; returns whether it was added. The excitation time is the first t at which
        λ_min(S) >= lambda_stop (:func:`is_excited`); the paper policy freezes there."""
        keep = self._keep if rows is None else np.asarray(rows, dtype=np.bool_)
        calY = np.ascontiguousarray(calY, dtype=float)
        calT = np.ascontiguousarray(calT, dtype=float)
        added = bool(_k.stack_add(self.ws.f, self.ws.i, calY, calT, keep))
        self.note_time(t)
        return added

    def note_time(self, t: float) -> None:
        """Record t as the excitation time if the last point reached the threshold."""
        if self.ws.i[_k.H_REACHED]:
            self.excitation_time = t

    def lambda_min(self) -> float:
        """λ_min{Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ}."""
        return self.weight * lambda_min(self.S_raw)

    def residual(self, theta: np.ndarray) -> np.ndarray:
        """Σ wᵢ 𝒴ᵢᵀ(𝒯ᵢ − 𝒴ᵢ θ) = b − S θ (the ICL term of eq. 26 before k_icl Γ)."""
        return self.weight * (self.b_raw - self.S_raw @ theta)

    def snapshot(self) -> StackData:
        """The weighted normal equations now, as :class:`StackData` (copies)."""
        return StackData(self.S, self.b, self.points, weight=self.weight)


class ICLEstimator:
    """θ̂ under the update law (26), one control period h = dt [s] at a time, in one workspace:
    Γ positive definite (p × p), k_icl > 0, window Δt [s], the stack policy, θ̂(0) (p,).
    ``implicit=False`` gives explicit Euler, kept for comparison (it diverges once the stack is
    large)."""

    def __init__(
        self,
        gamma: np.ndarray,
        k_icl: float,
        window: float,
        dt: float,
        policy: StackPolicy,
        theta0: np.ndarray,
        implicit: bool = True,
        n_joints: int = N_JOINTS,
        coulomb_columns: Sequence[int] = COULOMB_COLUMNS,
    ) -> None:
        gamma = np.asarray(gamma, dtype=float)
        npar = gamma.shape[0]
        self.k_icl = float(k_icl)
        self.dt = float(dt)
        self.implicit = implicit
        ws = Workspace(n_joints, npar, window_samples(window, dt), dt, coulomb_columns)
        self.ws = ws
        self.window = IntegralWindow(window, dt, workspace=ws)
        self.stack = HistoryStack(policy, dt, workspace=ws)
        self.gamma = ws.view("G", npar, npar)
        self.gamma[...] = gamma
        Ginv = np.linalg.inv(gamma)
        ws.view("Ginv", npar, npar)[...] = 0.5 * (Ginv + Ginv.T)
        self.theta_hat = ws.view("theta", npar)
        """θ̂ (a view of the workspace, updated in place by :meth:`update`)."""
        self.theta_hat[...] = np.asarray(theta0, dtype=float)
        ws.f[_k.F_HKW] = self.dt * self.k_icl * self.stack.weight
        ws.i[_k.H_IMPLICIT] = int(implicit)

    def update(
        self,
        t: float,
        momentum: np.ndarray,
        Y4: np.ndarray,
        dq: np.ndarray,
        tau_interval: np.ndarray,
        gradient: np.ndarray,
    ) -> np.ndarray:
        """Add the sample at t [s] (as :meth:`IntegralWindow.push`, contiguous float64) with
        the gradient Y2ᵀ r (p,) and advance θ̂ over one period; returns θ̂(t + h), the
        estimator's own array updated in place. LinAlgError if Γ⁻¹ + h k_icl S is not positive
        definite."""
        ws = self.ws
        if not _k.icl_step(ws.f, ws.i, momentum, Y4, dq, tau_interval, gradient):
            raise np.linalg.LinAlgError("Γ⁻¹ + h k_icl S is not positive definite")
        if ws.i[_k.H_REACHED]:
            self.stack.excitation_time = t
        return self.theta_hat

    def reset_window(self) -> None:
        """Empty the integral window (a gap in the data); stack and θ̂ are kept."""
        self.ws.reset_window()
