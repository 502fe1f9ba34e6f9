"""Compiled kernels of :mod:`rassor_pin.sim.simulation` (numba): RK4 stage arithmetic."""

from __future__ import annotations

from .._jit import jit

__all__ = ["rk4_begin", "rk4_stage"]


@jit
def rk4_begin(q, offset, v, tau, fs, sgn, fv, qp, te, tau1):  # type: ignore[no-untyped-def]
    """Start an RK4 step: URDF angles qp = q − offset, torque net of the (fixed) Coulomb
    term te = τ − f_s sgn, first-stage torque tau1 = te − F_v v."""
    for i in range(2):
        qp[i] = q[i] - offset[i]
        te[i] = tau[i] - fs[i] * sgn[i]
        tau1[i] = te[i] - fv[i] * v[i]


@jit
def rk4_stage(stage, q, v, a, dt, te, fv, q_acc, v_acc, q_next, v_next, tau_next, offset):  # type: ignore[no-untyped-def]
    """Accumulate RK4 stage ``stage`` (1..4) with acceleration ``a`` and prepare the next
    stage's state and torque (te − F_v v), or, after stage 4, the final state with the
    offset added back (paper angles)."""
    w = 1.0 if stage == 1 or stage == 4 else 2.0
    for i in range(2):
        if stage == 1:
            q_acc[i] = 0.0
            v_acc[i] = 0.0
        vs = v_next[i] if stage > 1 else v[i]
        q_acc[i] += w * vs
        v_acc[i] += w * a[i]
    if stage < 4:
        c = 0.5 * dt if stage < 3 else dt
        for i in range(2):
            vs = v_next[i] if stage > 1 else v[i]
            q_next[i] = q[i] + c * vs
            v_next[i] = v[i] + c * a[i]
            tau_next[i] = te[i] - fv[i] * v_next[i]
    else:
        for i in range(2):
            q_next[i] = q[i] + dt / 6.0 * q_acc[i] + offset[i]
            v_next[i] = v[i] + dt / 6.0 * v_acc[i]
