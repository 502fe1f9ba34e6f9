"""Compiled kernels (numba) of :mod:`rassor_pin.dynamics.regressor`, whose module doc has the
maths and the two plans: Pinocchio's regressors combined into the ICL regressors, any N and p.

Each evaluation's ``jointTorqueRegressor`` (N × 10N, column-major) stays at one address, passed
as an int64 table ``ptrs`` and read in place through :func:`regressor_at` (no copy). A sparse
projection ``P`` (p, 1 + 2m) holds per column c [count, j₁, B[j₁, c], j₂, B[j₂, c], …]
(:func:`sparse_projection`); ``P_in`` projects the inertial part of a regressor, ``P_g`` the
gravity part (the same for a ``base`` parameterization).
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, types
from numba.extending import intrinsic

from .._jit import jit


@intrinsic
def _as_pointer(typingctx, addr):  # type: ignore[no-untyped-def]
    """An int64 address as a float64 pointer."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


@jit
def regressor_at(ptrs, k, n, ncol):  # type: ignore[no-untyped-def]
    """Evaluation k's regressor as an (ncol, n) array: element [j, i] is Y_π[i, j]."""
    return carray(_as_pointer(ptrs[k]), (ncol, n))  # type: ignore[call-arg]


def sparse_projection(B: np.ndarray) -> np.ndarray:
    """B (10N, p) as rows [count, j₁, B[j₁, c], …] per column c (float64); zeros skipped,
    the others added in the dense sum's order (the same result to the bit)."""
    B = np.asarray(B, dtype=float)
    nz = [np.flatnonzero(B[:, c]) for c in range(B.shape[1])]
    width = max([1, *(len(j) for j in nz)])
    P = np.zeros((B.shape[1], 1 + 2 * width))
    for c, rows in enumerate(nz):
        P[c, 0] = len(rows)
        P[c, 1 : 1 + 2 * len(rows) : 2] = rows
        P[c, 2 : 2 + 2 * len(rows) : 2] = B[rows, c]
    return P


@jit
def _proj(R, i, P, c):  # type: ignore[no-untyped-def]
    """(Y B)[i, c] of a regressor R ((10N, N), see :func:`regressor_at`)."""
    s = 0.0
    for m in range(int(P[c, 0])):
        s += R[int(P[c, 1 + 2 * m]), i] * P[c, 2 + 2 * m]
    return s


@jit
def _friction(dq, r, out, full=True):  # type: ignore[no-untyped-def]
    """Friction columns (from column r on) of out (N, p): [diag q̇ | diag sgn q̇] if ``full``,
    else zeros."""
    n = dq.size
    for i in range(out.shape[0]):
        for c in range(r, out.shape[1]):
            out[i, c] = 0.0
        if full:
            out[i, r + i] = dq[i]
            out[i, r + n + i] = 0.0 if dq[i] == 0.0 else math.copysign(1.0, dq[i])


def polar_inputs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(q̇, q̈) of the polar plan's evaluations: (0, 0); (0, e_j); (e_j, 0); (e_j + e_k, 0),
    j < k. Shapes (K, n)."""
    E, Z = list(np.eye(n)), np.zeros(n)
    pairs = [E[j] + E[k] for j in range(n) for k in range(j + 1, n)]
    V, A = [Z] * (1 + n) + E + pairs, [Z, *E] + [Z] * (n + len(pairs))
    return np.ascontiguousarray(V, dtype=float), np.ascontiguousarray(A, dtype=float)


@jit
def polar_blocks(ptrs, n, P_in, P_g, G, Mc, Cb):  # type: ignore[no-untyped-def]
    """g (n, r), M's columns Mc[j] (n, r) and the bilinear Coriolis form Cb[j, k] (n, r) from
    the polar plan's evaluations (r: the rigid columns)."""
    ncol, r = 10 * n, G.shape[1]
    R0 = regressor_at(ptrs, 0, n, ncol)
    for c in range(r):
        for i in range(n):
            z = _proj(R0, i, P_in, c)
            G[i, c] = _proj(R0, i, P_g, c)
            for j in range(n):
                Mc[j, i, c] = _proj(regressor_at(ptrs, 1 + j, n, ncol), i, P_in, c) - z
                Cb[j, j, i, c] = _proj(regressor_at(ptrs, 1 + n + j, n, ncol), i, P_in, c) - z
            m = 1 + 2 * n
            for j in range(n):
                for k in range(j + 1, n):
                    cjk = _proj(regressor_at(ptrs, m, n, ncol), i, P_in, c) - z
                    Cb[j, k, i, c] = Cb[k, j, i, c] = 0.5 * (cjk - Cb[j, j, i, c] - Cb[k, k, i, c])
                    m += 1


