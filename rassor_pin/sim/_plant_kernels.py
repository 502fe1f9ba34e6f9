"""Compiled kernels of :mod:`rassor_pin.sim.plant` (numba): RK4 stage arithmetic for N joints.

The plant's RK4 state lives in one workspace ``w`` (rows of width W = max(N, nq), named
below); Pinocchio's ABA reads its inputs from views of those rows, so a step is four ABA calls
and five compiled calls. The configuration row ``cfg`` is Pinocchio's configuration of the
stage's joint coordinates (``cmap``: per joint (idx_q, idx_v, continuous), see
:meth:`rassor_pin.model.robot.RobotModel.config_map`).
"""

from __future__ import annotations

import math

from .._jit import jit

__all__ = ["ROWS", "rk4_begin", "rk4_begin_smooth", "rk4_stage"]

ROWS = ("v", "q", "te", "tau1", "q_acc", "v_acc", "q_next", "v_next", "tau_next", "offset", "fv",
        "fs", "dt", "sgn", "coulomb", "cfg")  # fmt: skip
"""Row names of the workspace, in order: the state rate and coordinates at the start of the step,
te = τ − f_s sgn (the Coulomb term is fixed over the step), the first stage's torque te − F_v v,
the RK4 sums Σ wᵢ kᵢ of q and v, the next stage's state and torque (after stage 4 the result),
the joint offsets and friction, [dt, 0, …], the Coulomb signs held over the step, [1 if any
f_s != 0, …], and Pinocchio's configuration of the stage (nq entries)."""
_V, _Q, _TE, _T1, _QA, _VA, _QN, _VN, _TN, _OFF, _FV, _FS, _DT, _SGN, _CO, _CFG = range(len(ROWS))


@jit
def _config(cmap, w, row):  # type: ignore[no-untyped-def]
    """w[cfg] ← Pinocchio's configuration of the coordinates in w[row]."""
    for j in range(cmap.shape[0]):
        iq, iv = cmap[j, 0], cmap[j, 1]
        x = w[row, iv] - w[_OFF, iv]
        if cmap[j, 2] == 1:
            w[_CFG, iq] = math.cos(x)
            w[_CFG, iq + 1] = math.sin(x)
        else:
            w[_CFG, iq] = x


@jit
def rk4_begin(q, v, tau, sgn, dt, w, cmap):  # type: ignore[no-untyped-def]
    """Start an RK4 step of length dt from (q, v) under τ and the Coulomb signs ``sgn``."""
    w[_DT, 0] = dt
    for i in range(v.size):
        w[_SGN, i] = sgn[i]
        w[_V, i] = v[i]
        w[_Q, i] = q[i]
        w[_TE, i] = tau[i] - w[_FS, i] * sgn[i]
        w[_T1, i] = w[_TE, i] - w[_FV, i] * v[i]
    _config(cmap, w, _Q)


@jit
def rk4_begin_smooth(q, v, tau, dt, w, cmap):  # type: ignore[no-untyped-def]
    """:func:`rk4_begin` with the Coulomb signs of v; False (and nothing done) when a joint
    is at rest under Coulomb friction, whose sign then needs the acceleration."""
    n = v.size
    if w[_CO, 0] != 0.0:
        for i in range(n):
            if v[i] == 0.0:
                return False
    w[_DT, 0] = dt
    for i in range(n):
        s = 1.0 if v[i] > 0.0 else (-1.0 if v[i] < 0.0 else 0.0)
        w[_SGN, i] = s
        w[_V, i] = v[i]
        w[_Q, i] = q[i]
        w[_TE, i] = tau[i] - w[_FS, i] * s
        w[_T1, i] = w[_TE, i] - w[_FV, i] * v[i]
    _config(cmap, w, _Q)
    return True


@jit
def rk4_stage(stage, a, w, cmap):  # type: ignore[no-untyped-def]
    """Accumulate RK4 stage ``stage`` (1..4) with acceleration ``a`` and prepare the next
    stage's state, configuration and torque (te − F_v v), or, after stage 4, the final state.
    Returns, after stage 4, whether a joint's velocity crossed zero against its held Coulomb
    sign (with Coulomb friction only)."""
    n = a.size
    dt = w[_DT, 0]
    wt = 1.0 if stage == 1 or stage == 4 else 2.0
    for i in range(n):
        if stage == 1:
            w[_QA, i] = 0.0
            w[_VA, i] = 0.0
        vs = w[_VN, i] if stage > 1 else w[_V, i]
        w[_QA, i] += wt * vs
        w[_VA, i] += wt * a[i]
    if stage < 4:
        c = 0.5 * dt if stage < 3 else dt
        for i in range(n):
            vs = w[_VN, i] if stage > 1 else w[_V, i]
            w[_QN, i] = w[_Q, i] + c * vs
            w[_VN, i] = w[_V, i] + c * a[i]
            w[_TN, i] = w[_TE, i] - w[_FV, i] * w[_VN, i]
        _config(cmap, w, _QN)
        return False
    crossed = False
    for i in range(n):
        w[_QN, i] = w[_Q, i] + dt / 6.0 * w[_QA, i]
        w[_VN, i] = w[_V, i] + dt / 6.0 * w[_VA, i]
        s = w[_SGN, i]
        if s != 0.0 and w[_VN, i] * s < 0.0:
            crossed = True
    return crossed and w[_CO, 0] != 0.0
