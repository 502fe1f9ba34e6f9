"""Rebuild a run's history stack offline from what the controller measured, optionally with
nuisance columns for torque-sensor errors.

A constant torque-sensor offset β_j on joint j enters 𝒯 = ∫ τ_meas as β_j Δt, a drift d_j t
as d_j ∫ σ dσ: 𝒯ᵢ = 𝒴ᵢ θ + [Δt e_j] β + [∫σ dσ e_j] d. The controller's own stack holds only
S = Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and b = Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ, which cannot be augmented afterwards (the cross sums
Σ wᵢ 𝒴ᵢ are missing), so :func:`rebuild_stack` replays the measured log (q_meas, q̇_meas,
τ_meas) with the arithmetic of :class:`~rassor_pin.icl.IntegralWindow` and the run's stack
policy and returns the augmented normal equations as a :class:`~rassor_pin.payload.StackData`.
Its θ block equals the controller's S, b (same points, same weights; to rounding).

The replay is vectorized: six Pinocchio regressor calls per sample (the same as
:meth:`rassor_pin.regressor.Regressor.basis`), the rest in numpy (~1 s for a 30 s run at 1 kHz).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from .payload import StackData
from .theta import N_THETA, coulomb_sign

__all__ = ["DRIFT_COLUMNS", "OFFSET_COLUMNS", "rebuild_stack", "window_data"]

OFFSET_COLUMNS = ("tau_offset1_Nm", "tau_offset2_Nm")
"""Names of the torque-offset nuisance columns [N·m]."""
DRIFT_COLUMNS = ("tau_drift1_Nm_per_s", "tau_drift2_Nm_per_s")
"""Names of the torque-drift nuisance columns [N·m/s]."""

_E = np.eye(2)
_E12 = np.array([1.0, 1.0])
_Z2 = np.zeros(2)


def _regressor_blocks(robot: Any, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inertial (n, 5, 6) and gravity (n, 2, 2) blocks of the θ-regressor at each q (n, 2).

    Same construction as :meth:`rassor_pin.regressor.Regressor.basis`.
    """
    model = robot.model
    data = model.createData()
    qp = np.asarray(q, dtype=float) - np.asarray(robot.q_offset, dtype=float)
    n = qp.shape[0]
    buf = np.empty((n, 6, 2, 20))
    f = pin.computeJointTorqueRegressor
    args = ((_Z2, _Z2), (_Z2, _E[0]), (_Z2, _E[1]), (_E[0], _Z2), (_E[1], _Z2), (_E12, _Z2))
    for k in range(n):
        qk = qp[k]
        for i, (v, a) in enumerate(args):
            buf[k, i] = f(model, data, qk, v, a)
    buf[:, 1:] -= buf[:, :1]
    B_in = np.asarray(robot.B[:, :3])
    B_g = np.asarray(robot.B[:, 3:])
    inertial = (buf[:, 1:].reshape(n, 10, 20) @ B_in).reshape(n, 5, 6)
    gravity = buf[:, 0] @ B_g
    return inertial, gravity


