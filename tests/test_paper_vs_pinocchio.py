"""The hand-written model of rassor_pin.dynamics.paper (eqs 1–7) against Pinocchio's algorithms.

For the shipped URDF (Table 1) and for a variant with real link inertias; both have
q_offset = 0, so Pinocchio's URDF angles are the paper's angles.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rassor_pin.dynamics import paper

ATOL_DYNAMICS = 1e-10
"""Absolute tolerance on M [kg·m²], V_m [kg·m²/s], G, torques [N·m], q̈ [rad/s²] (all O(1–10)):
both sides are exact closed forms evaluated in float64."""

ATOL_SYMMETRY = 1e-14
"""Entries of M(q) [kg·m²] built by rnea column by column vs their transposes, vs the closed
form and vs crba's upper triangle (measured ≤ 3e-15 on both robots: rounding of O(1) sums)."""

H_FD = 1e-5
"""Time step of the central finite differences of crba along a trajectory [s]."""
ATOL_FD = 1e-8
"""Tolerance on Ṁ by central differences: truncation h²/6·|M'''| ≈ 1e-10 plus rounding
eps·|M|/h ≈ 1e-11 for these O(1) matrices and rates."""

N_TRAJECTORY = 20


@pytest.fixture(params=["robot", "inertia_robot"])
def exact_robot(request):
    """Robots whose Pinocchio dynamics match the paper's structure exactly."""
    r = request.getfixturevalue(request.param)
    assert np.all(r.q_offset == 0.0)
    assert r.paper is not None
    return r


def crba(r, q):
    """Pinocchio's joint-space inertia matrix, symmetrized from its upper triangle."""
    M = np.array(pin.crba(r.model, r.model.createData(), r.config(q)))
    return np.triu(M) + np.triu(M, 1).T


def friction(r, dq):
    return np.asarray(r.model.damping) * dq + np.asarray(r.model.friction) * np.sign(dq)


def trajectory(t: float):
    """A smooth test trajectory q(t) [rad] with its rate q̇(t) [rad/s]."""
    a = np.array([0.2, -0.4])
    b = np.array([0.6, 1.3])
    w = np.array([1.1, 2.3])
    c = np.array([0.25, 0.7])
    q = a + b * np.cos(w * t) + c * np.sin(2 * w * t)
    dq = -b * w * np.sin(w * t) + 2 * c * w * np.cos(2 * w * t)
    return q, dq


def test_inertia_matrix_vs_crba(exact_robot, states):
    th = exact_robot.paper.theta
    for q, _, _ in states:
        np.testing.assert_allclose(
            paper.inertia_matrix(th, q),
            crba(exact_robot, q),
            rtol=0,
            atol=ATOL_DYNAMICS,
            err_msg=f"M(q) vs pin.crba: {q=}",
        )


def test_coriolis_matrix_vs_pinocchio(exact_robot, states):
    th = exact_robot.paper.theta
    data = exact_robot.model.createData()
    for q, dq, _ in states:
        C = np.array(pin.computeCoriolisMatrix(exact_robot.model, data, q, dq))
        np.testing.assert_allclose(
            paper.coriolis_matrix(th, q, dq),
            C,
            rtol=0,
            atol=ATOL_DYNAMICS,
            err_msg=f"V_m(q, q̇) vs pin.computeCoriolisMatrix: {q=} {dq=}",
        )


def test_gravity_vs_pinocchio(exact_robot, states):
    th = exact_robot.paper.theta
    data = exact_robot.model.createData()
    for q, _, _ in states:
        np.testing.assert_allclose(
            paper.gravity_vector(th, q),
            np.array(pin.computeGeneralizedGravity(exact_robot.model, data, q)),
            rtol=0,
            atol=ATOL_DYNAMICS,
            err_msg=f"G(q) vs pin.computeGeneralizedGravity: {q=}",
        )


def test_Y1_theta_vs_rnea_plus_friction(exact_robot, states):
    th = exact_robot.paper.theta
    data = exact_robot.model.createData()
    for q, dq, ddq in states:
        tau = np.array(pin.rnea(exact_robot.model, data, q, dq, ddq)) + friction(exact_robot, dq)
        np.testing.assert_allclose(
            paper.Y1(q, dq, ddq) @ th,
            tau,
            rtol=0,
            atol=ATOL_DYNAMICS,
            err_msg=f"Y1 θ vs rnea + friction: {q=} {dq=} {ddq=}",
        )


def test_eq1_terms_sum_to_rnea(exact_robot, states):
    """Eq. (1) assembled from paper.py's M, V_m, G, F_v, F_s equals rnea + friction."""
    th = exact_robot.paper.theta
    data = exact_robot.model.createData()
    for q, dq, ddq in states:
        lhs = (
            paper.inertia_matrix(th, q) @ ddq
            + paper.coriolis_matrix(th, q, dq) @ dq
            + paper.gravity_vector(th, q)
            + paper.viscous_friction(th) @ dq
            + paper.static_friction(th, dq)
        )
        tau = np.array(pin.rnea(exact_robot.model, data, q, dq, ddq)) + friction(exact_robot, dq)
        np.testing.assert_allclose(
            lhs, tau, rtol=0, atol=ATOL_DYNAMICS, err_msg=f"eq. (1): {q=} {dq=} {ddq=}"
        )


