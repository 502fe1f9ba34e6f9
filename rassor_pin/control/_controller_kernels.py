"""Compiled kernel of :mod:`rassor_pin.control.controller` (numba): one control period's
arithmetic, from Pinocchio's six regressors to τ and the ICL regressors, in one call.

The controller's state lives in one flat float64 workspace ``ws``; the slices below name its
parts (the controller exposes them as NumPy views, so nothing is copied or allocated).
"""

from __future__ import annotations

import numpy as np

from .._jit import jit
from ..dynamics._regressor_kernels import (
    assemble,
    bilinear_weights,
    combine_basis,
    momentum_weights,
    y4_rows,
)

__all__ = ["WORKSPACE", "WORKSPACE_SIZE", "control_step"]

# Offsets into the workspace: (start, shape).
WORKSPACE: dict[str, tuple[int, tuple[int, ...]]] = {}
_at = 0
for _name, _shape in (
    ("desired", (3, 2)),  # q_d, q̇_d, q̈_d [rad, rad/s, rad/s²]
    ("e", (2,)),
    ("r", (2,)),
    ("tau", (2,)),
    ("applied", (2,)),  # τ clipped to the limits (what the actuators apply)
    ("applied_prev", (2,)),  # the torque over the previous period (for the ICL)
    ("limit", (2,)),
    ("grad", (9,)),  # Y2ᵀ r
    ("Y2", (2, 9)),
    ("momentum", (2, 9)),
    ("Y4", (2, 9)),
    ("inertial", (5, 6)),
    ("gravity", (2, 2)),
    ("weights", (5,)),
    ("gains", (3,)),  # α, k, clip (1.0 when τ is clipped to ``limit``)
):
    WORKSPACE[_name] = (_at, _shape)
    _at += int(np.prod(_shape))
WORKSPACE_SIZE = _at

_DES = WORKSPACE["desired"][0]
_E = WORKSPACE["e"][0]
_R = WORKSPACE["r"][0]
_TAU = WORKSPACE["tau"][0]
_APP = WORKSPACE["applied"][0]
_PREV = WORKSPACE["applied_prev"][0]
_LIM = WORKSPACE["limit"][0]
_GRAD = WORKSPACE["grad"][0]
_Y2 = WORKSPACE["Y2"][0]
_MOM = WORKSPACE["momentum"][0]
_Y4 = WORKSPACE["Y4"][0]
_IN = WORKSPACE["inertial"][0]
_GR = WORKSPACE["gravity"][0]
_W = WORKSPACE["weights"][0]
_GAINS = WORKSPACE["gains"][0]


@jit
def control_step(Y0, Y1, Y2, Y3, Y4, Y5, B, q, dq, measured, theta, ws):  # type: ignore[no-untyped-def]
    """One period of eq. (15) and the ICL regressors, into ``ws``.

    Y0..Y5: Pinocchio's regressors at q (see :meth:`Regressor.basis`); ``measured``: the torque
    applied over the previous period (may be ``ws``'s own ``applied`` slice).
    """
    for i in range(2):  # first: ``measured`` may alias ``applied``
        ws[_PREV + i] = measured[i]
    inertial = ws[_IN : _IN + 30].reshape((5, 6))
    gravity = ws[_GR : _GR + 4].reshape((2, 2))
    combine_basis(Y0, Y1, Y2, Y3, Y4, Y5, B, inertial, gravity)
    alpha = ws[_GAINS]
    k = ws[_GAINS + 1]
    qd = ws[_DES : _DES + 2]
    dqd = ws[_DES + 2 : _DES + 4]
    ddqd = ws[_DES + 4 : _DES + 6]
    e = ws[_E : _E + 2]
    r = ws[_R : _R + 2]
    for i in range(2):
        e[i] = qd[i] - q[i]
        r[i] = (dqd[i] - dq[i]) + alpha * e[i]
    a0 = ddqd[0] + alpha * (dqd[0] - dq[0])
    a1 = ddqd[1] + alpha * (dqd[1] - dq[1])
    w = ws[_W : _W + 5]
    bilinear_weights(a0, a1, dq[0], dq[1], dqd[0] + alpha * e[0], dqd[1] + alpha * e[1], w)
    Yc = ws[_Y2 : _Y2 + 18].reshape((2, 9))
    assemble(w, inertial, gravity, dq, True, Yc)
    for i in range(2):
        s = 0.0
        for c in range(9):
            s += Yc[i, c] * theta[c]
        tau = s + e[i] + k * r[i]
        ws[_TAU + i] = tau
        if ws[_GAINS + 2] != 0.0:
            lim = ws[_LIM + i]
            tau = min(max(tau, -lim), lim)
        ws[_APP + i] = tau
    for c in range(9):
        ws[_GRAD + c] = Yc[0, c] * r[0] + Yc[1, c] * r[1]
    momentum_weights(dq, w)
    assemble(w, inertial, gravity, dq, False, ws[_MOM : _MOM + 18].reshape((2, 9)))
    y4_rows(inertial, gravity, dq, ws[_Y4 : _Y4 + 18].reshape((2, 9)))
