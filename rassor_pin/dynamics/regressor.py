"""The paper's regressors from Pinocchio's joint-torque regressor (the fast path).

Pinocchio gives τ = Y_π(q, q̇, q̈) π with π the 10 dynamic parameters per body about each
joint frame. :class:`~rassor_pin.model.loading.RobotModel` carries matrices ``B`` that turn Y_π
into the paper's θ-regressor (see :func:`rassor_pin.model.loading.rigid_parameter_map`): the
inertial part Y_π(q, q̇, q̈) − Y_π(q, 0, 0) times ``B[:, :3]`` gives the (p1, p2, p3)
columns, the gravity part Y_π(q, 0, 0) times ``B[:, 3:]`` the (G1, G2) columns; friction
columns are q̇ and sgn(q̇) (eqs 5–6).

Every regressor here comes from six Pinocchio calls at one configuration q
(:meth:`Regressor.basis`), none from :mod:`rassor_pin.dynamics.paper`:

* G: Y_π(q, 0, 0);
* the columns of M(q): Y_π(q, 0, e_j) − Y_π(q, 0, 0), so M(q) a is linear in a;
* the Coriolis form c(v) = V_m(q, v) v: Y_π(q, v, 0) − Y_π(q, 0, 0) for v = e1, e2, e1 + e2.
  V_m(q, x) y is symmetric bilinear in (x, y) (Christoffel form), so by polarization
  V_m(q, x) y = x1 y1 c(e1) + x2 y2 c(e2) + ½(x1 y2 + x2 y1)(c(e1 + e2) − c(e1) − c(e2)).

These six are also the fewest the maths allows with one Pinocchio regressor per call, for a
general two-joint model: Y2 needs M a and the bilinear V_m(q, q̇) y at y ≠ q̇; Y4 contracts
the *rows* of V_m(q, e_i) q̇ with q̇, which is no linear combination of evaluations
Y_π(q, v, a) and needs the whole symmetric bilinear form (three quadratic evaluations for two
joints); M q̇ and M a need both columns of M; G needs Y_π(q, 0, 0) apart, since its θ
columns (G1, G2) differ from the inertial ones. Fewer calls would use the structure of this
particular arm (M depending on q2 only), which :class:`RegressorBlocks` exploits offline.

Then Y1 (eq. 7), Y2 (eq. 14, with the mixed term V_m(q, q̇)(q̇_d + α e)), the momentum M q̇
(for Y3, eq. 23) and Y4 (eq. 24) follow, using −Ṁ q̇ + V_m q̇ = −V_mᵀ q̇ (Property 3:
Ṁ = V_m + V_mᵀ) with (V_mᵀ v)_i = vᵀ V_m(q, e_i) v.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .. import _jit
from ..model.loading import RobotModel
from ..params import N_THETA, coulomb_sign
from . import _regressor_kernels as _k

__all__ = [
    "BASIS_INPUTS",
    "TRIG_TOL",
    "Regressor",
    "RegressorBasis",
    "RegressorBlocks",
    "batch_regressors",
]

TRIG_TOL = 1e-10
"""Largest relative error of the trigonometric form of the regressor blocks (else per-sample
Pinocchio evaluations are used), see :class:`RegressorBlocks`."""

_E = np.eye(2)
_E0 = np.ascontiguousarray(_E[0])
_E1 = np.ascontiguousarray(_E[1])
_E12 = np.array([1.0, 1.0])
_Z2 = np.zeros(2)

BASIS_INPUTS: tuple[tuple[np.ndarray, np.ndarray], ...] = (
    (_Z2, _Z2),
    (_Z2, _E0),
    (_Z2, _E1),
    (_E0, _Z2),
    (_E1, _Z2),
    (_E12, _Z2),
)
"""(q̇, q̈) of the six Pinocchio evaluations of :meth:`Regressor.basis`, in its order (do not
modify)."""


class RegressorBasis:
    """The regressor's building blocks at one configuration q.

    A plain slotted class rather than a dataclass: one is built every controller step.

    Attributes:
        q: Joint angles (paper convention) [rad], shape (2,).
        inertial: Five flattened 2×3 blocks (columns p1, p2, p3), shape (5, 6): M e1, M e2,
            c(e1), c(e2), c(e1 + e2), each row-major [row 1 | row 2].
        gravity: 2×2 block (columns G1, G2) of G(q).
    """

    __slots__ = ("gravity", "inertial", "q")

    def __init__(self, q: np.ndarray, inertial: np.ndarray, gravity: np.ndarray) -> None:
        self.q = q
        self.inertial = inertial
        self.gravity = gravity

    def _assemble(self, weights: np.ndarray, dq: np.ndarray, full: bool) -> np.ndarray:
        Y = np.empty((2, N_THETA))
        _k.assemble(weights, self.inertial, self.gravity, dq, full, Y)
        return Y

    def Y1(self, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Y1(q, q̇, q̈) of eq. (7), shape (2, 9)."""
        w = np.empty(5)
        _k.bilinear_weights(ddq[0], ddq[1], dq[0], dq[1], dq[0], dq[1], w)
        return self._assemble(w, dq, True)

    def Y2(
        self, dq: np.ndarray, qd: np.ndarray, dqd: np.ndarray, ddqd: np.ndarray, alpha: float
    ) -> np.ndarray:
        """Y2 of eq. (14) with e = q_d − q, ė = q̇_d − q̇; shape (2, 9)."""
        a = ddqd + alpha * (dqd - dq)
        y = dqd + alpha * (qd - self.q)
        w = np.empty(5)
        _k.bilinear_weights(a[0], a[1], dq[0], dq[1], y[0], y[1], w)
        return self._assemble(w, dq, True)

    def momentum(self, dq: np.ndarray) -> np.ndarray:
        """Regressor of M(q) q̇ (the two halves of Y3, eq. 23), shape (2, 9)."""
        w = np.empty(5)
        _k.momentum_weights(dq, w)
        return self._assemble(w, dq, False)

    def Y4(self, dq: np.ndarray) -> np.ndarray:
        """Y4(q, q̇) of eq. (24): −V_m(q, q̇)ᵀ q̇ + G + F_v q̇ + F_s, shape (2, 9).

        (V_mᵀ v)_i = vᵀ V_m(q, e_i) v: the weights of V_m(q, e_i) v, rows contracted with v.
        """
        Y = np.empty((2, N_THETA))
        _k.y4_rows(self.inertial, self.gravity, np.asarray(dq, dtype=float), Y)
        return Y


