"""Compiled kernels of :mod:`rassor_pin.sim.simulation` (numba): RK4 stage arithmetic.

The plant's RK4 state lives in one workspace ``w`` (rows of 2, named below); Pinocchio's
ABA reads its inputs from views of those rows, so a step is four ABA calls and five
compiled calls of two or three arguments.
"""

from __future__ import annotations

from .._jit import jit

__all__ = ["ROWS", "rk4_begin", "rk4_begin_smooth", "rk4_stage"]

ROWS = (
    "v",  # state rate at the start of the step [rad/s]
    "qp",  # URDF angles at the start, q − offset
    "te",  # τ − f_s sgn (the Coulomb term is fixed over the step)
    "tau1",  # first-stage torque te − F_v v
    "q_acc",
    "v_acc",  # Σ wᵢ kᵢ of RK4
    "q_next",
    "v_next",
    "tau_next",  # the next stage's state and torque; after stage 4, the result
    "offset",
    "fv",
    "fs",
    "dt",  # [dt, 0]
    "sgn",  # the Coulomb signs held over the step
    "coulomb",  # [1 if any f_s != 0 else 0, 0]
)
"""Row names of the workspace, in order."""
_V, _QP, _TE, _T1, _QA, _VA, _QN, _VN, _TN, _OFF, _FV, _FS, _DT, _SGN, _CO = range(len(ROWS))


@jit
def rk4_begin(q, v, tau, sgn, dt, w):  # type: ignore[no-untyped-def]
    """Start an RK4 step of length dt from (q, v) (paper angles) under τ and Coulomb signs."""
    w[_DT, 0] = dt
    for i in range(2):
        w[_SGN, i] = sgn[i]
        w[_V, i] = v[i]
        w[_QP, i] = q[i] - w[_OFF, i]
        w[_TE, i] = tau[i] - w[_FS, i] * sgn[i]
        w[_T1, i] = w[_TE, i] - w[_FV, i] * v[i]


@jit
def rk4_begin_smooth(q, v, tau, dt, w):  # type: ignore[no-untyped-def]
    """:func:`rk4_begin` with the Coulomb signs of v; False (and nothing done) when a joint
    is at rest under Coulomb friction, whose sign then needs the acceleration."""
    if w[_CO, 0] != 0.0 and (v[0] == 0.0 or v[1] == 0.0):
        return False
    w[_DT, 0] = dt
    for i in range(2):
        s = 1.0 if v[i] > 0.0 else (-1.0 if v[i] < 0.0 else 0.0)
        w[_SGN, i] = s
        w[_V, i] = v[i]
        w[_QP, i] = q[i] - w[_OFF, i]
        w[_TE, i] = tau[i] - w[_FS, i] * s
        w[_T1, i] = w[_TE, i] - w[_FV, i] * v[i]
    return True


@jit
def rk4_stage(stage, a, w):  # type: ignore[no-untyped-def]
    """Accumulate RK4 stage ``stage`` (1..4) with acceleration ``a`` and prepare the next
    stage's state and torque (te − F_v v), or, after stage 4, the final state with the
    offset added back (paper angles). Returns, after stage 4, whether a joint's velocity
    crossed zero against its held Coulomb sign (with Coulomb friction only)."""
    dt = w[_DT, 0]
    wt = 1.0 if stage == 1 or stage == 4 else 2.0
    for i in range(2):
        if stage == 1:
            w[_QA, i] = 0.0
            w[_VA, i] = 0.0
        vs = w[_VN, i] if stage > 1 else w[_V, i]
        w[_QA, i] += wt * vs
        w[_VA, i] += wt * a[i]
    if stage < 4:
        c = 0.5 * dt if stage < 3 else dt
        for i in range(2):
            vs = w[_VN, i] if stage > 1 else w[_V, i]
            w[_QN, i] = w[_QP, i] + c * vs
            w[_VN, i] = w[_V, i] + c * a[i]
            w[_TN, i] = w[_TE, i] - w[_FV, i] * w[_VN, i]
        return False
    crossed = False
    for i in range(2):
        w[_QN, i] = w[_QP, i] + dt / 6.0 * w[_QA, i] + w[_OFF, i]
        w[_VN, i] = w[_V, i] + dt / 6.0 * w[_VA, i]
        s = w[_SGN, i]
        if s != 0.0 and w[_VN, i] * s < 0.0:
            crossed = True
    return crossed and w[_CO, 0] != 0.0
