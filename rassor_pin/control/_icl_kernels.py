"""Compiled kernels of :mod:`rassor_pin.control.icl` (numba): the streaming integral window,
the history stack and the implicit update, over one packed workspace.

The workspace is two flat arrays made once by :class:`rassor_pin.control.icl.Workspace`: ``f``
(float64) and ``i`` (int64). ``i`` starts with a header: the dimensions, the counters and
flags (slots ``H_*``), then the float offsets of every region (slots ``O_*``), the per-joint
reversal counts and the per-joint Coulomb columns. Each kernel takes ``(f, i, …inputs)``, so
a control step costs one dispatch with few arguments; the views below are made inside.

Dimensions: ``nj`` joints (rows of 𝒴), ``npar`` parameters (columns), ``n`` periods per window.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit as _jit
from .._jit import jit_inline as _jit_inline

__all__ = [
    "F_H",
    "F_HKW",
    "F_STOP",
    "coulomb_period",
    "icl_step",
    "is_above",
    "offsets",
    "sign_changed",
    "stack_add",
    "theta_view",
    "window_push",
]

# --- int header slots ----------------------------------------------------------------------
H_NJ, H_NP, H_N = 0, 1, 2
H_COUNT, H_HAS_PREV, H_POINTS = 3, 4, 5
H_CHECK, H_FROZEN, H_REACHED, H_ADDED = 6, 7, 8, 9
H_SKIP, H_FREEZE, H_FACTORED, H_IMPLICIT = 10, 11, 12, 13
H_BAD = 14  # the implicit system was not positive definite
N_HEADER = 16
O_FIRST = N_HEADER  # float offsets of the regions, in REGIONS order
REGIONS = (
    "P",
    "dY",
    "dT",
    "cross",
    "sumY",
    "sumT",
    "prevY4",
    "prevdq",
    "calY",
    "calT",
    "candY",
    "candT",
    "S",
    "b",
    "Ginv",
    "G",
    "L",
    "A",
    "theta",
    "rhs",
    "y",
)
N_REGIONS = len(REGIONS)
O_END = O_FIRST + N_REGIONS  # then nj reversal counts, then nj Coulomb columns

# --- float scalar slots --------------------------------------------------------------------
F_H, F_STOP, F_HKW, F_KH = 0, 1, 2, 3  # h [s]; λ_stop / w; h k_icl w; h k_icl w (explicit)
N_FSCALARS = 8


@_jit
def offsets(nj, npar, n):  # type: ignore[no-untyped-def]
    """Sizes of the regions in REGIONS order, and the float buffer's total length."""
    sizes = np.array(
        [
            (n + 1) * nj * npar,  # P: ring of the last n + 1 momentum regressors
            n * nj * npar,  # dY: ∫Y4 over each of the last n periods
            n * nj,  # dT: ∫τ over each period
            n * nj,  # cross: 1.0 where a joint's q̇ changed sign in that period
            nj * npar,  # sumY
            nj,  # sumT
            nj * npar,  # prevY4
            nj,  # prevdq
            nj * npar,  # calY: the last full window's 𝒴
            nj,  # calT: ... and 𝒯
            nj * npar,  # candY: the point offered to the stack (rows masked)
            nj,  # candT
            npar * npar,  # S: unweighted Σ 𝒴ᵀ𝒴
            npar,  # b: unweighted Σ 𝒴ᵀ𝒯
            npar * npar,  # Ginv: Γ⁻¹
            npar * npar,  # G: Γ
            npar * npar,  # L: Cholesky factor of Γ⁻¹ + h k_icl w S
            npar * npar,  # A: scratch
            npar,  # theta
            npar,  # rhs: scratch
            npar,  # y: scratch
        ],
        dtype=np.int64,
    )
    starts = np.empty(sizes.size + 1, dtype=np.int64)
    starts[0] = N_FSCALARS
    for k in range(sizes.size):
        starts[k + 1] = starts[k] + sizes[k]
    return starts


@_jit
def sign_changed(a, b):  # type: ignore[no-untyped-def]
    """Whether sgn(a) ≠ sgn(b): a sign change, a start or a stop (sgn(0) = 0). No product,
    so no underflow for tiny rates."""
    return ((a > 0.0) != (b > 0.0)) or ((a < 0.0) != (b < 0.0))


@_jit
def _sgn(x):  # type: ignore[no-untyped-def]
    return 0.0 if x == 0.0 else math.copysign(1.0, x)


@_jit
def coulomb_period(a, b, h):  # type: ignore[no-untyped-def]
    """∫ sgn(v) over one period h for v linear from a to b (exact)."""
    if not sign_changed(a, b):
        return h * _sgn(a)
    f = abs(a) / (abs(a) + abs(b))
    return h * (f * _sgn(a) + (1.0 - f) * _sgn(b))


@_jit_inline
def _region(f, i, k, shape0, shape1, shape2):  # type: ignore[no-untyped-def]
    o = i[O_FIRST + k]
    m = shape0 * shape1 * shape2
    return f[o : o + m].reshape((shape0, shape1, shape2))