class Regressor:
    """The paper's regressors Y1, Y2, Y3, Y4 computed with Pinocchio for one robot.

    Holds its own Pinocchio ``Data``: one instance per thread.

    Args:
        robot: A model from :func:`rassor_pin.model.loading.load_model`.
    """

    def __init__(self, robot: RobotModel) -> None:
        _jit.ready()
        self.robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self._B = np.ascontiguousarray(robot.B, dtype=float)
        self._offset = np.asarray(robot.q_offset, dtype=float)
        self.pin_model = self._model
        """Pinocchio's model."""
        self.pin_data = self._data
        """This instance's Pinocchio data."""
        self.projection = _k.sparse_projection(self._B)
        """``B`` (Pinocchio's 20 parameters → the (p1, p2, p3, G1, G2) columns) in the sparse
        form the kernels take (``_regressor_kernels.sparse_projection``)."""
        self.q_offset = self._offset
        """q_paper − q_urdf [rad], shape (2,)."""

    def pinocchio_regressor(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Pinocchio's Y_π(q, q̇, q̈) (paper angles), shape (2, 20)."""
        return np.array(
            pin.computeJointTorqueRegressor(
                self._model, self._data, np.asarray(q, float) - self._offset, dq, ddq
            )
        )

    def basis(self, q: np.ndarray) -> RegressorBasis:
        """The six Pinocchio evaluations at q [rad] from which every regressor follows."""
        q = np.array(q, dtype=float)
        qp = q - self._offset
        m, d = self._model, self._data
        f = pin.computeJointTorqueRegressor
        inertial = np.empty((5, 6))
        gravity = np.empty((2, 2))
        _k.combine_basis(
            *(f(m, d, qp, v, a) for v, a in BASIS_INPUTS), self.projection, inertial, gravity
        )
        return RegressorBasis(q, inertial, gravity)

    # Convenience wrappers (one basis per call).
    def Y1(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Y1(q, q̇, q̈) of eq. (7), shape (2, 9)."""
        return self.basis(q).Y1(np.asarray(dq, float), np.asarray(ddq, float))

    def Y2(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        qd: np.ndarray,
        dqd: np.ndarray,
        ddqd: np.ndarray,
        alpha: float,
    ) -> np.ndarray:
        """Y2 of eq. (14), shape (2, 9)."""
        return self.basis(q).Y2(
            np.asarray(dq, float),
            np.asarray(qd, float),
            np.asarray(dqd, float),
            np.asarray(ddqd, float),
            alpha,
        )

    def momentum(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Regressor of M(q) q̇, shape (2, 9)."""
        return self.basis(q).momentum(np.asarray(dq, float))

    def Y3(
        self, q: np.ndarray, dq: np.ndarray, q_prev: np.ndarray, dq_prev: np.ndarray
    ) -> np.ndarray:
        """Y3 of eq. (23): M(q) q̇ − M(q_prev) q̇_prev regressor, shape (2, 9)."""
        return self.momentum(q, dq) - self.momentum(q_prev, dq_prev)

    def Y4(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Y4(q, q̇) of eq. (24), shape (2, 9)."""
        return self.basis(q).Y4(np.asarray(dq, float))

    # Dynamics straight from Pinocchio (paper angles), for the plant and the tests.
    def rnea(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Rigid-body inverse dynamics M q̈ + V_m q̇ + G (no friction) [N·m]."""
        return np.array(pin.rnea(self._model, self._data, np.asarray(q) - self._offset, dq, ddq))

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """F_v q̇ + F_s(q̇) from the URDF's ``<dynamics damping friction>`` [N·m]."""
        return np.asarray(self._model.damping) * dq + np.asarray(
            self._model.friction
        ) * coulomb_sign(dq)


class RegressorBlocks:
    """The θ-regressor blocks (inertial (n, 5, 6), gravity (n, 2, 2)) of
    :meth:`Regressor.basis <rassor_pin.dynamics.regressor.Regressor.basis>` for many q at once.

    For two parallel revolute joints every entry of the inertial blocks is a combination of
    1, cos q2, sin q2 and every entry of the gravity block one of cos q1, sin q1, cos(q1 + q2),
    sin(q1 + q2): the coefficients are fitted to Pinocchio's own evaluations at a few
    configurations and checked at others (relative error <= :data:`TRIG_TOL`). If the check
    fails (an unusual model), the blocks are evaluated by Pinocchio sample by sample.

    Args:
        robot: The model.
    """

    def __init__(self, robot: RobotModel) -> None:
        self.regressor = Regressor(robot)
        rng = np.random.default_rng(20240607)
        q_fit = rng.uniform(-math.pi, math.pi, (24, 2))
        q_chk = rng.uniform(-math.pi, math.pi, (24, 2))
        I_fit, G_fit = self._exact(q_fit)
        Fi, Fg = self._features(q_fit)
        self._ci = np.linalg.lstsq(Fi, I_fit.reshape(len(q_fit), -1), rcond=None)[0]
        self._cg = np.linalg.lstsq(Fg, G_fit.reshape(len(q_fit), -1), rcond=None)[0]
        I_chk, G_chk = self._exact(q_chk)
        I_tr, G_tr = self._trig(q_chk)
        scale = max(float(np.abs(I_chk).max()), float(np.abs(G_chk).max()), 1e-300)
        err = max(float(np.abs(I_tr - I_chk).max()), float(np.abs(G_tr - G_chk).max()))
        self.fit_error = err / scale
        self.vectorized = self.fit_error <= TRIG_TOL

    @staticmethod
    def _features(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q1, q2 = q[:, 0], q[:, 1]
        one = np.ones_like(q1)
        Fi = np.column_stack([one, np.cos(q2), np.sin(q2)])
        Fg = np.column_stack([np.cos(q1), np.sin(q1), np.cos(q1 + q2), np.sin(q1 + q2)])
        return Fi, Fg

    def _exact(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = q.shape[0]
        inertial = np.empty((n, 5, 6))
        gravity = np.empty((n, 2, 2))
        for k in range(n):
            b = self.regressor.basis(q[k])
            inertial[k] = b.inertial
            gravity[k] = b.gravity
        return inertial, gravity

    def _trig(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Fi, Fg = self._features(q)
        n = q.shape[0]
        return (Fi @ self._ci).reshape(n, 5, 6), (Fg @ self._cg).reshape(n, 2, 2)

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Blocks at the paper angles q [rad], shape (n, 2)."""
        q = np.asarray(q, dtype=float).reshape(-1, 2)
        return self._trig(q) if self.vectorized else self._exact(q)


def batch_regressors(
    inertial: np.ndarray, gravity: np.ndarray, dq: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Momentum regressor (M q̇) and Y4 (eq. 24) for many samples, shapes (n, 2, 9).

    Vectorized form of :meth:`RegressorBasis.momentum` and :meth:`RegressorBasis.Y4` (for
    offline replays of logs).
    """
    n = dq.shape[0]
    v1, v2 = dq[:, 0], dq[:, 1]
    P = np.zeros((n, 2, N_THETA))
    P[:, :, :3] = (v1[:, None] * inertial[:, 0] + v2[:, None] * inertial[:, 1]).reshape(n, 2, 3)
    w = np.zeros((n, 2, 5))
    w[:, 0, 2], w[:, 0, 3], w[:, 0, 4] = v1 - 0.5 * v2, -0.5 * v2, 0.5 * v2
    w[:, 1, 2], w[:, 1, 3], w[:, 1, 4] = -0.5 * v1, v2 - 0.5 * v1, 0.5 * v1
    blocks = w @ inertial  # (n, 2, 6): V_m(q, e_i) q̇, rows [joint 1 | joint 2]
    Y4 = np.zeros((n, 2, N_THETA))
    Y4[:, :, :3] = -(v1[:, None, None] * blocks[:, :, :3] + v2[:, None, None] * blocks[:, :, 3:])
    Y4[:, :, 3:5] = gravity
    sg = coulomb_sign(dq)
    Y4[:, 0, 5], Y4[:, 1, 6], Y4[:, 0, 7], Y4[:, 1, 8] = v1, v2, sg[:, 0], sg[:, 1]
    return P, Y4
