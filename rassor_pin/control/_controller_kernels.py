"""Compiled kernels of :mod:`rassor_pin.control.controller` (numba): one control period's
arithmetic, from Pinocchio's regressors to τ, the ICL regressors and the ICL update, for any
number of joints N and parameters p.

The controller's state lives in one flat float64 workspace ``ws`` whose regions are named by
:data:`REGIONS` (offsets in the int64 ``lay``: dimensions, flags, then one start per region;
:func:`layout`); the controller exposes them as NumPy views, so nothing is copied or allocated.
A step is one dispatch after Pinocchio's calls (polar plan), or two around them (direct plan,
whose inputs depend on the state).

Status codes: :data:`OK`, :data:`REACHED` (ok, and the stack reached its excitation threshold
with this point), :data:`NOT_FINITE` (q, q̇ or the measured torque not finite: nothing
changed), :data:`NOT_SPD` (the implicit ICL system is not positive definite).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit, jit_inline
from ..dynamics._regressor_kernels import (
    direct_inputs,
    direct_momentum_y4,
    direct_y2,
    polar_blocks,
    polar_rows,
    polar_y4,
)
from ._icl_kernels import H_REACHED, icl_step, theta_view
from ._trajectory_kernels import cosines

__all__ = [
    "NOT_FINITE",
    "NOT_SPD",
    "OK",
    "REACHED",
    "REGIONS",
    "config_into",
    "direct_main",
    "direct_pre",
    "layout",
    "polar_step",
]

OK, REACHED, NOT_FINITE, NOT_SPD = 0, 1, 2, 3

# int header: N, r, p, K (trajectory terms), trajectory flag, clip flag, nq, projection widths
L_N, L_R, L_P, L_K, L_TRAJ, L_CLIP, L_NQ, L_WIN, L_WG = range(9)
N_HEADER = 10
REGIONS = (
    "desired",
    "e",
    "r",
    "a",
    "y",
    "tau",
    "applied",
    "applied_prev",
    "limit",
    "kvec",
    "grad",
    "Y2",
    "momentum",
    "Y4",
    "G",
    "Mc",
    "Cb",
    "P_in",
    "P_g",
    "coef",
    "offset",
    "config",
    "scalars",
    "zero",
)
(
    R_DES,
    R_E,
    R_R,
    R_A,
    R_Y,
    R_TAU,
    R_APP,
    R_PREV,
    R_LIM,
    R_K,
    R_GRAD,
    R_Y2,
    R_MOM,
    R_Y4,
    R_G,
    R_MC,
    R_CB,
    R_PIN,
    R_PG,
    R_COEF,
    R_OFF,
    R_CONF,
    R_SC,
    R_ZERO,
) = range(len(REGIONS))
S_ALPHA, S_SCALE = 0, 1  # slots of "scalars"


def layout(
    n: int, r: int, p: int, width_in: int, width_g: int, n_terms: int, nq: int
) -> tuple[np.ndarray, dict[str, tuple[int, tuple[int, ...]]]]:
    """The int64 layout and {region: (start, shape)} of a workspace."""
    shapes: dict[str, tuple[int, ...]] = {
        "desired": (3, n),
        "e": (n,),
        "r": (n,),
        "a": (n,),
        "y": (n,),
        "tau": (n,),
        "applied": (n,),
        "applied_prev": (n,),
        "limit": (n,),
        "kvec": (n,),
        "grad": (p,),
        "Y2": (n, p),
        "momentum": (n, p),
        "Y4": (n, p),
        "G": (n, r),
        "Mc": (n, n, r),
        "Cb": (n, n, n, r),
        "P_in": (r, width_in),
        "P_g": (r, width_g),
        "coef": (n, 2 + 3 * n_terms),
        "offset": (n,),
        "config": (nq,),
        "scalars": (4,),
        "zero": (n,),
    }
    lay = np.zeros(N_HEADER + len(REGIONS) + 1, dtype=np.int64)
    lay[[L_N, L_R, L_P, L_K, L_NQ, L_WIN, L_WG]] = (n, r, p, n_terms, nq, width_in, width_g)
    regions = {}
    at = 0
    for k, name in enumerate(REGIONS):
        lay[N_HEADER + k] = at
        regions[name] = (at, shapes[name])
        at += int(np.prod(shapes[name]))
    lay[N_HEADER + len(REGIONS)] = at
    return lay, regions


@jit_inline
def _v(ws, lay, k, size):  # type: ignore[no-untyped-def]
    o = lay[N_HEADER + k]
    return ws[o : o + size]


@jit_inline
def _m(ws, lay, k, rows, cols):  # type: ignore[no-untyped-def]
    o = lay[N_HEADER + k]
    return ws[o : o + rows * cols].reshape((rows, cols))


@jit
def config_into(cmap, offset, q, out):  # type: ignore[no-untyped-def]
    """Pinocchio's configuration of joint coordinates q: per joint (idx_q, idx_v, continuous)
    rows of ``cmap``; q − offset, or (cos, sin) of it for a continuous joint."""
    for j in range(cmap.shape[0]):
        iq, iv = cmap[j, 0], cmap[j, 1]
        x = q[iv] - offset[iv]
        if cmap[j, 2] == 1:
            out[iq] = math.cos(x)
            out[iq + 1] = math.sin(x)
        else:
            out[iq] = x


@jit
def _finite(q, dq, measured):  # type: ignore[no-untyped-def]
    for i in range(q.size):
        if not (math.isfinite(q[i]) and math.isfinite(dq[i]) and math.isfinite(measured[i])):
            return False
    return True


@jit
def _errors(ws, lay, t, q, dq, measured):  # type: ignore[no-untyped-def]
    """The previous period's torque, q_d (compiled cosines if flagged), e, r, a = q̈_d + α ė
    and y = q̇_d + α e."""
    n = lay[L_N]
    prev = _v(ws, lay, R_PREV, n)
    for i in range(n):  # first: ``measured`` may alias ``applied``
        prev[i] = measured[i]
    des = _m(ws, lay, R_DES, 3, n)
    if lay[L_TRAJ] == 1:
        cosines(t, _m(ws, lay, R_COEF, n, 2 + 3 * lay[L_K]), des)
    alpha = _v(ws, lay, R_SC, 4)[S_ALPHA]
    e, r, a, y = _v(ws, lay, R_E, n), _v(ws, lay, R_R, n), _v(ws, lay, R_A, n), _v(ws, lay, R_Y, n)
    for i in range(n):
        e[i] = des[0, i] - q[i]
        de = des[1, i] - dq[i]
        r[i] = de + alpha * e[i]
        a[i] = des[2, i] + alpha * de
        y[i] = des[1, i] + alpha * e[i]


@jit
def _torque(ws, lay, theta):  # type: ignore[no-untyped-def]
    """τ = Y2 θ̂ + e + k r (eq. 15), clipped to the limits if asked; grad = Y2ᵀ r."""
    n, p = lay[L_N], lay[L_P]
    Y2 = _m(ws, lay, R_Y2, n, p)
    e, r = _v(ws, lay, R_E, n), _v(ws, lay, R_R, n)
    tau, app = _v(ws, lay, R_TAU, n), _v(ws, lay, R_APP, n)
    lim, k = _v(ws, lay, R_LIM, n), _v(ws, lay, R_K, n)
    for i in range(n):
        s = 0.0
        for c in range(p):
            s += Y2[i, c] * theta[c]
        v = s + e[i] + k[i] * r[i]
        tau[i] = v
        if lay[L_CLIP] == 1:
            v = min(max(v, -lim[i]), lim[i])
        app[i] = v
    grad = _v(ws, lay, R_GRAD, p)
    for c in range(p):
        s = 0.0
        for i in range(n):
            s += Y2[i, c] * r[i]
        grad[c] = s


@jit
def polar_step(ptrs, lay, ws, t, q, dq, measured, f, fi):  # type: ignore[no-untyped-def]
    """One period under the polar plan, after Pinocchio's evaluations: eq. (15), the ICL
    regressors, the ICL update (26). Returns a status code."""
    if not _finite(q, dq, measured):
        return NOT_FINITE
    n, r, p = lay[L_N], lay[L_R], lay[L_P]
    P_in = _m(ws, lay, R_PIN, r, lay[L_WIN])
    P_g = _m(ws, lay, R_PG, r, lay[L_WG])
    _errors(ws, lay, t, q, dq, measured)
    G = _m(ws, lay, R_G, n, r)
    Mc = ws[lay[N_HEADER + R_MC] : lay[N_HEADER + R_MC] + n * n * r].reshape((n, n, r))
    Cb = ws[lay[N_HEADER + R_CB] : lay[N_HEADER + R_CB] + n * n * n * r].reshape((n, n, n, r))
    polar_blocks(ptrs, n, P_in, P_g, G, Mc, Cb)
    Y2, mom, Y4 = _m(ws, lay, R_Y2, n, p), _m(ws, lay, R_MOM, n, p), _m(ws, lay, R_Y4, n, p)
    a, y = _v(ws, lay, R_A, n), _v(ws, lay, R_Y, n)
    polar_rows(G, Mc, Cb, a, dq, y, dq, True, Y2)
    _torque(ws, lay, theta_view(f, fi))
    z = _v(ws, lay, R_ZERO, n)
    polar_rows(G, Mc, Cb, dq, z, z, dq, False, mom)
    polar_y4(G, Cb, dq, Y4)
    if not icl_step(f, fi, mom, Y4, dq, _v(ws, lay, R_PREV, n), _v(ws, lay, R_GRAD, p)):
        return NOT_SPD
    return REACHED if fi[H_REACHED] else OK


@jit
def direct_pre(lay, ws, t, q, dq, measured, V, A, cmap):  # type: ignore[no-untyped-def]
    """Before Pinocchio's evaluations under the direct plan: errors, the evaluations' inputs
    and the configuration. Returns a status code."""
    if not _finite(q, dq, measured):
        return NOT_FINITE
    n = lay[L_N]
    _errors(ws, lay, t, q, dq, measured)
    sc = _v(ws, lay, R_SC, 4)
    sc[S_SCALE] = direct_inputs(dq, dq, _v(ws, lay, R_Y, n), _v(ws, lay, R_A, n), V, A)
    config_into(cmap, _v(ws, lay, R_OFF, n), q, _v(ws, lay, R_CONF, lay[L_NQ]))
    return OK


@jit
def direct_main(ptrs, lay, ws, dq, f, fi):  # type: ignore[no-untyped-def]
    """After the direct plan's evaluations: eq. (15), the ICL regressors and update."""
    n, r, p = lay[L_N], lay[L_R], lay[L_P]
    P_in = _m(ws, lay, R_PIN, r, lay[L_WIN])
    P_g = _m(ws, lay, R_PG, r, lay[L_WG])
    Y2, mom, Y4 = _m(ws, lay, R_Y2, n, p), _m(ws, lay, R_MOM, n, p), _m(ws, lay, R_Y4, n, p)
    direct_y2(ptrs, n, P_in, P_g, dq, Y2)
    _torque(ws, lay, theta_view(f, fi))
    direct_momentum_y4(ptrs, n, P_in, P_g, dq, _v(ws, lay, R_SC, 4)[S_SCALE], mom, Y4)
    if not icl_step(f, fi, mom, Y4, dq, _v(ws, lay, R_PREV, n), _v(ws, lay, R_GRAD, p)):
        return NOT_SPD
    return REACHED if fi[H_REACHED] else OK
