"""Compiled kernels of :mod:`rassor_pin.control.icl` (numba): the streaming window, the stack
accumulation and the implicit update's Cholesky solve."""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit

__all__ = ["cholesky_solve", "implicit_step", "is_above", "stack_add", "window_push"]


@jit
def window_push(  # type: ignore[no-untyped-def]
    P, dY, dT, cross, sumY, sumT, prev_Y4, prev_dq, ints, h, momentum, Y4, dq, tau, calY, calT
):
    """Add one sample to the integral window (see :class:`rassor_pin.control.icl.IntegralWindow`).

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


@jit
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


@jit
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


@jit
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


@jit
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


@jit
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
