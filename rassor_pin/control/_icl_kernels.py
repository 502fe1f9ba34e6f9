"""Compiled kernels of :mod:`rassor_pin.control.icl` (numba): the streaming integral window,
the history stack and the implicit update, over one packed workspace.

The workspace is two flat arrays made once by :class:`rassor_pin.control.icl.Workspace`: ``f``
(float64) and ``i`` (int64). ``i`` starts with a header: the dimensions, the counters and
flags (slots ``H_*``), then the float offsets of every region (slots ``O_FIRST + R_*``), the
per-joint reversal counts and the per-joint Coulomb columns. Each kernel takes ``(f, i, …)``
and indexes the regions flat (row-major), so a step is one dispatch, and the few, shallow
kernels compile quickly (numba re-optimizes every callee inside each caller).

Dimensions: ``nj`` joints (rows of 𝒴), ``npar`` parameters (columns), ``n`` periods per window.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit, jit_inline

__all__ = ["F_H", "F_HKW", "F_STOP", "icl_step", "is_above", "offsets", "stack_add", "window_push"]

# int header slots
H_NJ, H_NP, H_N = 0, 1, 2
H_COUNT, H_HAS_PREV, H_POINTS = 3, 4, 5
H_CHECK, H_FROZEN, H_REACHED, H_ADDED = 6, 7, 8, 9
H_SKIP, H_FREEZE, H_FACTORED, H_IMPLICIT = 10, 11, 12, 13
H_BAD = 14  # the implicit system was not positive definite
N_HEADER = 16
O_FIRST = N_HEADER  # float offsets of the regions, in REGIONS order
# Regions: P ring of the last n + 1 momentum regressors; dY ∫Y4 and dT ∫τ over each of
# the last n periods; cross 1.0 where a joint's q̇ changed sign in that period; calY/calT the
# last full window's (𝒴, 𝒯); candY/candT the point offered to the stack (rows masked); S, b the
# unweighted Σ 𝒴ᵀ𝒴, Σ 𝒴ᵀ𝒯; Ginv Γ⁻¹; G Γ; L the Cholesky factor of Γ⁻¹ + h k_icl w S; A, rhs,
# y scratch.
REGIONS = ("P", "dY", "dT", "cross", "sumY", "sumT", "prevY4", "prevdq", "calY", "calT", "candY",
           "candT", "S", "b", "Ginv", "G", "L", "A", "theta", "rhs", "y")  # fmt: skip
(R_P, R_DY, R_DT, R_CROSS, R_SUMY, R_SUMT, R_PREVY4, R_PREVDQ, R_CALY, R_CALT, R_CANDY, R_CANDT,
 R_S, R_B, R_GINV, R_G, R_L, R_A, R_THETA, R_RHS, R_Y) = range(len(REGIONS))  # fmt: skip
O_END = O_FIRST + len(REGIONS)  # then nj reversal counts, then nj Coulomb columns

# float scalar slots: h [s]; λ_stop / w; h k_icl w
F_H, F_STOP, F_HKW = 0, 1, 2
N_FSCALARS = 8


def offsets(nj: int, npar: int, n: int) -> np.ndarray:
    """Starts of the regions in REGIONS order, then the float buffer's total length."""
    m, pp = nj * npar, npar * npar
    sizes = ((n + 1) * m, n * m, n * nj, n * nj, m, nj, m, nj, m, nj, m, nj, pp, npar, pp, pp,
             pp, pp, npar, npar, npar)  # fmt: skip
    return np.cumsum((N_FSCALARS, *sizes)).astype(np.int64)