def window_data(result: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every ICL data point (𝒴_k, 𝒯_k) of a run's measured log, as the controller formed it.

    Returns:
        (k, calY, calT, reversals): sample indices (m,), 𝒴 (m, 2, 9), 𝒯 (m, 2) [N·m·s] and
        the number of intervals in each window with a velocity sign change (m,), for every
        sample k >= n_window (before any policy selection).
    """
    h = 1.0 / float(result.rate)
    nw = round(result.gains.window / h)
    q = np.asarray(result.q_meas, dtype=float)
    v = np.asarray(result.dq_meas, dtype=float)
    tau = np.asarray(result.tau_meas, dtype=float).copy()
    tau[0] = 0.0
    n = q.shape[0]
    inertial, gravity = _regressor_blocks(result.robot, q)
    # momentum M(q) q̇: weights [v1, v2, 0, 0, 0] on the five blocks → columns p1..p3
    P = np.zeros((n, 2, N_THETA))
    P[:, :, :3] = np.einsum("nw,nwj->nj", v, inertial[:, :2]).reshape(n, 2, 3)
    # Y4 = −V_mᵀ q̇ + G + F_v q̇ + F_s
    v1, v2 = v[:, 0], v[:, 1]
    w = np.zeros((n, 2, 5))
    w[:, 0, 2], w[:, 0, 3], w[:, 0, 4] = v1 - 0.5 * v2, -0.5 * v2, 0.5 * v2
    w[:, 1, 2], w[:, 1, 3], w[:, 1, 4] = -0.5 * v1, v2 - 0.5 * v1, 0.5 * v1
    blocks = np.einsum("nrw,nwj->nrj", w, inertial)  # (n, 2, 6)
    Y4 = np.zeros((n, 2, N_THETA))
    Y4[:, :, :3] = -(v1[:, None, None] * blocks[:, :, :3] + v2[:, None, None] * blocks[:, :, 3:])
    Y4[:, :, 3:5] = gravity
    sg = coulomb_sign(v)
    Y4[:, 0, 5], Y4[:, 1, 6], Y4[:, 0, 7], Y4[:, 1, 8] = v1, v2, sg[:, 0], sg[:, 1]
    # interval increments j = 1..n−1 (interval [j−1, j]): trapezoid, exact Coulomb at a switch
    inc = 0.5 * h * (Y4[:-1] + Y4[1:])
    crossed = np.zeros(n - 1, dtype=bool)
    for i in (0, 1):
        a, c = v[:-1, i], v[1:, i]
        sw = ((a < 0.0) & (c > 0.0)) | ((c < 0.0) & (a > 0.0)) | ((a == 0.0) != (c == 0.0))
        if np.any(sw):
            aa, cc = a[sw], c[sw]
            fr = np.abs(aa) / (np.abs(aa) + np.abs(cc))
            inc[sw, i, 7 + i] = h * (
                fr * np.sign(aa) * (aa != 0.0) + (1.0 - fr) * np.sign(cc) * (cc != 0.0)
            )
            crossed |= sw
    dT = h * tau[1:]
    zY = np.zeros((1, 2, N_THETA))
    cY = np.concatenate([zY, np.cumsum(inc, axis=0)])  # cY[k] = Σ inc over pushes 1..k
    cT = np.concatenate([np.zeros((1, 2)), np.cumsum(dT, axis=0)])
    cR = np.concatenate([[0], np.cumsum(crossed.astype(np.int64))])
    ks = np.arange(nw, n)
    calY = P[ks] - P[ks - nw] + (cY[ks] - cY[ks - nw])
    calT = cT[ks] - cT[ks - nw]
    rev = cR[ks] - cR[ks - nw]
    return ks, calY, calT, rev


def rebuild_stack(result: Any, *, offsets: bool = True, drift: bool = False) -> StackData:
    """The history stack of a run, rebuilt from its measured log, with nuisance columns.

    Args:
        result: A :class:`~rassor_pin.simulation.SimulationResult` (or anything with ``robot``,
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
    if policy.skips_reversals:
        keep = rev == 0
        ks, calY, calT = ks[keep], calY[keep], calT[keep]
    weight = 1.0 if policy.name == "paper" else policy.data_gain * h
    if policy.name == "paper" and ks.size:
        # the stack freezes at the first point where λ_min(S) >= lambda_stop (monotone in k)
        cS = np.cumsum(np.einsum("pri,prj->pij", calY, calY), axis=0)
        shift = np.eye(N_THETA) * policy.lambda_stop

        def reached(i: int) -> bool:
            try:
                np.linalg.cholesky(cS[i] - shift)
            except np.linalg.LinAlgError:
                return False
            return True

        if reached(ks.size - 1):
            lo, hi = 0, ks.size - 1
            while lo < hi:
                mid = (lo + hi) // 2
                if reached(mid):
                    hi = mid
                else:
                    lo = mid + 1
            ks, calY, calT = ks[: lo + 1], calY[: lo + 1], calT[: lo + 1]
    extra: tuple[str, ...] = ()
    cols = [calY]
    m = ks.size
    if offsets:
        extra += OFFSET_COLUMNS
        cols.append(np.broadcast_to(np.eye(2) * (nw * h), (m, 2, 2)))
    if drift:
        extra += DRIFT_COLUMNS
        t = np.asarray(result.t, dtype=float)
        ct = np.concatenate([[0.0], np.cumsum(t)])
        # τ_meas[j] is read at t_j and held over [t_{j−1}, t_j]: ∫ σ dσ ≈ h Σ t_j (exact for
        # the sensor model's drift d t_j).
        tint = h * (ct[ks + 1] - ct[ks + 1 - nw])
        cols.append(np.eye(2)[None] * tint[:, None, None])
    Ya = np.concatenate(cols, axis=2)
    S = weight * np.einsum("pri,prj->ij", Ya, Ya)
    b = weight * np.einsum("pri,pr->i", Ya, calT)
    tss = weight * float(np.einsum("pr,pr->", calT, calT))
    return StackData(S, b, int(m), extra, tss)
