"""The ICL regressors of any robot, in its parameter columns, from Pinocchio's regressor.

Pinocchio gives τ = Y_π(q, q̇, q̈) π (10 parameters per body). With a
:class:`~rassor_pin.dynamics.parameterization.Parameterization` (the paper's θ, or base
parameters) every regressor here is a combination of Y_π at a few (q̇, q̈), none from the
hand-written :mod:`rassor_pin.dynamics.paper` (the tests' reference):

* g(q) = Y(q, 0, 0) (gravity columns), M(q) a = Y(q, 0, a) − Y(q, 0, 0), and the Coriolis
  form c(v) = C(q, v) v = Y(q, v, 0) − Y(q, 0, 0) (inertial columns).
* C(q, x) y is symmetric bilinear in (x, y) (Christoffel form), so by polarization
  C(q, x) y = ¼ [c(x + y) − c(x − y)], and for the basis C(q; e_j, e_k) =
  ½ [c(e_j + e_k) − c(e_j) − c(e_k)].

Then (e = q_d − q, a = q̈_d + α ė, y = q̇_d + α e):

* Y1(q, q̇, q̈) (eq. 7) = M q̈ + C(q̇, q̇) + g + F(q̇);
* Y2 (eq. 14, the controller's) = M a + C(q̇, y) + g + F(q̇);
* the momentum M(q) q̇ (both halves of Y3, eq. 23);
* Y4 (eq. 24) = −Ṁ q̇ + C q̇ + g + F = −C(q, q̇)ᵀ q̇ + g + F (Property 3: Ṁ = C + Cᵀ), with
  (Cᵀ v)_i = vᵀ C(q, e_i) v.

Two evaluation plans (:mod:`rassor_pin.dynamics._regressor_kernels`), the fewer calls for N:

* ``polar`` (N ≤ 3): 1 + N + N(N+1)/2 calls at fixed inputs: g, M's columns, C(e_j, e_k);
  six for the paper's arm, the fewest from which Y2, M q̇ and Y4 all follow for a general
  two-joint model.
* ``direct`` (N ≥ 4): 2N + 4 calls at inputs built from the state: g, M q̇,
  c(q̇ ± s e_i) = ±2 s·2 C(e_i, q̇) + … (s = max|q̇|), and Y2's M a + C(q̇, y) from
  Y((q̇ + y)/2, a) − Y((q̇ − y)/2, 0). The offline batches use its first 2N + 2.

Each evaluation has its own Pinocchio ``Data``; the kernels read the regressors where Pinocchio
wrote them. One :class:`Regressor` per thread.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .. import _jit
from ..model.robot import RobotModel
from ..params import coulomb_sign
from . import _regressor_kernels as _k
from .parameterization import Parameterization, default_parameterization

__all__ = ["PLANS", "Evaluations", "Regressor"]

PLANS = ("polar", "direct")
"""The evaluation plans, see the module doc."""
POLAR_MAX_JOINTS = 3
"""Largest N for which the polar plan needs no more calls than the direct one."""


class Evaluations:
    """Pinocchio regressor evaluations at inputs (V[k], A[k]) with one ``Data`` each.

    Attributes:
        V, A: Inputs q̇, q̈ of each evaluation, shape (K, N) (rows are views given to
            Pinocchio: write into them, never rebind).
        ptrs: Address of each ``Data``'s regressor, int64 (K,), for the kernels.
    """

    def __init__(self, model: pin.Model, V: np.ndarray, A: np.ndarray) -> None:
        self.model = model
        self.V = np.ascontiguousarray(V, dtype=float)
        self.A = np.ascontiguousarray(A, dtype=float)
        self.datas = [model.createData() for _ in range(self.V.shape[0])]
        self._views = [d.jointTorqueRegressor for d in self.datas]  # keep alive
        self.ptrs = np.array(
            [v.__array_interface__["data"][0] for v in self._views], dtype=np.int64
        )
        self._items = [(d, self.V[k], self.A[k]) for k, d in enumerate(self.datas)]
        self.f = pin.computeJointTorqueRegressor

    def __len__(self) -> int:
        return len(self.datas)

    def run(self, config: np.ndarray) -> None:
        """Evaluate every one at Pinocchio configuration ``config``."""
        f, m = self.f, self.model
        for d, v, a in self._items:
            f(m, d, config, v, a)

    def run_first(self, config: np.ndarray, count: int) -> None:
        """Evaluate the first ``count`` at ``config``."""
        f, m = self.f, self.model
        for d, v, a in self._items[:count]:
            f(m, d, config, v, a)

    def regressor(self, k: int) -> np.ndarray:
        """Evaluation k's Y_π (N, 10N), a copy."""
        return np.array(self._views[k])