@jit
def polar_rows(G, Mc, Cb, a, x, y, dq, full, out):  # type: ignore[no-untyped-def]
    """out (n, p) = M a + C(q; x, y) (+ g + F(q̇) if ``full``) in the parameter columns."""
    n, r = G.shape
    for i in range(n):
        for c in range(r):
            s = G[i, c] if full else 0.0
            for j in range(n):
                s += a[j] * Mc[j, i, c]
                for k in range(n):
                    s += x[j] * y[k] * Cb[j, k, i, c]
            out[i, c] = s
    _friction(dq, r, out, full)


@jit
def polar_y4(G, Cb, dq, out):  # type: ignore[no-untyped-def]
    """Y4 (n, p) = −C(q, q̇)ᵀ q̇ + g + F: row i is −Σ_{k,l} q̇_k q̇_l C(e_i, e_k)_l + g_i."""
    n, r = G.shape
    for i in range(n):
        for c in range(r):
            s = 0.0
            for k in range(n):
                for m in range(n):
                    s += dq[k] * dq[m] * Cb[i, k, m, c]
            out[i, c] = G[i, c] - s
    _friction(dq, r, out)


@jit
def direct_inputs(dq, u, y, a, V, A):  # type: ignore[no-untyped-def]
    """(q̇, q̈) of the direct plan's evaluations into V, A (K, n); returns the scale s.

    Order: 0 (0, 0) → g; 1 (0, u) → M u (u = q̇ for the momentum); 2 + 2i, 3 + 2i
    (q̇ ± s e_i, 0) → 4 s C(e_i, q̇), s = max|q̇| (1 at rest); then, if K = 2n + 4,
    ((q̇ + y)/2, a) and ((q̇ − y)/2, 0) → M a + C(q̇, y).
    """
    n = dq.size
    s = 0.0
    for i in range(n):
        s = max(s, abs(dq[i]))
    s = 1.0 if s == 0.0 else s
    k = 2 * n + 2
    for i in range(n):
        V[0, i] = A[0, i] = V[1, i] = 0.0
        A[1, i] = u[i]
        for m in range(n):
            step = s if i == m else 0.0
            V[2 + 2 * m, i], V[3 + 2 * m, i] = dq[i] + step, dq[i] - step
            A[2 + 2 * m, i] = A[3 + 2 * m, i] = 0.0
        if V.shape[0] == k + 2:
            V[k, i], A[k, i] = 0.5 * (dq[i] + y[i]), a[i]
            V[k + 1, i], A[k + 1, i] = 0.5 * (dq[i] - y[i]), 0.0
    return s


@jit
def direct_momentum_y4(ptrs, n, P_in, P_g, dq, s, mom, Y4):  # type: ignore[no-untyped-def]
    """M u (n, p) and Y4(q, q̇) (n, p) from the direct plan's first 2n + 2 evaluations."""
    ncol, r, w = 10 * n, int(P_in.shape[0]), -0.25 / s
    R0, RM = regressor_at(ptrs, 0, n, ncol), regressor_at(ptrs, 1, n, ncol)
    for c in range(r):
        for i in range(n):
            z = _proj(R0, i, P_in, c)
            mom[i, c] = _proj(RM, i, P_in, c) - z
            acc = 0.0
            Rp = regressor_at(ptrs, 2 + 2 * i, n, ncol)
            Rm = regressor_at(ptrs, 3 + 2 * i, n, ncol)
            for m in range(n):
                acc += dq[m] * (_proj(Rp, m, P_in, c) - _proj(Rm, m, P_in, c))
            Y4[i, c] = _proj(R0, i, P_g, c) + w * acc
    _friction(dq, r, mom, False)
    _friction(dq, r, Y4)


@jit
def direct_y2(ptrs, n, P_in, P_g, dq, out):  # type: ignore[no-untyped-def]
    """Y2 (n, p) = M a + C(q̇, y) + g + F(q̇) from the direct plan's last two evaluations."""
    ncol, r = 10 * n, int(P_in.shape[0])
    R0, RA = regressor_at(ptrs, 0, n, ncol), regressor_at(ptrs, 2 * n + 2, n, ncol)
    RB = regressor_at(ptrs, 2 * n + 3, n, ncol)
    for c in range(r):
        for i in range(n):
            out[i, c] = _proj(RA, i, P_in, c) - _proj(RB, i, P_in, c) + _proj(R0, i, P_g, c)
    _friction(dq, r, out)
