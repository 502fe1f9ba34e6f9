"""Compiled kernel of :mod:`rassor_pin.control.trajectory` (numba): offset + sum of cosines."""

from __future__ import annotations

import math

from .._jit import jit

__all__ = ["cosines"]


@jit
def cosines(t, coef, out):  # type: ignore[no-untyped-def]
    """q(t) = offset + Σ A cos(ω t + φ) per joint, with q̇, q̈, into out (3, N).

    ``coef`` (N, 2 + 3K) per joint: [offset, number of terms, A₁, ω₁, φ₁, A₂, …].
    """
    for i in range(coef.shape[0]):
        q = coef[i, 0]
        dq = 0.0
        ddq = 0.0
        for k in range(int(coef[i, 1])):
            a = coef[i, 2 + 3 * k]
            w = coef[i, 3 + 3 * k]
            arg = w * t + coef[i, 4 + 3 * k]
            c = math.cos(arg)
            s = math.sin(arg)
            q += a * c
            dq -= a * w * s
            ddq -= a * w * w * c
        out[0, i] = q
        out[1, i] = dq
        out[2, i] = ddq
