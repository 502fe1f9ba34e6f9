"""Compiled kernels of :mod:`rassor_pin.dynamics.regressor` (numba): basis projection and row assembly.

Shapes: regressor blocks are the five flattened 2×3 inertial blocks ``inertial`` (5, 6)
(columns p1, p2, p3 of M e1, M e2, c(e1), c(e2), c(e1 + e2)) and ``gravity`` (2, 2)
(columns G1, G2), see :class:`rassor_pin.dynamics.regressor.RegressorBasis`. The tests check the
regressors built from them against :mod:`rassor_pin.dynamics.paper` and Pinocchio.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["assemble", "bilinear_weights", "combine_basis", "momentum_weights", "y4_rows"]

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