@_jit_inline
def _vec(f, i, k, size):  # type: ignore[no-untyped-def]
    o = i[O_FIRST + k]
    return f[o : o + size]


@_jit_inline
def _mat(f, i, k, rows, cols):  # type: ignore[no-untyped-def]
    o = i[O_FIRST + k]
    return f[o : o + rows * cols].reshape((rows, cols))


@_jit
def _window_periods(f, i, Y4, dq, tau, j):  # type: ignore[no-untyped-def]
    """Period j (the one ending now): ∫Y4 by the trapezoid, the Coulomb columns exactly, ∫τ."""
    nj, npar, n = i[H_NJ], i[H_NP], i[H_N]
    h = f[F_H]
    dY = _region(f, i, 1, n, nj, npar)
    dT = _mat(f, i, 2, n, nj)
    cross = _mat(f, i, 3, n, nj)
    sumY = _mat(f, i, 4, nj, npar)
    sumT = _vec(f, i, 5, nj)
    prevY4 = _mat(f, i, 6, nj, npar)
    prevdq = _vec(f, i, 7, nj)
    for r in range(nj):
        for c in range(npar):
            inc = 0.5 * h * (prevY4[r, c] + Y4[r, c])
            sumY[r, c] += inc - dY[j, r, c]
            dY[j, r, c] = inc
        c = i[O_END + nj + r]
        was = cross[j, r] != 0.0
        now = sign_changed(prevdq[r], dq[r])
        if c >= 0 and now:
            inc = coulomb_period(prevdq[r], dq[r], h)
            sumY[r, c] += inc - dY[j, r, c]
            dY[j, r, c] = inc
        if now != was:
            i[O_END + r] += 1 if now else -1
            cross[j, r] = 1.0 if now else 0.0
        d = h * tau[r]
        sumT[r] += d - dT[j, r]
        dT[j, r] = d
    if j == n - 1:  # refresh the running sums once per window (no drift)
        for r in range(nj):
            for c in range(npar):
                s = 0.0
                for m in range(n):
                    s += dY[m, r, c]
                sumY[r, c] = s
            s = 0.0
            for m in range(n):
                s += dT[m, r]
            sumT[r] = s


@_jit
def theta_view(f, i):  # type: ignore[no-untyped-def]
    """θ̂ (the "theta" region) of a workspace."""
    return _vec(f, i, 18, i[H_NP])


@_jit
def window_push(f, i, momentum, Y4, dq, tau):  # type: ignore[no-untyped-def]
    """Add the sample t_k; True when (calY, calT) hold the window ending at t_k, t_k > Δt
    (eq. 19: 𝒴 = 0 for t ∈ [0, Δt])."""
    nj, npar, n = i[H_NJ], i[H_NP], i[H_N]
    k = i[H_COUNT]
    P = _region(f, i, 0, n + 1, nj, npar)
    kp = k % (n + 1)
    for r in range(nj):
        for c in range(npar):
            P[kp, r, c] = momentum[r, c]
    if i[H_HAS_PREV] == 1:
        _window_periods(f, i, Y4, dq, tau, (k - 1) % n)
    prevY4 = _mat(f, i, 6, nj, npar)
    prevdq = _vec(f, i, 7, nj)
    for r in range(nj):
        prevdq[r] = dq[r]
        for c in range(npar):
            prevY4[r, c] = Y4[r, c]
    i[H_HAS_PREV] = 1
    i[H_COUNT] = k + 1
    if k <= n:
        return False
    kq = (k - n) % (n + 1)
    calY = _mat(f, i, 8, nj, npar)
    calT = _vec(f, i, 9, nj)
    sumY = _mat(f, i, 4, nj, npar)
    sumT = _vec(f, i, 5, nj)
    for r in range(nj):
        calT[r] = sumT[r]
        for c in range(npar):
            calY[r, c] = momentum[r, c] - P[kq, r, c] + sumY[r, c]
    return True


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
        for r in range(j + 1, n):
            t = A[r, j]
            for m in range(j):
                t -= L[r, m] * L[j, m]
            L[r, j] = t / d
        for r in range(j):
            L[r, j] = 0.0
    return True


@_jit
def is_above(S, lam, A, L):  # type: ignore[no-untyped-def]
    """λ_min(S) >= lam, by a Cholesky factorization of S − lam I (A, L: scratch)."""
    n = S.shape[0]
    tr = 0.0
    for r in range(n):
        tr += S[r, r]
    if tr < n * lam:
        return False
    for r in range(n):
        for c in range(n):
            A[r, c] = S[r, c]
        A[r, r] -= lam
    return _cholesky(A, L)


