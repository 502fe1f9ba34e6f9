"""The ICL regressors of any robot, in its parameter columns, from Pinocchio's regressor.

With a :class:`~rassor_pin.dynamics.parameterization.Parameterization` (the paper's θ, or base
parameters) every regressor here is a combination of Pinocchio's Y_π(q, q̇, q̈) at a few
(q̇, q̈), none from the hand-written :mod:`rassor_pin.dynamics.paper` (the tests' reference):
g(q) = Y(q, 0, 0) (gravity columns), M(q) a = Y(q, 0, a) − Y(q, 0, 0) and the Coriolis form
c(v) = C(q, v) v = Y(q, v, 0) − Y(q, 0, 0) (inertial columns). C(q, x) y is symmetric bilinear
(Christoffel form), so by polarization C(q, x) y = ¼ [c(x + y) − c(x − y)] and
C(q; e_j, e_k) = ½ [c(e_j + e_k) − c(e_j) − c(e_k)]. Then (e = q_d − q, a = q̈_d + α ė,
y = q̇_d + α e):

* Y1(q, q̇, q̈) (eq. 7) = M q̈ + C(q̇, q̇) + g + F(q̇);
* Y2 (eq. 14, the controller's) = M a + C(q̇, y) + g + F(q̇);
* the momentum M(q) q̇ (both halves of Y3, eq. 23);
* Y4 (eq. 24) = −Ṁ q̇ + C q̇ + g + F = −C(q, q̇)ᵀ q̇ + g + F (Property 3: Ṁ = C + Cᵀ), with
  (Cᵀ v)_i = vᵀ C(q, e_i) v.

Two evaluation plans, the fewer Pinocchio calls for N (inputs: :mod:`._regressor_kernels`'s
``polar_inputs``, ``direct_inputs``): ``polar`` (N ≤ 3), 1 + N + N(N+1)/2 calls at fixed
inputs (g, M's columns, C(e_j, e_k); six for the paper's arm), and ``direct`` (N ≥ 4), 2N + 4
calls at inputs built from the state. Each evaluation has its own Pinocchio ``Data``, read in
place by the kernels: one :class:`Regressor` per thread.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .. import _jit
from ..model.robot import RobotModel
from ..params import coulomb_sign
from . import _regressor_kernels as _k
from .parameterization import Parameterization, default_parameterization

Array = np.ndarray
PLANS = ("polar", "direct")
"""The evaluation plans (module doc)."""
POLAR_MAX_JOINTS = 3
"""Largest N for which the polar plan needs no more calls than the direct one."""


class Evaluations:
    """Pinocchio regressor evaluations at inputs q̇ = V[k], q̈ = A[k] (K, N) with one ``Data``
    each (V and A's rows are given to Pinocchio: write into them, never rebind); ``ptrs``:
    the address of each ``Data``'s regressor, int64 (K,), for the kernels."""

    def __init__(self, model: pin.Model, V: Array, A: Array) -> None:
        self.model = model
        self.V = np.ascontiguousarray(V, dtype=float)
        self.A = np.ascontiguousarray(A, dtype=float)
        datas = [model.createData() for _ in range(self.V.shape[0])]
        self._views = [d.jointTorqueRegressor for d in datas]  # keep alive
        self.ptrs = np.array([v.__array_interface__["data"][0] for v in self._views], np.int64)
        self._items = [(d, self.V[k], self.A[k]) for k, d in enumerate(datas)]
        self.f = pin.computeJointTorqueRegressor

    def __len__(self) -> int:
        return len(self._items)

    def run(self, config: Array, count: int | None = None) -> None:
        """Evaluate the first ``count`` (default all) at Pinocchio configuration ``config``."""
        f, m = self.f, self.model
        for d, v, a in self._items if count is None else self._items[:count]:  # no list per call
            f(m, d, config, v, a)


class Regressor:
    """Y1, Y2, the momentum regressor and Y4 of a robot in a parameterization's columns
    (default: the paper's θ for a robot of the paper's structure, else base parameters) under a
    ``plan`` (default: ``"polar"`` for N ≤ 3, else ``"direct"``).

    Attributes: ``n`` joints, ``p`` parameters, ``r`` rigid ones; ``G``, ``Mc``, ``Cb``: the
    polar plan's blocks after :meth:`polar` (g (N, r), M's columns (N, N, r), C(e_j, e_k)
    (N, N, N, r)); ``config``: the last Pinocchio configuration evaluated (persistent array).
    """

    def __init__(
        self,
        robot: RobotModel,
        parameterization: Parameterization | None = None,
        plan: str | None = None,
    ) -> None:
        _jit.ready()
        self.robot = robot
        self.param = parameterization or default_parameterization(robot)
        if self.param.n_joints != robot.nv:
            raise ValueError(
                f"the parameterization has {self.param.n_joints} joints, the robot {robot.nv}"
            )
        n, r = robot.nv, self.param.n_rigid
        self.n, self.p, self.r = n, self.param.n, r
        self.plan = plan or ("polar" if n <= POLAR_MAX_JOINTS else "direct")
        if self.plan not in PLANS:
            raise ValueError(f"plan {self.plan!r} is not one of {PLANS}")
        self.P_in = _k.sparse_projection(self.param.B_inertial)
        self.P_g = _k.sparse_projection(self.param.B_gravity)
        self.model, self.data = robot.model, robot.model.createData()
        self.polar_evals = Evaluations(self.model, *_k.polar_inputs(n))
        shape = (2 * n + 4, n)
        self.direct_evals = Evaluations(self.model, np.zeros(shape), np.zeros(shape))
        self.config = np.zeros(robot.model.nq)
        self.G, self.Mc, self.Cb = np.zeros((n, r)), np.zeros((n, n, r)), np.zeros((n, n, n, r))
        self._zero = np.zeros(n)

    @property
    def n_calls(self) -> int:
        """Pinocchio calls of one control step under this plan."""
        return len(self.polar_evals if self.plan == "polar" else self.direct_evals)

    def polar(self, q: Array) -> None:
        """The polar plan's blocks :attr:`G`, :attr:`Mc`, :attr:`Cb` at q [rad or m]."""
        ev = self.polar_evals
        ev.run(self.robot.config(q, self.config))
        _k.polar_blocks(ev.ptrs, self.n, self.P_in, self.P_g, self.G, self.Mc, self.Cb)

    def blocks_rows(self, a: Array, x: Array, y: Array, dq: Array, full: bool = True) -> Array:
        """M a + C(q; x, y) (+ g + F(q̇) if ``full``) from the blocks of the last
        :meth:`polar` call, shape (N, p)."""
        out = np.empty((self.n, self.p))
        args = (np.ascontiguousarray(v, dtype=float) for v in (a, x, y, dq))
        _k.polar_rows(self.G, self.Mc, self.Cb, *args, full, out)
        return out

    def blocks_y4(self, dq: Array) -> Array:
        """Y4(q, q̇) from the blocks of the last :meth:`polar` call, shape (N, p)."""
        out = np.empty((self.n, self.p))
        _k.polar_y4(self.G, self.Cb, np.ascontiguousarray(dq, dtype=float), out)
        return out

    def step_rows(self, q: Array, dq: Array, y: Array, a: Array) -> tuple[Array, Array, Array]:
        """(M a + C(q̇, y) + g + F(q̇), M q̇, Y4(q, q̇)), each (N, p), under this plan (one
        sample, allocating; the controller has its own fused step)."""
        q, dq, y, a = (np.ascontiguousarray(x, dtype=float) for x in (q, dq, y, a))
        Y2, mom, Y4 = (np.empty((self.n, self.p)) for _ in range(3))
        if self.plan == "polar":
            self.polar(q)
            _k.polar_rows(self.G, self.Mc, self.Cb, a, dq, y, dq, True, Y2)
            _k.polar_rows(self.G, self.Mc, self.Cb, dq, self._zero, self._zero, dq, False, mom)
            _k.polar_y4(self.G, self.Cb, dq, Y4)
        else:
            ev = self.direct_evals
            s = _k.direct_inputs(dq, dq, y, a, ev.V, ev.A)
            ev.run(self.robot.config(q, self.config))
            _k.direct_momentum_y4(ev.ptrs, self.n, self.P_in, self.P_g, dq, float(s), mom, Y4)
            _k.direct_y2(ev.ptrs, self.n, self.P_in, self.P_g, dq, Y2)
        return Y2, mom, Y4

    def Y1(self, q: Array, dq: Array, ddq: Array) -> Array:
        """Y1(q, q̇, q̈) of eq. (7): τ = Y1 θ, shape (N, p)."""
        return self.step_rows(q, dq, dq, ddq)[0]

    def Y2(self, q: Array, dq: Array, qd: Array, dqd: Array, ddqd: Array, alpha: float) -> Array:
        """Y2 of eq. (14) with e = q_d − q, ė = q̇_d − q̇; shape (N, p)."""
        q, dq, qd, dqd, ddqd = (np.asarray(x, dtype=float) for x in (q, dq, qd, dqd, ddqd))
        return self.step_rows(q, dq, dqd + alpha * (qd - q), ddqd + alpha * (dqd - dq))[0]

    def momentum(self, q: Array, dq: Array) -> Array:
        """Regressor of M(q) q̇ (friction columns 0), shape (N, p)."""
        return self.step_rows(q, dq, dq, self._zero)[1]

    def Y3(self, q: Array, dq: Array, q_prev: Array, dq_prev: Array) -> Array:
        """Y3 of eq. (23): M(q) q̇ − M(q_prev) q̇_prev, shape (N, p)."""
        return self.momentum(q, dq) - self.momentum(q_prev, dq_prev)

    def Y4(self, q: Array, dq: Array) -> Array:
        """Y4(q, q̇) of eq. (24), shape (N, p)."""
        return self.step_rows(q, dq, dq, self._zero)[2]

    def momentum_y4_batch(self, q: Array, dq: Array, u: Array | None = None) -> tuple[Array, Array]:
        """(M(q_k) u_k, Y4(q_k, q̇_k)) for every sample, each (n, N, p) (u = q̇ by default);
        the vectorized twin of the controller's momentum and Y4 (direct plan)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.n)
        dq = np.ascontiguousarray(dq, dtype=float).reshape(-1, self.n)
        u = dq if u is None else np.ascontiguousarray(u, dtype=float).reshape(-1, self.n)
        mom, Y4 = (np.empty((q.shape[0], self.n, self.p)) for _ in range(2))
        configs = self.robot.configs(q)
        ev, count = self.direct_evals, 2 * self.n + 2
        V, A = ev.V[:count], ev.A[:count]
        for k in range(q.shape[0]):
            s = _k.direct_inputs(dq[k], u[k], self._zero, self._zero, V, A)
            ev.run(configs[k], count)
            _k.direct_momentum_y4(ev.ptrs, self.n, self.P_in, self.P_g, dq[k], s, mom[k], Y4[k])
        return mom, Y4

    def Y1_batch(self, q: Array, dq: Array, ddq: Array) -> Array:
        """Y1 of many samples, each input (n, N); returns (n, N, p)."""
        q, dq, ddq = (np.asarray(x, dtype=float).reshape(-1, self.n) for x in (q, dq, ddq))
        return np.stack([self.Y1(q[k], dq[k], ddq[k]) for k in range(q.shape[0])])

    def pinocchio_regressor(self, q: Array, dq: Array, ddq: Array) -> Array:
        """Pinocchio's Y_π(q, q̇, q̈), (N, 10N) (this and below: straight from Pinocchio)."""
        c = self.robot.config(q)
        return np.array(pin.computeJointTorqueRegressor(self.model, self.data, c, dq, ddq))

    def rnea(self, q: Array, dq: Array, ddq: Array) -> Array:
        """Rigid-body inverse dynamics M q̈ + C q̇ + g (no friction) [N·m or N]."""
        return np.array(pin.rnea(self.model, self.data, self.robot.config(q), dq, ddq))

    def mass_matrix(self, q: Array) -> Array:
        """M(q), shape (N, N)."""
        M = pin.crba(self.model, self.data, self.robot.config(q))
        return np.triu(M) + np.triu(M, 1).T

    def friction(self, dq: Array) -> Array:
        """F_v q̇ + F_s sgn(q̇) from the URDF's ``<dynamics damping friction>``."""
        dq, m = np.asarray(dq, dtype=float), self.model
        return np.asarray(m.damping) * dq + np.asarray(m.friction) * coulomb_sign(dq)
