"""rassor_pin.dynamics.regressor (from Pinocchio's joint-torque regressor) against
rassor_pin.dynamics.paper.

Three robots: the shipped URDF, a yourdfpy variant with real inertias, a motor link and other
sizes/friction, and example-robot-data's double pendulum (q_offset = (π/2, 0), g = 9.81).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rassor_pin.dynamics import paper
from rassor_pin.dynamics.regressor import BASIS_INPUTS, Regressor

ATOL_REGRESSOR = 1e-10
"""Regressor (Pinocchio-derived) vs regressor (hand-written): entries are O(1–25) with
|q̇| ≤ 3, |q̈| ≤ 5; both are float64 evaluations of the same closed forms."""

ATOL_TORQUE = 1e-10
"""Y θ vs Pinocchio's rnea/crba/Coriolis/gravity [N·m] for robots that fit the paper exactly."""

# The double pendulum's centres of mass sit a little off the line between the joint axes
# (its URDF: link1 y = 2.1727e-06 m, link2 y = 1.9371e-10 m; 6e-5 rad and 2e-9 rad), within
# the loader's TOL_ANGLE. Pinocchio then has a gravity torque g·m·y·sin(·) that the paper's
# 9-parameter structure cannot express, at most g·Σ m_i |y_i| [N·m]; inertial cross terms
# of link2's 2e-10 m are ~1e-10 smaller still.
DP_OFF_LINE_FIRST_MOMENT = 0.26703 * 2.1727e-06 + 0.33238 * 1.9371e-10
"""Σ m_i |y_i| of the double pendulum's two links, from its URDF [kg·m]."""
ATOL_DP_TORQUE = 1.05 * 9.81 * DP_OFF_LINE_FIRST_MOMENT
"""Y1 θ vs rnea + friction for the double pendulum [N·m] (≈ 6e-6, ~1e-5 of its G1 = 0.42)."""

H_QUAD = 1e-3
"""Step of the composite Simpson rule for the integral identity of eq. (22) [s]."""
ATOL_QUAD = 1e-8
"""Simpson error h⁴/180·|Y1''''|·Δt ≈ 1e-14 plus rounding; O(1) entries."""

ROBOTS = ["robot", "inertia_robot", "double_pendulum"]
EXACT_ROBOTS = ["robot", "inertia_robot"]


@pytest.fixture(params=ROBOTS)
def any_robot(request):
    return request.getfixturevalue(request.param)


@pytest.fixture(params=EXACT_ROBOTS)
def exact_robot(request):
    return request.getfixturevalue(request.param)


def close(actual, expected, atol, msg):
    np.testing.assert_allclose(actual, expected, rtol=0, atol=atol, err_msg=msg)


def desired(rng):
    """Random desired (q_d, q̇_d, q̈_d) and gain α > 0."""
    return (
        rng.uniform(-np.pi, np.pi, 2),
        rng.uniform(-3, 3, 2),
        rng.uniform(-5, 5, 2),
        float(rng.uniform(0.1, 10.0)),
    )


# --- Regressor == paper ---------------------------------------------------------------------


def test_Y1_matches_paper(any_robot, states):
    reg = Regressor(any_robot)
    for q, dq, ddq in states:
        close(reg.Y1(q, dq, ddq), paper.Y1(q, dq, ddq), ATOL_REGRESSOR, f"Y1: {q=} {dq=} {ddq=}")


def test_Y2_matches_paper(any_robot, states, rng):
    reg = Regressor(any_robot)
    for q, dq, _ in states:
        qd, dqd, ddqd, alpha = desired(rng)
        close(
            reg.Y2(q, dq, qd, dqd, ddqd, alpha),
            paper.Y2(q, dq, qd, dqd, ddqd, alpha),
            ATOL_REGRESSOR,
            f"Y2: {q=} {dq=} {qd=} {dqd=} {ddqd=} {alpha=}",
        )


def test_Y3_matches_paper(any_robot, states, rng):
    reg = Regressor(any_robot)
    for q, dq, _ in states:
        q_prev, dq_prev = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        close(
            reg.Y3(q, dq, q_prev, dq_prev),
            paper.Y3(q, dq, q_prev, dq_prev),
            ATOL_REGRESSOR,
            f"Y3: {q=} {dq=} {q_prev=} {dq_prev=}",
        )


def test_Y4_matches_paper(any_robot, states):
    reg = Regressor(any_robot)
    for q, dq, _ in states:
        close(reg.Y4(q, dq), paper.Y4(q, dq), ATOL_REGRESSOR, f"Y4: {q=} {dq=}")