class Regressor:
    """Y1, Y2, the momentum regressor and Y4 of a robot in a parameterization's columns.

    Args:
        robot: The robot.
        parameterization: Its columns (default: the paper's θ for a robot of the paper's
            structure, else base parameters).
        plan: ``"polar"`` or ``"direct"`` (default: polar for N ≤ 3).

    Attributes:
        n: Joints N. p: Parameters. r: Rigid parameters.
        G, Mc, Cb: The polar plan's blocks after :meth:`polar` (g (N, r), M's columns
            (N, N, r), C(e_j, e_k) (N, N, N, r)).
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
        self.model = robot.model
        self.data = robot.model.createData()
        self.polar_evals = Evaluations(self.model, *_k.polar_inputs(n))
        self.direct_evals = Evaluations(self.model, np.zeros((2 * n + 4, n)), np.zeros((2 * n + 4, n)))
        self.config = np.zeros(robot.model.nq)
        """The last Pinocchio configuration evaluated (a persistent array)."""
        self.G, self.Mc, self.Cb = np.zeros((n, r)), np.zeros((n, n, r)), np.zeros((n, n, n, r))
        self._zero = np.zeros(n)

    @property
    def n_calls(self) -> int:
        """Pinocchio calls of one control step under this plan."""
        return len(self.polar_evals) if self.plan == "polar" else len(self.direct_evals)

    # --- the blocks -------------------------------------------------------------------------

    def polar(self, q: np.ndarray) -> None:
        """The polar plan's blocks :attr:`G`, :attr:`Mc`, :attr:`Cb` at q [rad or m]."""
        self.robot.config(q, self.config)
        self.polar_evals.run(self.config)
        _k.polar_blocks(self.polar_evals.ptrs, self.n, self.P_in, self.P_g, self.G, self.Mc, self.Cb)

    def blocks_rows(
        self, a: np.ndarray, x: np.ndarray, y: np.ndarray, dq: np.ndarray, full: bool = True
    ) -> np.ndarray:
        """M a + C(q; x, y) (+ g + F(q̇) if ``full``) from the blocks of the last
        :meth:`polar` call, shape (N, p)."""
        out = np.empty((self.n, self.p))
        args = (np.ascontiguousarray(v, dtype=float) for v in (a, x, y, dq))
        _k.polar_rows(self.G, self.Mc, self.Cb, *args, full, out)
        return out

    def blocks_y4(self, dq: np.ndarray) -> np.ndarray:
        """Y4(q, q̇) from the blocks of the last :meth:`polar` call, shape (N, p)."""
        out = np.empty((self.n, self.p))
        _k.polar_y4(self.G, self.Cb, np.ascontiguousarray(dq, dtype=float), out)
        return out

    def _direct(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray, y: np.ndarray, a: np.ndarray, count: int) -> float:
        ev = self.direct_evals
        s = _k.direct_inputs(dq, u, y, a, ev.V[:count], ev.A[:count])
        self.robot.config(q, self.config)
        ev.run_first(self.config, count)
        return float(s)

    # --- one sample (allocating; the controller has its own fused step) ----------------------

    def step_rows(
        self, q: np.ndarray, dq: np.ndarray, y: np.ndarray, a: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M a + C(q̇, y) + g + F(q̇), M q̇, Y4(q, q̇)), each (N, p), under this plan."""
        q, dq, y, a = (np.ascontiguousarray(x, dtype=float) for x in (q, dq, y, a))
        Y2, mom, Y4 = (np.empty((self.n, self.p)) for _ in range(3))
        if self.plan == "polar":
            self.polar(q)
            _k.polar_rows(self.G, self.Mc, self.Cb, a, dq, y, dq, True, Y2)
            _k.polar_rows(self.G, self.Mc, self.Cb, dq, self._zero, self._zero, dq, False, mom)
            _k.polar_y4(self.G, self.Cb, dq, Y4)
        else:
            ev = self.direct_evals
            s = self._direct(q, dq, dq, y, a, len(ev))
            _k.direct_momentum_y4(ev.ptrs, self.n, self.P_in, self.P_g, dq, s, mom, Y4)
            _k.direct_y2(ev.ptrs, self.n, self.P_in, self.P_g, dq, Y2)
        return Y2, mom, Y4

    def Y1(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Y1(q, q̇, q̈) of eq. (7): τ = Y1 θ, shape (N, p)."""
        return self.step_rows(q, dq, dq, ddq)[0]

    def Y2(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        qd: np.ndarray,
        dqd: np.ndarray,
        ddqd: np.ndarray,
        alpha: float,
    ) -> np.ndarray:
        """Y2 of eq. (14) with e = q_d − q, ė = q̇_d − q̇; shape (N, p)."""
        q, dq, qd, dqd, ddqd = (np.asarray(x, dtype=float) for x in (q, dq, qd, dqd, ddqd))
        return self.step_rows(q, dq, dqd + alpha * (qd - q), ddqd + alpha * (dqd - dq))[0]

    def momentum(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Regressor of M(q) q̇ (friction columns 0), shape (N, p)."""
        return self.step_rows(q, dq, dq, self._zero)[1]

    def Y3(
        self, q: np.ndarray, dq: np.ndarray, q_prev: np.ndarray, dq_prev: np.ndarray
    ) -> np.ndarray:
        """Y3 of eq. (23): M(q) q̇ − M(q_prev) q̇_prev, shape (N, p)."""
        return self.momentum(q, dq) - self.momentum(q_prev, dq_prev)

    def Y4(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Y4(q, q̇) of eq. (24), shape (N, p)."""
        return self.step_rows(q, dq, dq, self._zero)[2]

    # --- many samples (offline) ---------------------------------------------------------------

    def momentum_y4_batch(
        self, q: np.ndarray, dq: np.ndarray, u: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(M(q_k) u_k, Y4(q_k, q̇_k)) for every sample, each (n, N, p) (u = q̇ by default);
        the vectorized twin of the controller's momentum and Y4 (direct plan)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.n)
        dq = np.ascontiguousarray(dq, dtype=float).reshape(-1, self.n)
        u = dq if u is None else np.ascontiguousarray(u, dtype=float).reshape(-1, self.n)
        m = q.shape[0]
        mom = np.empty((m, self.n, self.p))
        Y4 = np.empty((m, self.n, self.p))
        configs = self.robot.configs(q)
        ev, count = self.direct_evals, 2 * self.n + 2
        V, A = ev.V[:count], ev.A[:count]
        for k in range(m):
            s = _k.direct_inputs(dq[k], u[k], self._zero, self._zero, V, A)
            ev.run_first(configs[k], count)
            _k.direct_momentum_y4(ev.ptrs, self.n, self.P_in, self.P_g, dq[k], s, mom[k], Y4[k])
        return mom, Y4

    def Y1_batch(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Y1 of many samples, each input (n, N); returns (n, N, p)."""
        q, dq, ddq = (np.asarray(x, dtype=float).reshape(-1, self.n) for x in (q, dq, ddq))
        return np.stack([self.Y1(q[k], dq[k], ddq[k]) for k in range(q.shape[0])])

    # --- dynamics straight from Pinocchio (the plant's and the tests') -------------------------

    def pinocchio_regressor(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Pinocchio's Y_π(q, q̇, q̈), shape (N, 10N)."""
        c = self.robot.config(q)
        return np.array(pin.computeJointTorqueRegressor(self.model, self.data, c, dq, ddq))

    def rnea(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Rigid-body inverse dynamics M q̈ + C q̇ + g (no friction) [N·m or N]."""
        return np.array(pin.rnea(self.model, self.data, self.robot.config(q), dq, ddq))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), shape (N, N)."""
        M = pin.crba(self.model, self.data, self.robot.config(q))
        return np.triu(M) + np.triu(M, 1).T

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """F_v q̇ + F_s sgn(q̇) from the URDF's ``<dynamics damping friction>``."""
        dq = np.asarray(dq, dtype=float)
        return np.asarray(self.model.damping) * dq + np.asarray(self.model.friction) * coulomb_sign(
            dq
        )
