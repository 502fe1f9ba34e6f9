"""Rebuild a run's history stack offline from what the controller measured, optionally with
nuisance columns for torque-sensor errors.

A constant torque-sensor offset β_j on joint j enters 𝒯 = ∫ τ_meas as β_j Δt, a drift d_j t
as d_j ∫ σ dσ: 𝒯ᵢ = 𝒴ᵢ θ + [Δt e_j] β + [∫σ dσ e_j] d. The controller's own stack holds only
S = Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and b = Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ, which cannot be augmented afterwards (the cross sums
Σ wᵢ 𝒴ᵢ are missing), so :func:`rebuild_stack` replays the measured log (q_meas, q̇_meas,
τ_meas) with :func:`~rassor_pin.control.icl.window_batch` (the vectorized twin of the
controller's window) and the run's stack policy, and returns the augmented normal equations
as a :class:`~rassor_pin.control.icl.StackData`. Its θ block equals the controller's S, b (same
points, same weights; to rounding).

The replay is vectorized (:class:`~rassor_pin.dynamics.regressor.RegressorBlocks`, the same
blocks as :meth:`rassor_pin.dynamics.regressor.Regressor.basis`), the rest in numpy.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..control.icl import StackData, StackPolicy, is_excited, mask_reversals, window_batch
from ..dynamics.regressor import RegressorBlocks, batch_regressors
from ..model.loading import RobotModel

__all__ = [
    "DRIFT_COLUMNS",
    "OFFSET_COLUMNS",
    "MeasuredRun",
    "rebuild_stack",
    "window_data",
]


class _StackGains(Protocol):
    @property
    def window(self) -> float: ...
    @property
    def policy(self) -> StackPolicy: ...


class MeasuredRun(Protocol):
    """What a replay needs of a run: the robot, the ICL window and policy, and the measured
    log (a :class:`~rassor_pin.sim.simulation.SimulationResult` is one)."""

    @property
    def robot(self) -> RobotModel: ...
    @property
    def gains(self) -> _StackGains: ...
    @property
    def rate(self) -> float: ...
    @property
    def t(self) -> np.ndarray: ...
    @property
    def q_meas(self) -> np.ndarray: ...
    @property
    def dq_meas(self) -> np.ndarray: ...
    @property
    def tau_meas(self) -> np.ndarray: ...


OFFSET_COLUMNS = ("tau_offset1_Nm", "tau_offset2_Nm")
"""Names of the torque-offset nuisance columns [N·m]."""
DRIFT_COLUMNS = ("tau_drift1_Nm_per_s", "tau_drift2_Nm_per_s")
"""Names of the torque-drift nuisance columns [N·m/s]."""


def window_data(result: MeasuredRun) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every ICL data point (𝒴_k, 𝒯_k) of a run's measured log, as the controller formed it.

    Returns:
        (k, calY, calT, reversals): sample indices (m,), 𝒴 (m, 2, 9), 𝒯 (m, 2) [N·m·s] and,
        per joint, the number of intervals in each window with a velocity sign change (m, 2),
        for every sample k > n_window (t_k > Δt, eq. 19; before any policy selection).
    """
    h = 1.0 / float(result.rate)
    nw = round(result.gains.window / h)
    q = np.asarray(result.q_meas, dtype=float)
    v = np.asarray(result.dq_meas, dtype=float)
    tau = np.asarray(result.tau_meas, dtype=float).copy()
    tau[0] = 0.0
    n = q.shape[0]
    inertial, gravity = RegressorBlocks(result.robot)(q)
    P, Y4 = batch_regressors(inertial, gravity, v)
    ks = np.arange(nw + 1, n)
    # τ_meas[j] is the torque measured over [t_{j−1}, t_j]: the interval torques are τ_meas[1:]
    calY, calT, rev = window_batch(P, Y4, v, tau[1:], nw, h)
    return ks, calY, calT, rev


def rebuild_stack(result: MeasuredRun, *, offsets: bool = True, drift: bool = False) -> StackData:
    """The history stack of a run, rebuilt from its measured log, with nuisance columns.

    Args:
        result: A :class:`~rassor_pin.sim.simulation.SimulationResult` (or anything with ``robot``,
            ``gains``, ``rate``, ``t``, ``q_meas``, ``dq_meas``, ``tau_meas``).
        offsets: Append a constant torque-offset column per joint [N·m].
        drift: Append a linear torque-drift column per joint [N·m/s].

    Returns:
        S, b over 9 + k columns; ``extra`` names the k nuisance columns.
    """
    policy = result.gains.policy
    h = 1.0 / float(result.rate)
    nw = round(result.gains.window / h)
    ks, calY, calT, rev = window_data(result)
    rows = np.ones((ks.size, 2), dtype=bool)
    if policy.skips_reversals:
        calY, calT, rows, keep = mask_reversals(calY, calT, rev)
        ks, calY, calT, rows = ks[keep], calY[keep], calT[keep], rows[keep]
    weight = policy.weight(h)
    if policy.freezes and ks.size:
        last = _freeze_index(calY, weight, policy.lambda_stop)
        if last is not None:
            ks, calY, calT, rows = (
                ks[: last + 1],
                calY[: last + 1],
                calT[: last + 1],
                rows[: last + 1],
            )
    extra: tuple[str, ...] = ()
    cols = [calY]
    m = ks.size
    if offsets:
        extra += OFFSET_COLUMNS
        cols.append(np.eye(2)[None] * (nw * h) * rows[:, :, None])
    if drift:
        extra += DRIFT_COLUMNS
        t = np.asarray(result.t, dtype=float)
        ct = np.concatenate([[0.0], np.cumsum(t)])
        # τ_meas[j] is read at t_j and held over [t_{j−1}, t_j]: ∫ σ dσ ≈ h Σ t_j (exact for
        # the sensor model's drift d t_j).
        tint = h * (ct[ks + 1] - ct[ks + 1 - nw])
        cols.append(np.eye(2)[None] * tint[:, None, None] * rows[:, :, None])
    Ya = np.concatenate(cols, axis=2)
    S = weight * np.einsum("pri,prj->ij", Ya, Ya)
    b = weight * np.einsum("pri,pr->i", Ya, calT)
    tss = weight * float(np.einsum("pr,pr->", calT, calT))
    return StackData(S, b, int(m), extra, tss, weight)


def _freeze_index(calY: np.ndarray, weight: float, stop: float) -> int | None:
    """Index of the point at which a freezing stack reaches λ_min >= stop (λ_min of a growing
    stack never decreases, so a bisection finds it), or ``None`` if it never does."""
    cS = weight * np.cumsum(np.einsum("pri,prj->pij", calY, calY), axis=0)
    if not is_excited(cS[-1], stop):
        return None
    lo, hi = 0, cS.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if is_excited(cS[mid], stop):
            hi = mid
        else:
            lo = mid + 1
    return lo