def test_momentum_matches_paper(any_robot, states):
    reg = Regressor(any_robot)
    for q, dq, _ in states:
        close(
            reg.momentum(q, dq),
            paper.momentum_regressor(q, dq),
            ATOL_REGRESSOR,
            f"momentum: {q=} {dq=}",
        )


def test_basis_reuse_equals_wrappers(any_robot, states, rng):
    """One basis per q serves every regressor; identical to the one-call wrappers."""
    reg = Regressor(any_robot)
    for q, dq, ddq in states:
        qd, dqd, ddqd, alpha = desired(rng)
        b = reg.basis(q)
        np.testing.assert_array_equal(b.q, q, err_msg=f"{q=}")
        np.testing.assert_array_equal(b.Y1(dq, ddq), reg.Y1(q, dq, ddq), err_msg=f"Y1 {q=}")
        np.testing.assert_array_equal(
            b.Y2(dq, qd, dqd, ddqd, alpha),
            reg.Y2(q, dq, qd, dqd, ddqd, alpha),
            err_msg=f"Y2 {q=} {alpha=}",
        )
        np.testing.assert_array_equal(b.Y4(dq), reg.Y4(q, dq), err_msg=f"Y4 {q=}")
        np.testing.assert_array_equal(b.momentum(dq), reg.momentum(q, dq), err_msg=f"Mq̇ {q=}")


def test_friction_matches_paper(any_robot, states):
    reg = Regressor(any_robot)
    th = any_robot.theta
    for _, dq, _ in states:
        close(
            reg.friction(dq),
            paper.viscous_friction(th) @ dq + paper.static_friction(th, dq),
            ATOL_TORQUE,
            f"friction: {dq=}",
        )
    # sgn(0) = 0: a joint at rest feels no Coulomb torque.
    np.testing.assert_array_equal(reg.friction(np.zeros(2)), np.zeros(2))


def test_rnea_and_pinocchio_regressor(any_robot, states):
    """Regressor.rnea is pin.rnea in URDF angles; Y_π π reproduces it (Pinocchio identity)."""
    reg = Regressor(any_robot)
    data = any_robot.create_data()
    for q, dq, ddq in states:
        tau = np.array(pin.rnea(any_robot.model, data, any_robot.to_pinocchio(q), dq, ddq))
        np.testing.assert_array_equal(reg.rnea(q, dq, ddq), tau, err_msg=f"rnea: {q=}")
        close(
            reg.pinocchio_regressor(q, dq, ddq) @ any_robot.pi,
            tau,
            ATOL_TORQUE,
            f"Y_π π vs rnea: {q=} {dq=} {ddq=}",
        )


# --- Y θ == Pinocchio's dynamics -------------------------------------------------------------


def pin_terms(r, q, dq):
    """Pinocchio's M (symmetrized), C, G and friction at paper angles q."""
    data = r.create_data()
    qp = r.to_pinocchio(q)
    M = np.array(pin.crba(r.model, data, qp))
    M = np.triu(M) + np.triu(M, 1).T
    C = np.array(pin.computeCoriolisMatrix(r.model, data, qp, dq))
    G = np.array(pin.computeGeneralizedGravity(r.model, data, qp))
    F = np.asarray(r.model.damping) * dq + np.asarray(r.model.friction) * np.sign(dq)
    return M, C, G, F


def test_Y1_theta_is_rnea_plus_friction(exact_robot, states):
    reg = Regressor(exact_robot)
    th = exact_robot.theta
    for q, dq, ddq in states:
        close(
            reg.Y1(q, dq, ddq) @ th,
            reg.rnea(q, dq, ddq) + reg.friction(dq),
            ATOL_TORQUE,
            f"Y1 θ vs rnea + friction: {q=} {dq=} {ddq=}",
        )


def test_double_pendulum_torque_identity(double_pendulum, states):
    """Holds only to ATOL_DP_TORQUE: the off-line centres of mass (see the constant's note)."""
    reg = Regressor(double_pendulum)
    th = double_pendulum.theta
    worst = 0.0
    for q, dq, ddq in states:
        err = reg.Y1(q, dq, ddq) @ th - (reg.rnea(q, dq, ddq) + reg.friction(dq))
        assert np.abs(err).max() <= ATOL_DP_TORQUE, (
            f"double pendulum Y1 θ vs rnea: {err=} > {ATOL_DP_TORQUE=}: {q=} {dq=} {ddq=}"
        )
        worst = max(worst, float(np.abs(err).max()))
    # The deviation is real (not a regressor bug hidden by a loose tolerance elsewhere).
    assert worst > 1e3 * ATOL_TORQUE, f"expected the off-line CoM to show: {worst=}"


