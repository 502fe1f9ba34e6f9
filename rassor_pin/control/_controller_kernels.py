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
from ._icl_kernels import H_REACHED, O_FIRST, R_THETA, _step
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
REGIONS = ("desired", "e", "r", "a", "y", "tau", "applied", "applied_prev", "limit", "kvec",
           "grad", "Y2", "momentum", "Y4", "G", "Mc", "Cb", "P_in", "P_g", "coef", "offset",
           "config", "scalars", "zero")  # fmt: skip
(R_DES, R_E, R_R, R_A, R_Y, R_TAU, R_APP, R_PREV, R_LIM, R_K, R_GRAD, R_Y2, R_MOM, R_Y4, R_G,
 R_MC, R_CB, R_PIN, R_PG, R_COEF, R_OFF, R_CONF, R_SC, R_ZERO) = range(len(REGIONS))  # fmt: skip
S_ALPHA, S_SCALE = 0, 1  # slots of "scalars"


def layout(
    n: int, r: int, p: int, width_in: int, width_g: int, n_terms: int, nq: int
) -> tuple[np.ndarray, dict[str, tuple[int, tuple[int, ...]]]]:
    """The int64 layout and {region: (start, shape)} of a workspace."""
    vec, mat = (n,), (n, p)
    shapes: dict[str, tuple[int, ...]] = dict.fromkeys(REGIONS, vec)
    shapes |= {"desired": (3, n), "grad": (p,), "Y2": mat, "momentum": mat, "Y4": mat}
    shapes |= {"G": (n, r), "Mc": (n, n, r), "Cb": (n, n, n, r), "P_in": (r, width_in)}
    shapes |= {"P_g": (r, width_g), "coef": (n, 2 + 3 * n_terms), "config": (nq,)}
    shapes["scalars"] = (4,)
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


@jit_inline
def _finite(q, dq, measured):  # type: ignore[no-untyped-def]
    for i in range(q.size):
        if not (math.isfinite(q[i]) and math.isfinite(dq[i]) and math.isfinite(measured[i])):
            return False
    return True


@jit_inline
def _errors(ws, lay, t, q, dq, measured):  # type: ignore[no-untyped-def]
    """The previous period's torque, q_d (compiled cosines if flagged), e, r, a = q̈_d + α ė
    and y = q̇_d + α e."""
    n, o = lay[L_N], N_HEADER
    prev, des = lay[o + R_PREV], lay[o + R_DES]
    for i in range(n):  # first: ``measured`` may alias ``applied``
        ws[prev + i] = measured[i]
    if lay[L_TRAJ] == 1:
        width = 2 + 3 * lay[L_K]
        coef = ws[lay[o + R_COEF] : lay[o + R_COEF] + n * width].reshape((n, width))
        cosines(t, coef, ws[des : des + 3 * n].reshape((3, n)))
    alpha = ws[lay[o + R_SC] + S_ALPHA]
    e, r, a, y = lay[o + R_E], lay[o + R_R], lay[o + R_A], lay[o + R_Y]
    for i in range(n):
        ws[e + i] = ws[des + i] - q[i]
        de = ws[des + n + i] - dq[i]
        ws[r + i] = de + alpha * ws[e + i]
        ws[a + i] = ws[des + 2 * n + i] + alpha * de
        ws[y + i] = ws[des + n + i] + alpha * ws[e + i]


@jit_inline
def _torque(ws, lay, f, theta):  # type: ignore[no-untyped-def]
    """τ = Y2 θ̂ + e + k r (eq. 15), clipped to the limits if asked; grad = Y2ᵀ r. θ̂ is at
    f[theta:]."""
    n, p, o = lay[L_N], lay[L_P], N_HEADER
    Y2, e, r, k = lay[o + R_Y2], lay[o + R_E], lay[o + R_R], lay[o + R_K]
    tau, app, lim = lay[o + R_TAU], lay[o + R_APP], lay[o + R_LIM]
    for i in range(n):
        s = 0.0
        for c in range(p):
            s += ws[Y2 + i * p + c] * f[theta + c]
        v = s + ws[e + i] + ws[k + i] * ws[r + i]
        ws[tau + i] = v
        if lay[L_CLIP] == 1:
            v = min(max(v, -ws[lim + i]), ws[lim + i])
        ws[app + i] = v
    grad = lay[o + R_GRAD]
    for c in range(p):
        s = 0.0
        for i in range(n):
            s += ws[Y2 + i * p + c] * ws[r + i]
        ws[grad + c] = s