def test_forward_dynamics_vs_aba(exact_robot, states, rng):
    th = exact_robot.paper.theta
    data = exact_robot.model.createData()
    for q, dq, _ in states:
        tau = rng.uniform(-10, 10, 2)
        ddq_pin = np.array(pin.aba(exact_robot.model, data, q, dq, tau - friction(exact_robot, dq)))
        np.testing.assert_allclose(
            paper.forward_dynamics(th, q, dq, tau),
            ddq_pin,
            rtol=0,
            atol=ATOL_DYNAMICS,
            err_msg=f"forward dynamics vs pin.aba: {q=} {dq=} {tau=}",
        )


def inertia_from_rnea(r, q):
    """M(q) column by column, M e_j = rnea(q, 0, e_j) − rnea(q, 0, 0): every entry computed,
    no triangle copied onto the other, so its symmetry is a property and not a construction."""
    data = r.model.createData()
    qp = r.config(q)
    zero = np.zeros(r.model.nv)
    g = np.array(pin.rnea(r.model, data, qp, zero, zero))
    return np.column_stack([np.array(pin.rnea(r.model, data, qp, zero, e)) - g for e in np.eye(2)])


def test_property2_inertia_symmetric_positive_definite(exact_robot, states, rng):
    th = exact_robot.paper.theta
    # Closed-form bounds of eq. (8) over all q: eigenvalues of M(q) for cos q2 in [-1, 1].
    grid = [paper.inertia_matrix(th, np.array([0.0, q2])) for q2 in np.linspace(0, np.pi, 721)]
    lam_min = min(np.linalg.eigvalsh(M)[0] for M in grid)
    lam_max = max(np.linalg.eigvalsh(M)[-1] for M in grid)
    assert lam_min > 0, f"M(q) not positive definite for θ={th}"
    for q, _, _ in states:
        M_ref = inertia_from_rnea(exact_robot, q)
        np.testing.assert_allclose(
            M_ref, M_ref.T, rtol=0, atol=ATOL_SYMMETRY, err_msg=f"rnea M(q) not symmetric: {q=}"
        )
        M_paper = paper.inertia_matrix(th, q)
        np.testing.assert_allclose(
            M_paper, M_ref, rtol=0, atol=ATOL_SYMMETRY, err_msg=f"paper M(q) vs rnea: {q=}"
        )
        M_crba = np.array(
            pin.crba(exact_robot.model, exact_robot.model.createData(), exact_robot.config(q))
        )
        np.testing.assert_allclose(
            np.triu(M_crba), np.triu(M_ref), rtol=0, atol=ATOL_SYMMETRY, err_msg=f"crba: {q=}"
        )
        for M, who in ((M_paper, "paper"), (M_ref, "rnea")):
            # eigvals reads the whole matrix (eigvalsh would read one triangle only)
            eig = np.linalg.eigvals(M)
            assert np.all(np.abs(eig.imag) <= ATOL_SYMMETRY), f"{who}: {q=} {eig=}"
            assert np.all(eig.real > 0), f"{who} M(q) not positive definite: {q=} {eig=}"
            assert lam_min - ATOL_SYMMETRY <= eig.real.min(), f"eq. (8): {who} {q=} {eig=}"
            assert eig.real.max() <= lam_max + ATOL_SYMMETRY, f"eq. (8): {who} {q=} {eig=}"
            xi = rng.normal(size=2)
            quad = xi @ M @ xi
            assert (
                (lam_min - ATOL_SYMMETRY) * (xi @ xi)
                <= quad
                <= (lam_max + ATOL_SYMMETRY) * (xi @ xi)
            ), f"eq. (8) bounds violated: {who} {q=} {xi=} {quad=} {lam_min=} {lam_max=}"


def test_property3_skew_symmetry_along_trajectory(exact_robot, rng):
    th = exact_robot.paper.theta
    data = exact_robot.model.createData()
    for t in np.linspace(0.0, 5.0, N_TRAJECTORY):
        q, dq = trajectory(t)
        Mdot_fd = (
            crba(exact_robot, trajectory(t + H_FD)[0]) - crba(exact_robot, trajectory(t - H_FD)[0])
        ) / (2 * H_FD)
        np.testing.assert_allclose(
            paper.inertia_matrix_dot(th, q, dq),
            Mdot_fd,
            rtol=0,
            atol=ATOL_FD,
            err_msg=f"paper.inertia_matrix_dot vs finite differences of crba: {t=} {q=} {dq=}",
        )
        C_pin = np.array(pin.computeCoriolisMatrix(exact_robot.model, data, q, dq))
        for V, who in ((paper.coriolis_matrix(th, q, dq), "paper V_m"), (C_pin, "pin C")):
            S = 0.5 * Mdot_fd - V
            np.testing.assert_allclose(
                S + S.T, 0.0, atol=ATOL_FD, err_msg=f"½Ṁ − {who} not skew: {t=} {q=} {dq=}"
            )
            for _ in range(3):
                x = rng.normal(size=2)
                assert abs(x @ S @ x) <= ATOL_FD * (x @ x), (
                    f"xᵀ(½Ṁ − {who})x = {x @ S @ x:.3g} ≠ 0: {t=} {q=} {dq=} {x=}"
                )