def test_Y2_theta_vs_pinocchio(exact_robot, states, rng):
    reg = Regressor(exact_robot)
    th = exact_robot.theta
    for q, dq, _ in states:
        qd, dqd, ddqd, alpha = desired(rng)
        e, de = qd - q, dqd - dq
        M, C, G, F = pin_terms(exact_robot, q, dq)
        expected = M @ (ddqd + alpha * de) + C @ (dqd + alpha * e) + G + F  # eq. (14)
        close(
            reg.Y2(q, dq, qd, dqd, ddqd, alpha) @ th,
            expected,
            ATOL_TORQUE,
            f"Y2 θ vs eq. (14) from Pinocchio: {q=} {dq=} {qd=} {dqd=} {ddqd=} {alpha=}",
        )


def test_Y3_theta_vs_crba(exact_robot, states, rng):
    reg = Regressor(exact_robot)
    th = exact_robot.theta
    for q, dq, _ in states:
        q_prev, dq_prev = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        M, *_ = pin_terms(exact_robot, q, dq)
        M_prev, *_ = pin_terms(exact_robot, q_prev, dq_prev)
        close(
            reg.Y3(q, dq, q_prev, dq_prev) @ th,
            M @ dq - M_prev @ dq_prev,  # eq. (23)
            ATOL_TORQUE,
            f"Y3 θ vs crba: {q=} {dq=} {q_prev=} {dq_prev=}",
        )


def test_Y4_theta_vs_pinocchio(exact_robot, states):
    reg = Regressor(exact_robot)
    th = exact_robot.theta
    for q, dq, _ in states:
        _, C, G, F = pin_terms(exact_robot, q, dq)
        Mdot = C + C.T  # Property 3 for Pinocchio's Christoffel C (checked by FD elsewhere)
        close(
            reg.Y4(q, dq) @ th,
            -Mdot @ dq + C @ dq + G + F,  # eq. (24)
            ATOL_TORQUE,
            f"Y4 θ vs eq. (24) from Pinocchio: {q=} {dq=}",
        )


def _trajectory(t):
    """q(t), q̇(t), q̈(t) of a smooth test trajectory."""
    a, b, w = np.array([0.3, -0.5]), np.array([0.8, 1.6]), np.array([1.3, 2.1])
    return a + b * np.sin(w * t), b * w * np.cos(w * t), -b * w * w * np.sin(w * t)


def test_eq22_integral_identity(any_robot):
    """∫ Y1 dσ over [t − Δt, t] = Y3 + ∫ Y4 dσ (eq. 22), with a composite Simpson rule."""
    reg = Regressor(any_robot)
    t0, t1 = 0.4, 1.4
    ts = np.linspace(t0, t1, round((t1 - t0) / H_QUAD) + 1)
    wts = np.ones(ts.size)
    wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
    wts *= (ts[1] - ts[0]) / 3.0
    int_Y1 = np.zeros((2, 9))
    int_Y4 = np.zeros((2, 9))
    for t, wt in zip(ts, wts, strict=True):
        q, dq, ddq = _trajectory(t)
        b = reg.basis(q)
        int_Y1 += wt * b.Y1(dq, ddq)
        int_Y4 += wt * b.Y4(dq)
    q1, dq1, _ = _trajectory(t1)
    q0, dq0, _ = _trajectory(t0)
    close(int_Y1, reg.Y3(q1, dq1, q0, dq0) + int_Y4, ATOL_QUAD, f"eq. (22) on [{t0}, {t1}]")


def test_basis_is_the_dense_projection_to_the_bit(any_robot, states):
    """The kernels' sparse B gives exactly the blocks (Y_k − Y_0) B[:, :3] and Y_0 B[:, 3:]
    (same terms added in the same order, the zeros skipped)."""
    reg = Regressor(any_robot)
    B = np.asarray(any_robot.B, dtype=float)
    m, d = any_robot.model, any_robot.model.createData()
    for q, _, _ in states:
        Ys = [
            pin.computeJointTorqueRegressor(m, d, q - any_robot.q_offset, v, a)
            for v, a in BASIS_INPUTS
        ]
        b = reg.basis(q)
        for k in range(5):
            for i in range(2):
                for c in range(3):
                    dense = _dense_dot(Ys[k + 1][i], B[:, c]) - _dense_dot(Ys[0][i], B[:, c])
                    assert b.inertial[k, 3 * i + c] == dense, f"{q=} {k=} {i=} {c=}"
        for i in range(2):
            for c in range(2):
                assert b.gravity[i, c] == _dense_dot(Ys[0][i], B[:, 3 + c]), f"{q=} {i=} {c=}"


def _dense_dot(y: np.ndarray, col: np.ndarray) -> float:
    s = 0.0
    for a, bb in zip(y.tolist(), col.tolist(), strict=True):
        s += a * bb
    return s
