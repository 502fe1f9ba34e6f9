"""The regressors of any fixed-base robot in base-parameter coordinates, from Pinocchio calls.

With Y(q, v, a) = Y_π(q, v, a) E (Pinocchio's joint-torque regressor on the base columns, see
:mod:`rassor_pin.dynamics.base_params`) and Y⁰ the same with gravity off:

* M(q) a = Y⁰(q, 0, a), g(q) = Y(q, 0, 0) and c(v) = C(q, v) v = Y⁰(q, v, 0).
* C(q, x) y is symmetric bilinear in (x, y) (Christoffel form; Pinocchio's
  ``computeCoriolisMatrix`` is that C, tests/test_general_regressor.py), so by polarization
  C(q, x) y = c((x + y)/2) − c((x − y)/2).

Then, for N joints and the friction columns [diag(q̇) | diag(sgn q̇)]:

* Y1(q, q̇, q̈): τ = M q̈ + C q̇ + g + F — one call, Y(q, q̇, q̈).
* Y2 (the controller's, with e = q_d − q, ė = q̇_d − q̇, a = q̈_d + α ė, y = q̇_d + α e):
  M a + C(q, q̇) y + g + F(q̇) = Y(q, (q̇ + y)/2, a) − Y⁰(q, (q̇ − y)/2, 0) — two calls.
* momentum M(q) q̇ = Y⁰(q, 0, q̇) — one call (friction columns 0).
* Y4 (the ICL integrand) = −Ṁ q̇ + C q̇ + g + F = −Cᵀ q̇ + g + F = −∂T/∂q + g + F, with
  (Cᵀ v)_i = vᵀ C(q, e_i) v = vᵀ [c(v + s e_i) − c(v − s e_i)] / (4 s) for any s > 0
  (s = max|v| balances the two terms) — 2N + 1 calls, one when q̇ = 0.

Each method writes into a preallocated (N, n_base) array (``out``) and keeps its own Pinocchio
``Data``: one instance per thread. Pinocchio's Python binding returns a fresh regressor array per
call; nothing else is allocated per step.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..params import coulomb_sign
from .base_params import BaseParameters

__all__ = ["GeneralRegressor"]


class GeneralRegressor:
    """Y1, Y2, the momentum regressor and Y4 of any robot, in base-parameter coordinates.

    Args:
        base: The robot's base parameters
            (:func:`~rassor_pin.dynamics.base_params.base_parameters`).

    Attributes:
        n: Number of joints N.
        p: Number of base parameters (rigid + friction).
        r: Number of rigid base parameters.
    """

    def __init__(self, base: BaseParameters) -> None:
        self.base = base
        self._model = base.robot.model
        self._data = self._model.createData()
        self._model0 = self._model.copy()
        self._model0.gravity.linear = np.zeros(3)
        self._data0 = self._model0.createData()
        self._idx = np.ascontiguousarray(base.independent, dtype=np.intp)
        self.n = int(self._model.nv)
        self.r = int(base.n_base_rigid)
        self.p = int(base.n_base)
        n = self.n
        self._diag = np.arange(n)
        self._zero = np.zeros(n)
        self._x = np.empty(n)
        self._y = np.empty(n)
        self._a = np.empty(n)
        self._tmp = np.empty((n, self.r))
        self._tmp2 = np.empty((n, self.r))

    # --- building blocks --------------------------------------------------------------------

    def _rigid(
        self, model0: bool, q: np.ndarray, v: np.ndarray, a: np.ndarray, out: np.ndarray
    ) -> None:
        """out (N, r) ← Y_π(q, v, a) on the base columns (gravity off if ``model0``)."""
        if model0:
            Y = pin.computeJointTorqueRegressor(self._model0, self._data0, q, v, a)
        else:
            Y = pin.computeJointTorqueRegressor(self._model, self._data, q, v, a)
        np.take(Y, self._idx, axis=1, out=out, mode="clip")

    def _friction(self, dq: np.ndarray, out: np.ndarray) -> None:
        """out[:, r:] ← [diag(q̇) | diag(sgn q̇)]."""
        r, n, d = self.r, self.n, self._diag
        out[:, r:] = 0.0
        out[d, r + d] = dq
        out[d, r + n + d] = coulomb_sign(dq)

    def _out(self, out: np.ndarray | None) -> np.ndarray:
        return np.empty((self.n, self.p)) if out is None else out

    # --- regressors -------------------------------------------------------------------------

    def Y1(
        self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """τ = Y1(q, q̇, q̈) θ_b: inverse dynamics with friction, shape (N, p)."""
        Y = self._out(out)
        self._rigid(False, q, dq, ddq, self._tmp)
        Y[:, : self.r] = self._tmp
        self._friction(dq, Y)
        return Y

    def Y2(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        qd: np.ndarray,
        dqd: np.ndarray,
        ddqd: np.ndarray,
        alpha: float,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """M(q)(q̈_d + α ė) + C(q, q̇)(q̇_d + α e) + g(q) + F(q̇) regressor, shape (N, p)."""
        Y = self._out(out)
        a, x, y = self._a, self._x, self._y
        np.subtract(dqd, dq, out=a)
        a *= alpha
        a += ddqd  # a = q̈_d + α ė
        np.subtract(qd, q, out=y)
        y *= alpha
        y += dqd  # y = q̇_d + α e
        np.add(dq, y, out=x)
        x *= 0.5
        self._rigid(False, q, x, a, self._tmp)
        np.subtract(dq, y, out=x)
        x *= 0.5
        self._rigid(True, q, x, self._zero, self._tmp2)
        np.subtract(self._tmp, self._tmp2, out=Y[:, : self.r])
        self._friction(dq, Y)
        return Y

    def momentum(self, q: np.ndarray, dq: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Regressor of M(q) q̇ (friction columns 0), shape (N, p)."""
        Y = self._out(out)
        self._rigid(True, q, self._zero, dq, self._tmp)
        Y[:, : self.r] = self._tmp
        Y[:, self.r :] = 0.0
        return Y

    def Y4(self, q: np.ndarray, dq: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """−Ṁ q̇ + C q̇ + g + F = −C(q, q̇)ᵀ q̇ + g(q) + F(q̇) regressor, shape (N, p)."""
        Y = self._out(out)
        R = Y[:, : self.r]
        self._rigid(False, q, self._zero, self._zero, R)  # g(q)
        s = float(np.max(np.abs(dq))) if self.n else 0.0
        if s > 0.0:
            x, tmp, tmp2 = self._x, self._tmp, self._tmp2
            w = -0.25 / s
            for i in range(self.n):
                x[:] = dq
                x[i] += s
                self._rigid(True, q, x, self._zero, tmp)
                x[i] -= 2.0 * s
                self._rigid(True, q, x, self._zero, tmp2)
                tmp -= tmp2  # 4 s C(q, e_i) q̇, rows j
                R[i] += w * (dq @ tmp)
        self._friction(dq, Y)
        return Y

    def Y3(
        self, q: np.ndarray, dq: np.ndarray, q_prev: np.ndarray, dq_prev: np.ndarray
    ) -> np.ndarray:
        """M(q) q̇ − M(q_prev) q̇_prev regressor, shape (N, p)."""
        return self.momentum(q, dq) - self.momentum(q_prev, dq_prev)

    # --- batches (offline) ------------------------------------------------------------------

    def Y1_batch(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Y1 of many samples, each input shape (n, N); returns (n, N, p)."""
        q, dq, ddq = (np.asarray(x, dtype=float).reshape(-1, self.n) for x in (q, dq, ddq))
        out = np.empty((q.shape[0], self.n, self.p))
        for k in range(q.shape[0]):
            self.Y1(q[k], dq[k], ddq[k], out[k])
        return out

    # --- dynamics straight from Pinocchio (for plants and tests) ------------------------------

    def rnea(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """M q̈ + C q̇ + g (no friction) [N·m or N]."""
        return np.array(pin.rnea(self._model, self._data, q, dq, ddq))

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """F_v q̇ + F_s sgn(q̇) from the URDF's ``<dynamics damping friction>``."""
        return np.asarray(self._model.damping) * dq + np.asarray(
            self._model.friction
        ) * coulomb_sign(np.asarray(dq))