@jit_inline
def _push(f, i, momentum, Y4, dq, tau):  # type: ignore[no-untyped-def]
    """Add the sample t_k (period k − 1 → k: ∫Y4 by the trapezoid, the Coulomb columns exactly
    for a q̇ linear in the period, ∫τ under a zero-order hold); True when (calY, calT) hold the
    window ending at t_k, t_k > Δt (eq. 19: 𝒴 = 0 for t ∈ [0, Δt])."""
    nj, npar, n, k = i[H_NJ], i[H_NP], i[H_N], i[H_COUNT]
    m, h, o = nj * npar, f[F_H], O_FIRST
    oP, oPY, oPD = i[o + R_P], i[o + R_PREVY4], i[o + R_PREVDQ]
    oSY, oST = i[o + R_SUMY], i[o + R_SUMT]
    if i[H_HAS_PREV] == 1:
        j = (k - 1) % n
        oY, oT, oX = i[o + R_DY] + j * m, i[o + R_DT] + j * nj, i[o + R_CROSS] + j * nj
        for r in range(nj):
            for c in range(npar):
                inc = 0.5 * h * (f[oPY + r * npar + c] + Y4[r, c])
                f[oSY + r * npar + c] += inc - f[oY + r * npar + c]
                f[oY + r * npar + c] = inc
            a, b, col = f[oPD + r], dq[r], i[O_END + nj + r]
            was = f[oX + r] != 0.0
            now = ((a > 0.0) != (b > 0.0)) or ((a < 0.0) != (b < 0.0))  # sgn(a) ≠ sgn(b)
            if col >= 0 and now:  # exact ∫ sgn(v) for v linear from a to b
                fr = abs(a) / (abs(a) + abs(b))
                sa = 0.0 if a == 0.0 else math.copysign(1.0, a)
                sb = 0.0 if b == 0.0 else math.copysign(1.0, b)
                inc = h * (fr * sa + (1.0 - fr) * sb)
                f[oSY + r * npar + col] += inc - f[oY + r * npar + col]
                f[oY + r * npar + col] = inc
            if now != was:
                i[O_END + r] += 1 if now else -1
                f[oX + r] = 1.0 if now else 0.0
            d = h * tau[r]
            f[oST + r] += d - f[oT + r]
            f[oT + r] = d
        if j == n - 1:  # refresh the running sums once per window (no drift)
            oY, oT = i[o + R_DY], i[o + R_DT]
            for e in range(m):
                s = 0.0
                for p in range(n):
                    s += f[oY + p * m + e]
                f[oSY + e] = s
            for r in range(nj):
                s = 0.0
                for p in range(n):
                    s += f[oT + p * nj + r]
                f[oST + r] = s
    kp = oP + (k % (n + 1)) * m
    for r in range(nj):
        f[oPD + r] = dq[r]
        for c in range(npar):
            f[kp + r * npar + c] = momentum[r, c]
            f[oPY + r * npar + c] = Y4[r, c]
    i[H_HAS_PREV] = 1
    i[H_COUNT] = k + 1
    if k <= n:
        return False
    kq = oP + ((k - n) % (n + 1)) * m
    oCY, oCT = i[o + R_CALY], i[o + R_CALT]
    for r in range(nj):
        f[oCT + r] = f[oST + r]
        for c in range(npar):
            e = r * npar + c
            f[oCY + e] = momentum[r, c] - f[kq + e] + f[oSY + e]
    return True


@jit
def _cholesky(f, oA, oL, n):  # type: ignore[no-untyped-def]
    """Lower Cholesky factor of the n × n matrix at f[oA:] into f[oL:]; False if it is not
    positive definite."""
    for j in range(n):
        s = f[oA + j * n + j]
        for p in range(j):
            s -= f[oL + j * n + p] * f[oL + j * n + p]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        f[oL + j * n + j] = d
        for r in range(j + 1, n):
            t = f[oA + r * n + j]
            for p in range(j):
                t -= f[oL + r * n + p] * f[oL + j * n + p]
            f[oL + r * n + j] = t / d
        for r in range(j):
            f[oL + r * n + j] = 0.0
    return True


@jit
def is_above(f, oS, lam, oA, oL, n):  # type: ignore[no-untyped-def]
    """λ_min(S) >= lam for the n × n matrix S at f[oS:], by a Cholesky factorization of
    S − lam I (A at f[oA:], L at f[oL:]: scratch)."""
    tr = 0.0
    for r in range(n):
        tr += f[oS + r * n + r]
    if tr < n * lam:
        return False
    for e in range(n * n):
        f[oA + e] = f[oS + e]
    for r in range(n):
        f[oA + r * n + r] -= lam
    return _cholesky(f, oA, oL, n)


