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
    """Periods per window, n = Δt / h.

    Raises:
        ValueError: h <= 0, or Δt not a whole number (>= 1) of periods (to :data:`WINDOW_TOL`).
    """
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


# --- eigenvalue tests ----------------------------------------------------------------------------


def lambda_min(S: np.ndarray) -> float:
    """Smallest eigenvalue of a symmetric matrix."""
    return float(np.linalg.eigvalsh(S)[0])


def is_excited(S: np.ndarray, threshold: float) -> bool:
    """λ_min(S) >= threshold, by a Cholesky factorization of S − threshold·I (the test the
    stack runs after every point)."""
    S = np.ascontiguousarray(S, dtype=float)
    return bool(_k.is_above(S, float(threshold), np.empty_like(S), np.empty_like(S)))


def excitation_time(t: np.ndarray, lam: np.ndarray, threshold: float) -> float | None:
    """First time at which λ_min reaches ``threshold`` (``None`` if never). λ_min of a growing
    stack never decreases, so this is also the time from which it stays above."""
    hit = np.flatnonzero(np.asarray(lam) >= threshold)
    return float(np.asarray(t)[hit[0]]) if hit.size else None


# --- the stack policy and the stack's data --------------------------------------------------------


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
        skip_reversals: Leave out, from each window, the rows (joints) whose velocity changes
            sign inside it (the whole window if every row does). Near q̇ = 0 Coulomb friction
            is set-valued (stiction, or chattering of the sgn(q̇) feed-forward), so samples
            cannot integrate it, and the unknown friction torque is in that joint's row of
            𝒯 only: such rows carry errors that a cumulative stack would keep forever, while
            the other joint's row stays exact (so a joint held still does not starve the
            stack). ``None``: on for ``"cumulative"``, off for ``"paper"`` (which takes every
            sample).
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
    """The normal equations of the ICL data: S = Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ, b = Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ.

    The first ``n_theta`` columns are the model's parameters (θ's 9 by default); ``extra``
    names nuisance columns appended after them (e.g. a torque-sensor offset per joint, whose
    𝒴 column is Δt on its joint's row).

    Attributes:
        S: Shape (n_theta + k, n_theta + k).
        b: Shape (n_theta + k,).
        points: Number of data points (windows) in the sums.
        extra: Names of the k nuisance columns, SI unit in the name.
        tss: Σ wᵢ 𝒯ᵢᵀ𝒯ᵢ if known (with ``rows``, gives the residual variance).
        weight: The weight w of each point.
        overlap: Points per independent window (n when every sample ends a window of n
            periods): the residuals of overlapping windows are correlated.
        rows: Rows (joint equations) in the sums, if known (``None``: unknown).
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


# --- the workspace -------------------------------------------------------------------------------


class Workspace:
    """The preallocated state of a window, a stack and an update law (see
    :mod:`rassor_pin.control._icl_kernels` for the layout).

    Args:
        n_joints: Rows of 𝒴.
        n_params: Columns of 𝒴.
        n: Periods per window.
        dt: Sample period h [s].
        coulomb_columns: Column of each joint's Coulomb term (``-1``: none).
    """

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
        n, (nj, npar) = self.n, self.shape
        for name, shape in (
            ("P", (n + 1, nj, npar)),
            ("dY", (n, nj, npar)),
            ("dT", (n, nj)),
            ("cross", (n, nj)),
            ("sumY", (nj, npar)),
            ("sumT", (nj,)),
            ("prevY4", (nj, npar)),
            ("prevdq", (nj,)),
        ):
            self.view(name, *shape)[...] = 0.0
        self.i[[_k.H_COUNT, _k.H_HAS_PREV]] = 0
        self.i[_k.O_END : _k.O_END + nj] = 0


# --- the streaming window -------------------------------------------------------------------------


class IntegralWindow:
    """The moving integral window of length Δt over fixed-rate samples (eqs 19–25).

    O(1) work per sample: rings of the last n + 1 momentum regressors and of the last n
    per-period integrals of Y4 and τ, with running sums refreshed once per window.

    Args:
        window: Δt [s].
        dt: Sample period h [s]; Δt must be a whole number of periods.
        n_joints, n_params: Shape of 𝒴 (default the paper's 2 × 9).
        coulomb_columns: Column of each joint's Coulomb term (default θ's f_s1, f_s2).
        workspace: Share this workspace (an :class:`ICLEstimator`'s); a new one by default.

    Raises:
        ValueError: Δt < h or not a multiple of h.
    """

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
        """Whether the last push gave a point: more than Δt of data (t > Δt in eq. 19)."""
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
        """Add the sample at t_k; returns copies of (𝒴_k, 𝒯_k) once t_k > Δt.

        Args:
            momentum: Regressor of M(q_k) q̇_k, shape (n_joints, n_params).
            Y4: Y4(q_k, q̇_k), same shape.
            dq: q̇_k [rad/s] (for locating friction sign changes).
            tau_interval: Torque applied over [t_{k−1}, t_k] [N·m] (ignored for k = 0).
        """
        args = [np.ascontiguousarray(x, dtype=float) for x in (momentum, Y4, dq, tau_interval)]
        if self.push_inplace(*args):
            return self.calY.copy(), self.calT.copy()
        return None

    def reset(self) -> None:
        """Empty the window (e.g. at a gap in a log)."""
        self.ws.reset_window()


# --- the history stack ----------------------------------------------------------------------------


class HistoryStack:
    """Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ over the selected data points (eq. 26).

    Every point of a policy has the same weight w (:meth:`StackPolicy.weight`), so the
    unweighted sums are kept and scaled on demand.

    Args:
        policy: Which points enter, with which weight.
        dt: Sample period h [s].
        n_joints, n_params: Shape of 𝒴 (default the paper's 2 × 9).
        workspace: Share this workspace (an :class:`ICLEstimator`'s); a new one by default.
    """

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
        """Offer the point (𝒴, 𝒯) taken at time t [s]; returns whether it was added.

        ``rows`` (bool per joint) keeps only those rows. The excitation time is the first t
        at which λ_min(S) >= lambda_stop (tested by a Cholesky factorization of S − λ_stop I,
        :func:`is_excited`); the paper policy freezes there.
        """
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


# --- the update law -------------------------------------------------------------------------------


class ICLEstimator:
    """θ̂ under the update law (26), one control period at a time, in one workspace.

    Args:
        gamma: Γ, positive definite, shape (n_params, n_params).
        k_icl: k_icl > 0.
        window: Δt [s].
        dt: Control period h [s].
        policy: History-stack policy.
        theta0: θ̂(0), shape (n_params,).
        implicit: Integrate the ICL term implicitly (default). ``False`` gives explicit
            (forward) Euler, kept for comparison: it diverges once the stack is large.
        n_joints: Rows of 𝒴 (default 2).
        coulomb_columns: Column of each joint's Coulomb term (default θ's f_s1, f_s2).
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
        """Add the sample at t [s] and advance θ̂ over one period; returns θ̂(t + h) (the
        estimator's own array, updated in place: copy it to keep it).

        All arrays must be contiguous float64 (the controller's workspace is).

        Args:
            t: Sample time [s].
            momentum: M(q) q̇ regressor at t, shape (n_joints, n_params).
            Y4: Y4(q, q̇) at t, same shape.
            dq: Measured q̇ at t [rad/s].
            tau_interval: Torque applied over the previous period [N·m].
            gradient: Y2ᵀ r at t, shape (n_params,) (the tracking-error term of eq. 26).

        Raises:
            numpy.linalg.LinAlgError: Γ⁻¹ + h k_icl S is not positive definite.
        """
        ws = self.ws
        if not _k.icl_step(ws.f, ws.i, momentum, Y4, dq, tau_interval, gradient):
            raise np.linalg.LinAlgError("Γ⁻¹ + h k_icl S is not positive definite")
        if ws.i[_k.H_REACHED]:
            self.stack.excitation_time = t
        return self.theta_hat

    def reset_window(self) -> None:
        """Empty the integral window (a gap in the data); stack and θ̂ are kept."""
        self.ws.reset_window()
