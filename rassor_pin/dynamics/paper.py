"""The paper's closed-form model, eqs 2–7, 14, 23, 24, hand-written in θ = [p1, p2, p3, G1, G2,
f_v1, f_v2, f_s1, f_s2] without Pinocchio: the tests' independent check of
:mod:`rassor_pin.dynamics.regressor` (nothing in the package computes with it). Angles [rad],
rates [rad/s], torques [N·m]. The regressors are written once, vectorized: ``batch_*`` take
(n, 2) arrays and return (n, 2, 9); ``Y1``, ``Y2``, ``Y4`` and ``momentum_regressor`` are their
one-sample views, (2,) in, (2, 9) out."""

from __future__ import annotations

import numpy as np

from ..params import coulomb_sign

__all__ = [
    "Y1",
    "Y2",
    "Y3",
    "Y4",
    "batch_Y1",
    "batch_Y4",
    "batch_momentum_regressor",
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
    d = -theta[2] * np.sin(q[1]) * dq[1]
    return np.array([[2 * d, d], [d, 0.0]])


def coriolis_matrix(theta: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """V_m(q, q̇) of eq. (3) [kg·m²/s], shape (2, 2)."""
    p3s2 = theta[2] * np.sin(q[1])
    return np.array([[-p3s2 * dq[1], -p3s2 * (dq[0] + dq[1])], [p3s2 * dq[0], 0.0]])


def gravity_vector(theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """G(q) of eq. (4) [N·m], shape (2,)."""
    c12 = np.cos(q[0] + q[1])
    return np.array([theta[3] * np.cos(q[0]) + theta[4] * c12, theta[4] * c12])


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


def _rows(*xs: np.ndarray) -> list[np.ndarray]:
    return [np.asarray(x, dtype=float).reshape(-1, 2) for x in xs]


def _gravity_friction(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """(n, 2, 9) with the G (eq. 4) and F_v q̇ + F_s (eqs 5–6) columns filled."""
    c12 = np.cos(q[:, 0] + q[:, 1])
    sg = coulomb_sign(dq)
    Y = np.zeros((q.shape[0], 2, 9))
    Y[:, 0, 3], Y[:, 0, 4], Y[:, 1, 4] = np.cos(q[:, 0]), c12, c12
    Y[:, 0, 5], Y[:, 1, 6] = dq[:, 0], dq[:, 1]
    Y[:, 0, 7], Y[:, 1, 8] = sg[:, 0], sg[:, 1]
    return Y


def _batch_Y2(q: np.ndarray, dq: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Regressor of M(q) a + V_m(q, q̇) v + G + F_v q̇ + F_s(q̇), (n, 2) each → (n, 2, 9)."""
    q, dq, v, a = _rows(q, dq, v, a)
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    Y = _gravity_friction(q, dq)
    Y[:, 0, 0], Y[:, 0, 1] = a[:, 0], a[:, 1]
    Y[:, 0, 2] = c2 * (2 * a[:, 0] + a[:, 1]) - s2 * (
        dq[:, 1] * v[:, 0] + (dq[:, 0] + dq[:, 1]) * v[:, 1]
    )
    Y[:, 1, 1] = a[:, 0] + a[:, 1]
    Y[:, 1, 2] = c2 * a[:, 0] + s2 * dq[:, 0] * v[:, 0]
    return Y


def batch_Y1(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """Y1 of eq. (7) on n samples: Y1 θ = M q̈ + V_m q̇ + G + F_v q̇ + F_s; (n, 2) → (n, 2, 9)."""
    return _batch_Y2(q, dq, dq, ddq)


def Y1(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """:func:`batch_Y1` of one sample, shape (2, 9)."""
    return batch_Y1(q, dq, ddq)[0]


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
    e, de = np.asarray(qd) - q, np.asarray(dqd) - dq
    return _batch_Y2(q, dq, np.asarray(dqd) + alpha * e, np.asarray(ddqd) + alpha * de)[0]


def batch_momentum_regressor(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Regressor of the generalized momentum M(q) q̇ on n samples: (n, 2) → (n, 2, 9)."""
    q, dq = _rows(q, dq)
    c2 = np.cos(q[:, 1])
    Y = np.zeros((q.shape[0], 2, 9))
    Y[:, 0, 0], Y[:, 0, 1] = dq[:, 0], dq[:, 1]
    Y[:, 0, 2] = c2 * (2 * dq[:, 0] + dq[:, 1])
    Y[:, 1, 1] = dq[:, 0] + dq[:, 1]
    Y[:, 1, 2] = c2 * dq[:, 0]
    return Y


def momentum_regressor(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """:func:`batch_momentum_regressor` of one sample, shape (2, 9)."""
    return batch_momentum_regressor(q, dq)[0]


def Y3(q: np.ndarray, dq: np.ndarray, q_prev: np.ndarray, dq_prev: np.ndarray) -> np.ndarray:
    """Y3 of eq. (23): Y3 θ = M(q(t)) q̇(t) − M(q(t − Δt)) q̇(t − Δt); shape (2, 9)."""
    return momentum_regressor(q, dq) - momentum_regressor(q_prev, dq_prev)


def batch_Y4(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Y4 of eq. (24) on n samples: Y4 θ = −Ṁ q̇ + V_m q̇ + G + F_v q̇ + F_s, where by eqs (2)–(3)
    −Ṁ q̇ + V_m q̇ = [0, p3 sin(q2) q̇1 (q̇1 + q̇2)]; (n, 2) → (n, 2, 9)."""
    q, dq = _rows(q, dq)
    Y = _gravity_friction(q, dq)
    Y[:, 1, 2] = np.sin(q[:, 1]) * dq[:, 0] * (dq[:, 0] + dq[:, 1])
    return Y


def Y4(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """:func:`batch_Y4` of one sample, shape (2, 9)."""
    return batch_Y4(q, dq)[0]
