"""Compiled numerical kernels of the control loop's hot path (numba).

A 1 kHz loop in Python spends most of its time in the overhead of small NumPy calls; these
kernels do the same arithmetic in one compiled call each. They are the only implementation:
:mod:`rassor_pin.regressor`, :mod:`rassor_pin.icl` and :mod:`rassor_pin.simulation` call
them, and the tests check those modules against :mod:`rassor_pin.paper` and Pinocchio.

Shapes: regressor blocks are the five flattened 2×3 inertial blocks ``inertial`` (5, 6)
(columns p1, p2, p3 of M e1, M e2, c(e1), c(e2), c(e1 + e2)) and ``gravity`` (2, 2)
(columns G1, G2), see :class:`rassor_pin.regressor.RegressorBasis`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "assemble",
    "cholesky_solve",
    "combine_basis",
    "control_terms",
    "cosines",
    "implicit_step",
    "is_above",
    "momentum_weights",
    "rk4_begin",
    "rk4_stage",
    "stack_add",
    "window_push",
    "y4_rows",
]

_jit = njit(cache=True, nogil=True)


@_jit
def _project(Yk, B, R, k):  # type: ignore[no-untyped-def]
    for i in range(2):
        for c in range(5):
            s = 0.0
            for j in range(B.shape[0]):
                s += Yk[i, j] * B[j, c]
            R[k, i, c] = s


@_jit
def combine_basis(Y0, Y1, Y2, Y3, Y4, Y5, B, inertial, gravity):  # type: ignore[no-untyped-def]
    """Six Pinocchio regressors (each 2 × 20) → inertial (5, 6) and gravity (2, 2) blocks.

    Y0 = Y_π(q, 0, 0); Y1..Y5 are the other evaluations (not yet minus Y0).
    """
    R = np.empty((6, 2, 5))
    _project(Y0, B, R, 0)
    _project(Y1, B, R, 1)
    _project(Y2, B, R, 2)
    _project(Y3, B, R, 3)
    _project(Y4, B, R, 4)
    _project(Y5, B, R, 5)
    for k in range(5):
        for i in range(2):
            for c in range(3):
                inertial[k, 3 * i + c] = R[k + 1, i, c] - R[0, i, c]
    for i in range(2):
        for c in range(2):
            gravity[i, c] = R[0, i, 3 + c]


@_jit
def assemble(w, inertial, gravity, dq, full, out):  # type: ignore[no-untyped-def]
    """out (2, 9) = Σ_k w_k block_k in the p columns; with ``full`` also G and friction."""
    for i in range(2):
        for c in range(3):
            s = 0.0
            for k in range(5):
                s += w[k] * inertial[k, 3 * i + c]
            out[i, c] = s
    if full:
        for i in range(2):
            out[i, 3] = gravity[i, 0]
            out[i, 4] = gravity[i, 1]
        out[0, 5] = dq[0]
        out[0, 6] = 0.0
        out[1, 5] = 0.0
        out[1, 6] = dq[1]
        out[0, 7] = np.sign(dq[0])
        out[0, 8] = 0.0
        out[1, 7] = 0.0
        out[1, 8] = np.sign(dq[1])
    else:
        for i in range(2):
            for c in range(3, 9):
                out[i, c] = 0.0


@_jit
def cosines(t, offset, A, w, phi, n_terms, out):  # type: ignore[no-untyped-def]
    """q(t) = offset + Σ A cos(ω t + φ) per joint, with q̇, q̈: out (3, 2)."""
    for i in range(2):
        q = offset[i]
        dq = 0.0
        ddq = 0.0
        for k in range(n_terms[i]):
            arg = w[i, k] * t + phi[i, k]
            c = math.cos(arg)
            s = math.sin(arg)
            a = A[i, k]
            q += a * c
            dq -= a * w[i, k] * s
            ddq -= a * w[i, k] * w[i, k] * c
        out[0, i] = q
        out[1, i] = dq
        out[2, i] = ddq


@_jit
def bilinear_weights(a0, a1, x0, x1, y0, y1, w):  # type: ignore[no-untyped-def]
    """Weights of the five blocks for M a + V_m(q, x) y (polarization, see regressor)."""
    s = 0.5 * (x0 * y1 + x1 * y0)
    w[0] = a0
    w[1] = a1
    w[2] = x0 * y0 - s
    w[3] = x1 * y1 - s
    w[4] = s


@_jit
def momentum_weights(dq, w):  # type: ignore[no-untyped-def]
    """Weights for M(q) q̇."""
    w[0] = dq[0]
    w[1] = dq[1]
    w[2] = 0.0
    w[3] = 0.0
    w[4] = 0.0


@_jit
def y4_rows(inertial, gravity, dq, out):  # type: ignore[no-untyped-def]
    """Y4(q, q̇) (2, 9) of eq. (24): −V_m(q, q̇)ᵀ q̇ + G + F_v q̇ + F_s."""
    v1 = dq[0]
    v2 = dq[1]
    w = np.zeros(5)
    assemble(w, inertial, gravity, dq, True, out)
    # (V_mᵀ v)_i = vᵀ V_m(q, e_i) v; V_m(q, e_i) v as block weights, rows contracted with v.
    wa = (0.0, 0.0, v1 - 0.5 * v2, -0.5 * v2, 0.5 * v2)
    wb = (0.0, 0.0, -0.5 * v1, v2 - 0.5 * v1, 0.5 * v1)
    for c in range(3):
        s1 = 0.0
        s2 = 0.0
        for k in range(5):
            r = v1 * inertial[k, c] + v2 * inertial[k, 3 + c]
            s1 += wa[k] * r
            s2 += wb[k] * r
        out[0, c] = -s1
        out[1, c] = -s2


@_jit
def control_terms(  # type: ignore[no-untyped-def]
    inertial, gravity, q, dq, qd, dqd, ddqd, alpha, k, theta, Y2, mom, Y4, tau, e, r, grad
):
    """One step of eq. (15): Y2, τ = Y2 θ̂ + e + k r, Y2ᵀ r, and the ICL regressors."""
    for i in range(2):
        e[i] = qd[i] - q[i]
        r[i] = (dqd[i] - dq[i]) + alpha * e[i]
    a0 = ddqd[0] + alpha * (dqd[0] - dq[0])
    a1 = ddqd[1] + alpha * (dqd[1] - dq[1])
    w = np.empty(5)
    bilinear_weights(a0, a1, dq[0], dq[1], dqd[0] + alpha * e[0], dqd[1] + alpha * e[1], w)
    assemble(w, inertial, gravity, dq, True, Y2)
    for i in range(2):
        s = 0.0
        for c in range(9):
            s += Y2[i, c] * theta[c]
        tau[i] = s + e[i] + k * r[i]
    for c in range(9):
        grad[c] = Y2[0, c] * r[0] + Y2[1, c] * r[1]
    momentum_weights(dq, w)
    assemble(w, inertial, gravity, dq, False, mom)
    y4_rows(inertial, gravity, dq, Y4)


@_jit
def window_push(  # type: ignore[no-untyped-def]
    P, dY, dT, cross, sumY, sumT, prev_Y4, prev_dq, ints, h, momentum, Y4, dq, tau, calY, calT
):
    """Add one sample to the integral window (see :class:`rassor_pin.icl.IntegralWindow`).

    ``ints`` = [count, reversals of joint 1, has_prev, reversals of joint 2] (periods in the
    window in which that joint's q̇ changed sign); ``cross`` (n, 2) marks them per period.
    Returns True when (calY, calT) hold a full window's (𝒴, 𝒯).
    """
    n = dY.shape[0]
    k = ints[0]
    kp = k % (n + 1)
    for i in range(2):
        for c in range(9):
            P[kp, i, c] = momentum[i, c]
    if ints[2] == 1:
        j = (k - 1) % n
        for i in range(2):
            for c in range(9):
                inc = 0.5 * h * (prev_Y4[i, c] + Y4[i, c])
                sumY[i, c] += inc - dY[j, i, c]
                dY[j, i, c] = inc
        for i in range(2):
            v0 = prev_dq[i]
            v1 = dq[i]
            if (v0 < 0.0 < v1) or (v1 < 0.0 < v0) or ((v0 == 0.0) != (v1 == 0.0)):
                # sign change (or start/stop) inside the period: exact for linear q̇
                f = abs(v0) / (abs(v0) + abs(v1))
                s0 = 0.0 if v0 == 0.0 else math.copysign(1.0, v0)
                s1 = 0.0 if v1 == 0.0 else math.copysign(1.0, v1)
                c = 7 + i
                inc = h * (f * s0 + (1.0 - f) * s1)
                sumY[i, c] += inc - dY[j, i, c]
                dY[j, i, c] = inc
                if not cross[j, i]:
                    ints[1 + 2 * i] += 1
                    cross[j, i] = True
            elif cross[j, i]:
                ints[1 + 2 * i] -= 1
                cross[j, i] = False
        for i in range(2):
            d = h * tau[i]
            sumT[i] += d - dT[j, i]
            dT[j, i] = d
        if j == n - 1:  # refresh the running sums once per window (no drift)
            for i in range(2):
                for c in range(9):
                    s = 0.0
                    for m in range(n):
                        s += dY[m, i, c]
                    sumY[i, c] = s
                s = 0.0
                for m in range(n):
                    s += dT[m, i]
                sumT[i] = s
    for i in range(2):
        prev_dq[i] = dq[i]
        for c in range(9):
            prev_Y4[i, c] = Y4[i, c]
    ints[2] = 1
    ints[0] = k + 1
    if k < n:
        return False
    kq = (k - n) % (n + 1)
    for i in range(2):
        calT[i] = sumT[i]
        for c in range(9):
            calY[i, c] = momentum[i, c] - P[kq, i, c] + sumY[i, c]
    return True


@_jit
def stack_add(S, b, calY, calT, check, lam):  # type: ignore[no-untyped-def]
    """S += 𝒴ᵀ𝒴, b += 𝒴ᵀ𝒯 (unweighted sums); with ``check``, returns
    whether λ_min(S) >= lam afterwards (else False)."""
    for a in range(9):
        ya0 = calY[0, a]
        ya1 = calY[1, a]
        b[a] += ya0 * calT[0] + ya1 * calT[1]
        for bb in range(a, 9):
            v = ya0 * calY[0, bb] + ya1 * calY[1, bb]
            S[a, bb] += v
            if bb != a:
                S[bb, a] += v
    return check and is_above(S, lam)


@_jit
def _cholesky(A, L):  # type: ignore[no-untyped-def]
    """Lower Cholesky factor of A into L; False if A is not positive definite."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for m in range(j):
            s -= L[j, m] * L[j, m]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for m in range(j):
                t -= L[i, m] * L[j, m]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@_jit
def is_above(S, lam):  # type: ignore[no-untyped-def]
    """λ_min(S) >= lam, by a Cholesky factorization of S − lam I."""
    n = S.shape[0]
    tr = 0.0
    for i in range(n):
        tr += S[i, i]
    if tr < n * lam:
        return False
    A = S.copy()
    for i in range(n):
        A[i, i] -= lam
    L = np.empty_like(S)
    return _cholesky(A, L)


@_jit
def implicit_step(Ginv, S, b, theta, grad, h, hkw, refactor, L, out):  # type: ignore[no-untyped-def]
    """Backward-Euler ICL step: solve (Γ⁻¹ + hkw S) θ⁺ = Γ⁻¹ θ + h ∇ + hkw b (eq. 26)."""
    n = S.shape[0]
    rhs = np.empty(n)
    for i in range(n):
        t = h * grad[i] + hkw * b[i]
        for j in range(n):
            t += Ginv[i, j] * theta[j]
        rhs[i] = t
    return cholesky_solve(Ginv, S, hkw, refactor, L, rhs, out)


@_jit
def cholesky_solve(Ginv, S, hkw, refactor, L, rhs, out):  # type: ignore[no-untyped-def]
    """Solve (Γ⁻¹ + hkw S) x = rhs; refactor L when asked. False if not positive definite."""
    n = S.shape[0]
    if refactor:
        A = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                A[i, j] = Ginv[i, j] + hkw * S[i, j]
        if not _cholesky(A, L):
            return False
    y = np.empty(n)
    for i in range(n):
        t = rhs[i]
        for m in range(i):
            t -= L[i, m] * y[m]
        y[i] = t / L[i, i]
    for i in range(n - 1, -1, -1):
        t = y[i]
        for m in range(i + 1, n):
            t -= L[m, i] * out[m]
        out[i] = t / L[i, i]
    return True


@_jit
def rk4_begin(q, offset, v, tau, fs, sgn, fv, qp, te, tau1):  # type: ignore[no-untyped-def]
    """Start an RK4 step: URDF angles qp = q − offset, torque net of the (fixed) Coulomb
    term te = τ − f_s sgn, first-stage torque tau1 = te − F_v v."""
    for i in range(2):
        qp[i] = q[i] - offset[i]
        te[i] = tau[i] - fs[i] * sgn[i]
        tau1[i] = te[i] - fv[i] * v[i]


@_jit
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
