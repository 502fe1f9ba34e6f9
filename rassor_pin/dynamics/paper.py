"""The paper's closed-form model, eqs 2–7, 14, 23, 24, hand-written in θ = [p1, p2, p3, G1, G2,
f_v1, f_v2, f_s1, f_s2] without Pinocchio: the tests' independent check of
:mod:`rassor_pin.dynamics.regressor`. Angles [rad], rates [rad/s], torques [N·m]."""

from __future__ import annotations

import numpy as np

from ..params import coulomb_sign

__all__ = [
    "Y1",
    "Y2",
    "Y3",
    "Y4",
    "coriolis_matrix",
    "forward_dynamics",
    "gravity_vector",
    "inertia_matrix",
    "inertia_matrix_dot",
    "momentum_regressor",
    "static_friction",
    "viscous_friction",
]


def inertia_matrix(theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """M(q) of eq. (2) [kg·m²], shape (2, 2)."""
    p1, p2, p3 = theta[0], theta[1], theta[2]
    c2 = np.cos(q[1])
    return np.array([[p1 + 2 * p3 * c2, p2 + p3 * c2], [p2 + p3 * c2, p2]])


def inertia_matrix_dot(theta: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Ṁ(q, q̇) = dM/dt of eq. (2) [kg·m²/s], shape (2, 2)."""
    p3 = theta[2]
    d = -p3 * np.sin(q[1]) * dq[1]
    return np.array([[2 * d, d], [d, 0.0]])


def coriolis_matrix(theta: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """V_m(q, q̇) of eq. (3) [kg·m²/s], shape (2, 2)."""
    p3 = theta[2]
    s2 = np.sin(q[1])
    return np.array([[-p3 * s2 * dq[1], -p3 * s2 * (dq[0] + dq[1])], [p3 * s2 * dq[0], 0.0]])


def gravity_vector(theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """G(q) of eq. (4) [N·m], shape (2,)."""
    G1, G2 = theta[3], theta[4]
    c12 = np.cos(q[0] + q[1])
    return np.array([G1 * np.cos(q[0]) + G2 * c12, G2 * c12])


def viscous_friction(theta: np.ndarray) -> np.ndarray:
    """F_v of eq. (5) [N·m·s/rad], shape (2, 2)."""
    return np.diag([theta[5], theta[6]])


def static_friction(theta: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """F_s(q̇) of eq. (6) [N·m], shape (2,)."""
    return np.array([theta[7], theta[8]]) * coulomb_sign(np.asarray(dq))


def forward_dynamics(
    theta: np.ndarray, q: np.ndarray, dq: np.ndarray, tau: np.ndarray
) -> np.ndarray:
    """q̈ solving eq. (1) for the joint torques ``tau`` [N·m]; returns [rad/s²]."""
    rhs = (
        np.asarray(tau)
        - coriolis_matrix(theta, q, dq) @ dq
        - gravity_vector(theta, q)
        - viscous_friction(theta) @ dq
        - static_friction(theta, dq)
    )
    return np.linalg.solve(inertia_matrix(theta, q), rhs)


def _friction_columns(Y: np.ndarray, dq: np.ndarray) -> None:
    sg = coulomb_sign(np.asarray(dq))
    Y[0, 5], Y[1, 6] = dq[0], dq[1]
    Y[0, 7], Y[1, 8] = sg[0], sg[1]


def Y1(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """Y1(q, q̇, q̈) of eq. (7): Y1 θ = M q̈ + V_m q̇ + G + F_v q̇ + F_s; shape (2, 9)."""
    c1, c2, s2, c12 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1]), np.cos(q[0] + q[1])
    Y = np.zeros((2, 9))
    Y[0, 0] = ddq[0]
    Y[0, 1] = ddq[1]
    Y[0, 2] = c2 * (2 * ddq[0] + ddq[1]) - s2 * (2 * dq[0] * dq[1] + dq[1] ** 2)
    Y[0, 3] = c1
    Y[0, 4] = c12
    Y[1, 1] = ddq[0] + ddq[1]
    Y[1, 2] = c2 * ddq[0] + s2 * dq[0] ** 2
    Y[1, 4] = c12
    _friction_columns(Y, dq)
    return Y


def Y2(
    q: np.ndarray,
    dq: np.ndarray,
    qd: np.ndarray,
    dqd: np.ndarray,
    ddqd: np.ndarray,
    alpha: float,
) -> np.ndarray:
    """Y2 of eq. (14): Y2 θ = M(q̈_d + α ė) + V_m(q, q̇)(q̇_d + α e) + G + F_v q̇ + F_s(q̇),
    e = q_d − q (eq. 10), α the gain of eq. (11) [1/s]; shape (2, 9)."""
    e = np.asarray(qd) - q
    de = np.asarray(dqd) - dq
    a = np.asarray(ddqd) + alpha * de
    v = np.asarray(dqd) + alpha * e
    c1, c2, s2, c12 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1]), np.cos(q[0] + q[1])
    Y = np.zeros((2, 9))
    Y[0, 0] = a[0]
    Y[0, 1] = a[1]
    Y[0, 2] = c2 * (2 * a[0] + a[1]) - s2 * (dq[1] * v[0] + (dq[0] + dq[1]) * v[1])
    Y[0, 3] = c1
    Y[0, 4] = c12
    Y[1, 1] = a[0] + a[1]
    Y[1, 2] = c2 * a[0] + s2 * dq[0] * v[0]
    Y[1, 4] = c12
    _friction_columns(Y, dq)
    return Y


def momentum_regressor(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Regressor of the generalized momentum M(q) q̇; shape (2, 9)."""
    c2 = np.cos(q[1])
    Y = np.zeros((2, 9))
    Y[0, 0] = dq[0]
    Y[0, 1] = dq[1]
    Y[0, 2] = c2 * (2 * dq[0] + dq[1])
    Y[1, 1] = dq[0] + dq[1]
    Y[1, 2] = c2 * dq[0]
    return Y


def Y3(q: np.ndarray, dq: np.ndarray, q_prev: np.ndarray, dq_prev: np.ndarray) -> np.ndarray:
    """Y3 of eq. (23): Y3 θ = M(q(t)) q̇(t) − M(q(t − Δt)) q̇(t − Δt); shape (2, 9)."""
    return momentum_regressor(q, dq) - momentum_regressor(q_prev, dq_prev)


def Y4(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Y4 of eq. (24): Y4 θ = −Ṁ q̇ + V_m q̇ + G + F_v q̇ + F_s; shape (2, 9).

    With eqs (2)–(3), −Ṁ q̇ + V_m q̇ = [0, p3 sin(q2) q̇1 (q̇1 + q̇2)].
    """
    c1, s2, c12 = np.cos(q[0]), np.sin(q[1]), np.cos(q[0] + q[1])
    Y = np.zeros((2, 9))
    Y[0, 3] = c1
    Y[0, 4] = c12
    Y[1, 2] = s2 * dq[0] * (dq[0] + dq[1])
    Y[1, 4] = c12
    _friction_columns(Y, dq)
    return Y


# --- the same closed forms on n samples at once: (n, 2) in, (n, 2, 9) out -----------------------

__all__ += ["batch_Y1", "batch_Y4", "batch_momentum_regressor"]


def _batch_friction_columns(Y: np.ndarray, dq: np.ndarray) -> None:
    sg = coulomb_sign(dq)
    Y[:, 0, 5], Y[:, 1, 6] = dq[:, 0], dq[:, 1]
    Y[:, 0, 7], Y[:, 1, 8] = sg[:, 0], sg[:, 1]


def batch_momentum_regressor(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """:func:`momentum_regressor` on n samples: q [rad], q̇ [rad/s] (n, 2) → (n, 2, 9)."""
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    dq = np.asarray(dq, dtype=float).reshape(-1, 2)
    c2 = np.cos(q[:, 1])
    Y = np.zeros((q.shape[0], 2, 9))
    Y[:, 0, 0] = dq[:, 0]
    Y[:, 0, 1] = dq[:, 1]
    Y[:, 0, 2] = c2 * (2 * dq[:, 0] + dq[:, 1])
    Y[:, 1, 1] = dq[:, 0] + dq[:, 1]
    Y[:, 1, 2] = c2 * dq[:, 0]
    return Y


def batch_Y4(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """:func:`Y4` (eq. 24) on n samples: q [rad], q̇ [rad/s] (n, 2) → (n, 2, 9)."""
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    dq = np.asarray(dq, dtype=float).reshape(-1, 2)
    c12 = np.cos(q[:, 0] + q[:, 1])
    Y = np.zeros((q.shape[0], 2, 9))
    Y[:, 0, 3] = np.cos(q[:, 0])
    Y[:, 0, 4] = c12
    Y[:, 1, 2] = np.sin(q[:, 1]) * dq[:, 0] * (dq[:, 0] + dq[:, 1])
    Y[:, 1, 4] = c12
    _batch_friction_columns(Y, dq)
    return Y


def batch_Y1(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """:func:`Y1` (eq. 7) on n samples: q, q̇, q̈ (n, 2) → (n, 2, 9); Y1 θ is τ [N·m]."""
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    dq = np.asarray(dq, dtype=float).reshape(-1, 2)
    ddq = np.asarray(ddq, dtype=float).reshape(-1, 2)
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    c12 = np.cos(q[:, 0] + q[:, 1])
    Y = np.zeros((q.shape[0], 2, 9))
    Y[:, 0, 0] = ddq[:, 0]
    Y[:, 0, 1] = ddq[:, 1]
    Y[:, 0, 2] = c2 * (2 * ddq[:, 0] + ddq[:, 1]) - s2 * (2 * dq[:, 0] * dq[:, 1] + dq[:, 1] ** 2)
    Y[:, 0, 3] = np.cos(q[:, 0])
    Y[:, 0, 4] = c12
    Y[:, 1, 1] = ddq[:, 0] + ddq[:, 1]
    Y[:, 1, 2] = c2 * ddq[:, 0] + s2 * dq[:, 0] ** 2
    Y[:, 1, 4] = c12
    _batch_friction_columns(Y, dq)
    return Y