@jit_inline
def _views(ws, lay):  # type: ignore[no-untyped-def]
    """The regions the regressor kernels take, as arrays: P_in, P_g, G, Mc, Cb, Y2, momentum,
    Y4, a, y, zero, applied_prev, grad."""
    n, r, p, o = lay[L_N], lay[L_R], lay[L_P], N_HEADER
    s = lay[o : o + len(REGIONS)]
    return (
        ws[s[R_PIN] : s[R_PIN] + r * lay[L_WIN]].reshape((r, lay[L_WIN])),
        ws[s[R_PG] : s[R_PG] + r * lay[L_WG]].reshape((r, lay[L_WG])),
        ws[s[R_G] : s[R_G] + n * r].reshape((n, r)),
        ws[s[R_MC] : s[R_MC] + n * n * r].reshape((n, n, r)),
        ws[s[R_CB] : s[R_CB] + n * n * n * r].reshape((n, n, n, r)),
        ws[s[R_Y2] : s[R_Y2] + n * p].reshape((n, p)),
        ws[s[R_MOM] : s[R_MOM] + n * p].reshape((n, p)),
        ws[s[R_Y4] : s[R_Y4] + n * p].reshape((n, p)),
        ws[s[R_A] : s[R_A] + n],
        ws[s[R_Y] : s[R_Y] + n],
        ws[s[R_ZERO] : s[R_ZERO] + n],
        ws[s[R_PREV] : s[R_PREV] + n],
        ws[s[R_GRAD] : s[R_GRAD] + p],
    )


@jit
def polar_step(ptrs, lay, ws, t, q, dq, measured, f, fi):  # type: ignore[no-untyped-def]
    """One period under the polar plan, after Pinocchio's evaluations: eq. (15), the ICL
    regressors, the ICL update (26). Returns a status code."""
    if not _finite(q, dq, measured):
        return NOT_FINITE
    _errors(ws, lay, t, q, dq, measured)
    P_in, P_g, G, Mc, Cb, Y2, mom, Y4, a, y, z, prev, grad = _views(ws, lay)
    polar_blocks(ptrs, lay[L_N], P_in, P_g, G, Mc, Cb)
    polar_rows(G, Mc, Cb, a, dq, y, dq, True, Y2)
    _torque(ws, lay, f, fi[O_FIRST + R_THETA])
    polar_rows(G, Mc, Cb, dq, z, z, dq, False, mom)
    polar_y4(G, Cb, dq, Y4)
    if not _step(f, fi, mom, Y4, dq, prev, grad):
        return NOT_SPD
    return REACHED if fi[H_REACHED] else OK


@jit
def direct_pre(lay, ws, t, q, dq, measured, V, A, cmap):  # type: ignore[no-untyped-def]
    """Before Pinocchio's evaluations under the direct plan: errors, the evaluations' inputs
    and the configuration. Returns a status code."""
    if not _finite(q, dq, measured):
        return NOT_FINITE
    n, o = lay[L_N], N_HEADER
    _errors(ws, lay, t, q, dq, measured)
    a, y, off, conf = lay[o + R_A], lay[o + R_Y], lay[o + R_OFF], lay[o + R_CONF]
    ws[lay[o + R_SC] + S_SCALE] = direct_inputs(dq, dq, ws[y : y + n], ws[a : a + n], V, A)
    config_into(cmap, ws[off : off + n], q, ws[conf : conf + lay[L_NQ]])
    return OK


@jit
def direct_main(ptrs, lay, ws, dq, f, fi):  # type: ignore[no-untyped-def]
    """After the direct plan's evaluations: eq. (15), the ICL regressors and update."""
    n = lay[L_N]
    P_in, P_g, _, _, _, Y2, mom, Y4, _, _, _, prev, grad = _views(ws, lay)
    direct_y2(ptrs, n, P_in, P_g, dq, Y2)
    _torque(ws, lay, f, fi[O_FIRST + R_THETA])
    scale = ws[lay[N_HEADER + R_SC] + S_SCALE]
    direct_momentum_y4(ptrs, n, P_in, P_g, dq, scale, mom, Y4)
    if not _step(f, fi, mom, Y4, dq, prev, grad):
        return NOT_SPD
    return REACHED if fi[H_REACHED] else OK
