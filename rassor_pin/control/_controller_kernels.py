"""Compiled kernel of :mod:`rassor_pin.control.controller` (numba): Y2 θ̂, e, r and Y4 in one call."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..dynamics._regressor_kernels import assemble, bilinear_weights, momentum_weights, y4_rows

__all__ = ["control_terms"]

_jit = njit(cache=True, nogil=True)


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