@jit_inline
def _offer(f, i, Y, T, keep, window):  # type: ignore[no-untyped-def]
    """Offer a point to the stack unless frozen, then the excitation check: (Y, T) with the
    rows where ``keep[r]`` is False zeroed, or (``window``) the window's (calY, calT) without
    the rows of joints that reversed inside it when reversals are skipped (nothing if every
    row did). True if added."""
    nj, npar, o = i[H_NJ], i[H_NP], O_FIRST
    i[H_ADDED] = 0
    i[H_REACHED] = 0
    oY, oT, oS, ob = i[o + R_CANDY], i[o + R_CANDT], i[o + R_S], i[o + R_B]
    oCY, oCT = i[o + R_CALY], i[o + R_CALT]
    kept = 0
    for r in range(nj):
        if window:
            w = 0.0 if i[H_SKIP] == 1 and i[O_END + r] > 0 else 1.0
            f[oT + r] = w * f[oCT + r]
            for c in range(npar):
                f[oY + r * npar + c] = w * f[oCY + r * npar + c]
        else:
            w = 1.0 if keep[r] else 0.0
            f[oT + r] = w * T[r]
            for c in range(npar):
                f[oY + r * npar + c] = w * Y[r, c]
        if w != 0.0:
            kept += 1
    if (window and kept == 0) or i[H_FROZEN] == 1:
        return False
    for a in range(npar):
        s = 0.0
        for r in range(nj):
            s += f[oY + r * npar + a] * f[oT + r]
        f[ob + a] += s
        for c in range(a, npar):
            v = 0.0
            for r in range(nj):
                v += f[oY + r * npar + a] * f[oY + r * npar + c]
            f[oS + a * npar + c] += v
            if c != a:
                f[oS + c * npar + a] += v
    i[H_POINTS] += 1
    i[H_ADDED] = 1
    if i[H_CHECK] == 1:
        if is_above(f, oS, f[F_STOP], i[o + R_A], i[o + R_L], npar):
            i[H_CHECK] = 0
            i[H_REACHED] = 1
            if i[H_FREEZE] == 1:
                i[H_FROZEN] = 1
        i[H_FACTORED] = 0  # L was used as scratch
    return True


@jit
def stack_add(f, i, calY, calT, keep):  # type: ignore[no-untyped-def]
    """Offer the point (𝒴, 𝒯) with the rows where ``keep[r]`` is False zeroed; True if added."""
    return _offer(f, i, calY, calT, keep, False)


@jit_inline
def _update(f, i, grad):  # type: ignore[no-untyped-def]
    """θ̂ over one period (eq. 26): implicit (backward Euler on the ICL term, a Cholesky solve
    of (Γ⁻¹ + h k_icl w S) θ̂⁺ = Γ⁻¹ θ̂ + h (Y2ᵀr + k_icl w b)) or explicit Euler."""
    npar, o = i[H_NP], O_FIRST
    h, hkw = f[F_H], f[F_HKW]
    oS, ob, oGi, oG = i[o + R_S], i[o + R_B], i[o + R_GINV], i[o + R_G]
    oL, oA, th, rhs, y = i[o + R_L], i[o + R_A], i[o + R_THETA], i[o + R_RHS], i[o + R_Y]
    if i[H_IMPLICIT] == 0:
        for r in range(npar):
            resid = f[ob + r]
            for c in range(npar):
                resid -= f[oS + r * npar + c] * f[th + c]
            f[rhs + r] = h * grad[r] + hkw * resid
        for r in range(npar):
            t = 0.0
            for c in range(npar):
                t += f[oG + r * npar + c] * f[rhs + c]
            f[y + r] = t
        for r in range(npar):
            f[th + r] += f[y + r]
        return True
    for r in range(npar):
        t = h * grad[r] + hkw * f[ob + r]
        for c in range(npar):
            t += f[oGi + r * npar + c] * f[th + c]
        f[rhs + r] = t
    if i[H_ADDED] == 1 or i[H_FACTORED] == 0:
        for e in range(npar * npar):
            f[oA + e] = f[oGi + e] + hkw * f[oS + e]
        if not _cholesky(f, oA, oL, npar):
            i[H_BAD] = 1
            return False
        i[H_FACTORED] = 1
    for r in range(npar):  # solve L Lᵀ θ̂⁺ = rhs
        t = f[rhs + r]
        for p in range(r):
            t -= f[oL + r * npar + p] * f[y + p]
        f[y + r] = t / f[oL + r * npar + r]
    for r in range(npar - 1, -1, -1):
        t = f[y + r]
        for p in range(r + 1, npar):
            t -= f[oL + p * npar + r] * f[th + p]
        f[th + r] = t / f[oL + r * npar + r]
    return True


@jit_inline
def _step(f, i, momentum, Y4, dq, tau, grad):  # type: ignore[no-untyped-def]
    """One control period of the ICL estimator: push the sample into the window, offer the
    full window to the stack, advance θ̂. False if the implicit system is not positive
    definite (θ̂ is then left unchanged)."""
    i[H_ADDED] = 0
    i[H_REACHED] = 0
    if _push(f, i, momentum, Y4, dq, tau):
        _offer(f, i, momentum, tau, dq, True)
    return _update(f, i, grad)


window_push = jit(_push.py_func)
icl_step = jit(_step.py_func)
