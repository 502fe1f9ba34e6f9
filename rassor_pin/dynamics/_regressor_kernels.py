"""Compiled kernels of :mod:`rassor_pin.dynamics.regressor` (numba): basis projection and row
assembly.

Shapes: regressor blocks are the five flattened 2×3 inertial blocks ``inertial`` (5, 6)
(columns p1, p2, p3 of M e1, M e2, c(e1), c(e2), c(e1 + e2)) and ``gravity`` (2, 2)
(columns G1, G2), see :class:`rassor_pin.dynamics.regressor.RegressorBasis`. The tests check the
regressors built from them against :mod:`rassor_pin.dynamics.paper` and Pinocchio.

No kernel allocates: each writes into arrays its caller owns.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit

__all__ = [
    "assemble",
    "bilinear_weights",
    "combine_basis",
    "momentum_weights",
    "sparse_projection",
    "y4_rows",
]


@jit
def _dot_col(Yk, P, i, c):  # type: ignore[no-untyped-def]
    """(Yk B)[i, c] with B in the sparse form of :func:`sparse_projection`."""
    s = 0.0
    for m in range(int(P[c, 0])):
        s += Yk[i, int(P[c, 1 + 2 * m])] * P[c, 2 + 2 * m]
    return s


@jit
def combine_basis(Y0, Y1, Y2, Y3, Y4, Y5, P, inertial, gravity):  # type: ignore[no-untyped-def]
    """Six Pinocchio regressors (each 2 × 20) → inertial (5, 6) and gravity (2, 2) blocks.

    Y0 = Y_π(q, 0, 0); Y1..Y5 are the other evaluations (not yet minus Y0); P is the
    projection B in the sparse form of :func:`sparse_projection`.
    """
    for i in range(2):
        for c in range(3):
            p0 = _dot_col(Y0, P, i, c)
            inertial[0, 3 * i + c] = _dot_col(Y1, P, i, c) - p0
            inertial[1, 3 * i + c] = _dot_col(Y2, P, i, c) - p0
            inertial[2, 3 * i + c] = _dot_col(Y3, P, i, c) - p0
            inertial[3, 3 * i + c] = _dot_col(Y4, P, i, c) - p0
            inertial[4, 3 * i + c] = _dot_col(Y5, P, i, c) - p0
    for i in range(2):
        for c in range(2):
            gravity[i, c] = _dot_col(Y0, P, i, 3 + c)


def sparse_projection(B: np.ndarray) -> np.ndarray:
    """B (20, 5) as rows [count, j₁, B[j₁, c], j₂, B[j₂, c], …] per column c (float64).

    The products with B then skip its zeros (B has a handful of non-zeros) and add the
    others in the same order as the dense sum, so the result is the same to the bit.
    """
    B = np.asarray(B, dtype=float)
    nz = [np.flatnonzero(B[:, c]) for c in range(B.shape[1])]
    P = np.zeros((B.shape[1], 1 + 2 * max(1, max(len(j) for j in nz))))
    for c, rows in enumerate(nz):
        P[c, 0] = len(rows)
        P[c, 1 : 1 + 2 * len(rows) : 2] = rows
        P[c, 2 : 2 + 2 * len(rows) : 2] = B[rows, c]
    return P


@jit
def _gravity_friction(gravity, dq, out):  # type: ignore[no-untyped-def]
    """Columns G1, G2, fv1, fv2, fs1, fs2 of a full regressor row pair."""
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


@jit
def assemble(w, inertial, gravity, dq, full, out):  # type: ignore[no-untyped-def]
    """out (2, 9) = Σ_k w_k block_k in the p columns; with ``full`` also G and friction."""
    for i in range(2):
        for c in range(3):
            s = 0.0
            for k in range(5):
                s += w[k] * inertial[k, 3 * i + c]
            out[i, c] = s
    if full:
        _gravity_friction(gravity, dq, out)
    else:
        for i in range(2):
            for c in range(3, 9):
                out[i, c] = 0.0


@jit
def bilinear_weights(a0, a1, x0, x1, y0, y1, w):  # type: ignore[no-untyped-def]
    """Weights of the five blocks for M a + V_m(q, x) y (polarization, see regressor)."""
    s = 0.5 * (x0 * y1 + x1 * y0)
    w[0] = a0
    w[1] = a1
    w[2] = x0 * y0 - s
    w[3] = x1 * y1 - s
    w[4] = s


@jit
def momentum_weights(dq, w):  # type: ignore[no-untyped-def]
    """Weights for M(q) q̇."""
    w[0] = dq[0]
    w[1] = dq[1]
    w[2] = 0.0
    w[3] = 0.0
    w[4] = 0.0


@jit
def y4_rows(inertial, gravity, dq, out):  # type: ignore[no-untyped-def]
    """Y4(q, q̇) (2, 9) of eq. (24): −V_m(q, q̇)ᵀ q̇ + G + F_v q̇ + F_s."""
    v1 = dq[0]
    v2 = dq[1]
    _gravity_friction(gravity, dq, out)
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
