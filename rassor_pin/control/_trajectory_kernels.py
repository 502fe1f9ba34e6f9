"""Compiled kernel of :mod:`rassor_pin.control.trajectory` (numba): offset + sum of cosines."""

from __future__ import annotations

import math

from numba import njit

__all__ = ["cosines"]

_jit = njit(cache=True, nogil=True)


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