@_jit
def _offer(f, i):  # type: ignore[no-untyped-def]
    """Add the candidate point (candY, candT) to the stack unless frozen; excitation check."""
    nj, npar = i[H_NJ], i[H_NP]
    i[H_ADDED] = 0
    i[H_REACHED] = 0
    if i[H_FROZEN] == 1:
        return False
    Y = _mat(f, i, 10, nj, npar)
    T = _vec(f, i, 11, nj)
    S = _mat(f, i, 12, npar, npar)
    b = _vec(f, i, 13, npar)
    for a in range(npar):
        s = 0.0
        for r in range(nj):
            s += Y[r, a] * T[r]
        b[a] += s
        for c in range(a, npar):
            v = 0.0
            for r in range(nj):
                v += Y[r, a] * Y[r, c]
            S[a, c] += v
            if c != a:
                S[c, a] += v
    i[H_POINTS] += 1
    i[H_ADDED] = 1
    if i[H_CHECK] == 1:
        A = _mat(f, i, 17, npar, npar)
        L = _mat(f, i, 16, npar, npar)
        if is_above(S, f[F_STOP], A, L):
            i[H_CHECK] = 0
            i[H_REACHED] = 1
            if i[H_FREEZE] == 1:
                i[H_FROZEN] = 1
        i[H_FACTORED] = 0  # L was used as scratch
    return True


@_jit
def stack_add(f, i, calY, calT, keep):  # type: ignore[no-untyped-def]
    """Offer the point (𝒴, 𝒯) with the rows where ``keep[r]`` is False zeroed; True if added."""
    nj, npar = i[H_NJ], i[H_NP]
    Y = _mat(f, i, 10, nj, npar)
    T = _vec(f, i, 11, nj)
    for r in range(nj):
        w = 1.0 if keep[r] else 0.0
        T[r] = w * calT[r]
        for c in range(npar):
            Y[r, c] = w * calY[r, c]
    return _offer(f, i)


@_jit
def _offer_window(f, i):  # type: ignore[no-untyped-def]
    """Offer the window's (𝒴, 𝒯), without the rows of joints that reversed inside it when
    reversals are skipped (nothing if every row did)."""
    nj, npar = i[H_NJ], i[H_NP]
    calY = _mat(f, i, 8, nj, npar)
    calT = _vec(f, i, 9, nj)
    Y = _mat(f, i, 10, nj, npar)
    T = _vec(f, i, 11, nj)
    kept = 0
    for r in range(nj):
        w = 1.0
        if i[H_SKIP] == 1 and i[O_END + r] > 0:
            w = 0.0
        else:
            kept += 1
        T[r] = w * calT[r]
        for c in range(npar):
            Y[r, c] = w * calY[r, c]
    if kept == 0:
        i[H_ADDED] = 0
        i[H_REACHED] = 0
        return False
    return _offer(f, i)


@_jit
def _solve(L, rhs, y, out):  # type: ignore[no-untyped-def]
    """Solve L Lᵀ out = rhs (y: scratch)."""
    n = L.shape[0]
    for r in range(n):
        t = rhs[r]
        for m in range(r):
            t -= L[r, m] * y[m]
        y[r] = t / L[r, r]
    for r in range(n - 1, -1, -1):
        t = y[r]
        for m in range(r + 1, n):
            t -= L[m, r] * out[m]
        out[r] = t / L[r, r]


@_jit
def _update(f, i, grad):  # type: ignore[no-untyped-def]
    """θ̂ over one period (eq. 26): implicit (backward Euler on the ICL term, a Cholesky solve
    of (Γ⁻¹ + h k_icl w S) θ̂⁺ = Γ⁻¹ θ̂ + h (Y2ᵀr + k_icl w b)) or explicit Euler."""
    npar = i[H_NP]
    h = f[F_H]
    hkw = f[F_HKW]
    S = _mat(f, i, 12, npar, npar)
    b = _vec(f, i, 13, npar)
    Ginv = _mat(f, i, 14, npar, npar)
    G = _mat(f, i, 15, npar, npar)
    L = _mat(f, i, 16, npar, npar)
    A = _mat(f, i, 17, npar, npar)
    th = _vec(f, i, 18, npar)
    rhs = _vec(f, i, 19, npar)
    y = _vec(f, i, 20, npar)
    if i[H_IMPLICIT] == 0:
        for r in range(npar):
            resid = b[r]
            for c in range(npar):
                resid -= S[r, c] * th[c]
            rhs[r] = h * grad[r] + hkw * resid
        for r in range(npar):
            t = 0.0
            for c in range(npar):
                t += G[r, c] * rhs[c]
            y[r] = t
        for r in range(npar):
            th[r] += y[r]
        return True
    for r in range(npar):
        t = h * grad[r] + hkw * b[r]
        for c in range(npar):
            t += Ginv[r, c] * th[c]
        rhs[r] = t
    if i[H_ADDED] == 1 or i[H_FACTORED] == 0:
        for r in range(npar):
            for c in range(npar):
                A[r, c] = Ginv[r, c] + hkw * S[r, c]
        if not _cholesky(A, L):
            i[H_BAD] = 1
            return False
        i[H_FACTORED] = 1
    _solve(L, rhs, y, th)
    return True


@_jit
def icl_step(f, i, momentum, Y4, dq, tau, grad):  # type: ignore[no-untyped-def]
    """One control period of the ICL estimator: push the sample into the window, offer the
    full window to the stack, advance θ̂. False if the implicit system is not positive
    definite (θ̂ is then left unchanged)."""
    i[H_ADDED] = 0
    i[H_REACHED] = 0
    if window_push(f, i, momentum, Y4, dq, tau):
        _offer_window(f, i)
    return _update(f, i, grad)
