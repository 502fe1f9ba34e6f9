"""The general regressors Y1, Y2, momentum, Y4 in base coordinates, against Pinocchio's own
dynamics (rnea, crba, computeCoriolisMatrix, computeGeneralizedGravity, kinetic energy), finite
differences for N = 3 and 4, and the paper's 2-joint route mapped through θ = T θ_b."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from random_robots import random_urdf

from rassor_pin.dynamics.base_params import base_parameters, load_urdf, random_states
from rassor_pin.dynamics.general import GeneralRegressor
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.model.loading import LUNAR_GRAVITY, load_model, urdf_path

TOL_EXACT = 1e-12
"""Relative error of an identity that holds to rounding (measured ≤ 2.2e-13)."""
TOL_FD = 1e-9
"""Relative error against central finite differences with h = 1e-5 (truncation h² ~ 1e-10,
rounding ε/h ~ 2e-11; measured ≤ 1.6e-10)."""
H_FD = 1e-5

ROBOTS = [
    ("chain3", (0, 1, 2), ()),
    ("chain4_prismatic", (0, 1, 2, 3), (2,)),
    ("tree4", (0, 1, 1, 3), ()),
]


def _robot(parents, prismatic, seed=11):
    return load_urdf(urdf_string=random_urdf(parents, seed, prismatic=prismatic), gravity=9.81)


def _M(model, data, q):
    M = np.array(pin.crba(model, data, q))
    return np.triu(M) + np.triu(M, 1).T


def _friction(model, v):
    return np.asarray(model.damping) * v + np.asarray(model.friction) * np.sign(v)


def _rel(a, b):
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


@pytest.fixture(params=ROBOTS, ids=[r[0] for r in ROBOTS])
def setup(request):
    _, parents, prismatic = request.param
    robot = _robot(parents, prismatic)
    base = base_parameters(robot)
    return robot, base, GeneralRegressor(base)


def _states(robot, seed=3, n=4):
    rng = np.random.default_rng(seed)
    q, v, a = random_states(robot, n, rng)
    return q, 2 * v, 3 * a, rng


def test_y1_and_momentum_match_rnea_and_crba(setup) -> None:
    robot, base, G = setup
    m, d = robot.model, robot.model.createData()
    q, v, a, _ = _states(robot)
    for k in range(len(q)):
        tau = pin.rnea(m, d, q[k], v[k], a[k]) + _friction(m, v[k])
        assert _rel(G.Y1(q[k], v[k], a[k]) @ base.theta, tau) < TOL_EXACT
        assert _rel(G.momentum(q[k], v[k]) @ base.theta, _M(m, d, q[k]) @ v[k]) < TOL_EXACT


def test_pinocchio_coriolis_is_the_christoffel_form(setup) -> None:
    """C(q, x) y = C(q, y) x and Ṁ = C + Cᵀ (by finite differences): the polarization the
    regressors use holds for Pinocchio's C."""
    robot, _, _ = setup
    m, d = robot.model, robot.model.createData()
    q, v, _, rng = _states(robot)
    for k in range(len(q)):
        y = rng.uniform(-1, 1, robot.nv)
        Cv = np.array(pin.computeCoriolisMatrix(m, d, q[k], v[k]))
        Cy = np.array(pin.computeCoriolisMatrix(m, d, q[k], y))
        assert _rel(Cv @ y, Cy @ v[k]) < TOL_EXACT
        Mdot = (_M(m, d, q[k] + H_FD * v[k]) - _M(m, d, q[k] - H_FD * v[k])) / (2 * H_FD)
        assert _rel(Cv + Cv.T, Mdot) < TOL_FD


def test_y2_matches_pinocchio_terms(setup) -> None:
    robot, base, G = setup
    m, d = robot.model, robot.model.createData()
    q, v, _, rng = _states(robot)
    alpha = 2.5
    for k in range(len(q)):
        qd, dqd, ddqd = (rng.uniform(-1, 1, robot.nv) for _ in range(3))
        acc = ddqd + alpha * (dqd - v[k])
        y = dqd + alpha * (qd - q[k])
        C = np.array(pin.computeCoriolisMatrix(m, d, q[k], v[k]))
        g = np.array(pin.computeGeneralizedGravity(m, d, q[k]))
        ref = _M(m, d, q[k]) @ acc + C @ y + g + _friction(m, v[k])
        got = G.Y2(q[k], v[k], qd, dqd, ddqd, alpha) @ base.theta
        assert _rel(got, ref) < TOL_EXACT


def test_y4_matches_finite_differences(setup) -> None:
    """Y4 θ_b = −Ṁ q̇ + C q̇ + g + F (Ṁ by differences of crba) = −∂T/∂q + g + F (T by
    Pinocchio's kinetic energy, differenced)."""
    robot, base, G = setup
    m, d = robot.model, robot.model.createData()
    q, v, _, _ = _states(robot)
    for k in range(len(q)):
        qk, vk = q[k], v[k]
        C = np.array(pin.computeCoriolisMatrix(m, d, qk, vk))
        g = np.array(pin.computeGeneralizedGravity(m, d, qk))
        Mdot = (_M(m, d, qk + H_FD * vk) - _M(m, d, qk - H_FD * vk)) / (2 * H_FD)
        got = G.Y4(qk, vk) @ base.theta
        assert _rel(got, -Mdot @ vk + C @ vk + g + _friction(m, vk)) < TOL_FD

        def T(x, vk=vk):
            return float(pin.computeKineticEnergy(m, d, x, vk))

        E = np.eye(robot.nv) * H_FD
        dT = np.array([(T(qk + e) - T(qk - e)) / (2 * H_FD) for e in E])
        assert _rel(got, -dT + g + _friction(m, vk)) < TOL_FD


def test_y4_at_rest_is_gravity(setup) -> None:
    robot, base, G = setup
    m, d = robot.model, robot.model.createData()
    q = random_states(robot, 1, np.random.default_rng(0))[0][0]
    z = np.zeros(robot.nv)
    Y = G.Y4(q, z)
    assert _rel(Y @ base.theta, np.array(pin.computeGeneralizedGravity(m, d, q))) < TOL_EXACT
    assert not np.any(Y[:, base.n_base_rigid :])


def test_regressors_hold_for_any_inertias() -> None:
    """The regressors do not depend on the URDF's values: Y θ_b(π) for random physical bodies
    assigned to the same kinematics equals Pinocchio's dynamics of those bodies."""
    robot = _robot((0, 1, 2, 3), ())
    base = base_parameters(robot)
    G = GeneralRegressor(base)
    model = robot.model.copy()
    for j in range(1, model.njoints):
        model.inertias[j] = pin.Inertia.Random()
    d = model.createData()
    pi = np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)])
    theta = base.from_standard(pi)
    q, v, a, _ = _states(robot)
    tau = pin.rnea(model, d, q[0], v[0], a[0]) + _friction(model, v[0])
    assert _rel(G.Y1(q[0], v[0], a[0]) @ theta, tau) < TOL_EXACT
    assert _rel(G.momentum(q[0], v[0]) @ theta, _M(model, d, q[0]) @ v[0]) < TOL_EXACT


def test_out_arrays_are_filled_in_place() -> None:
    robot = _robot((0, 1, 2), ())
    G = GeneralRegressor(base_parameters(robot))
    q, v, a, _ = _states(robot)
    out = np.full((G.n, G.p), np.nan)
    for Y in (
        G.Y1(q[0], v[0], a[0], out),
        G.Y2(q[0], v[0], q[1], v[1], a[1], 1.5, out),
        G.momentum(q[0], v[0], out),
        G.Y4(q[0], v[0], out),
    ):
        assert Y is out and np.all(np.isfinite(out))
    batch = G.Y1_batch(q, v, a)
    np.testing.assert_array_equal(batch[2], G.Y1(q[2], v[2], a[2]))


# --- the paper's 2-joint route --------------------------------------------------------------


def _paper_columns(name: str):
    """Both routes for one URDF and the map T (θ rigid = T θ_b rigid), see docs/general-urdf.md."""
    g = LUNAR_GRAVITY
    paper = load_model(urdf_path(name), g, with_geometry=False)
    base = base_parameters(load_urdf(urdf_path(name), g))
    a1 = paper.constants.a1
    T = np.zeros((9, 10))
    T[0, 2] = T[0, 5] = T[1, 5] = 1.0
    T[2, 3], T[3, 0], T[4, 3] = a1, g, g
    T[5:, 6:] = np.eye(4)
    return paper, base, T


@pytest.mark.parametrize("name", ["rassor.urdf", "rassor_drum.urdf"])
def test_paper_regressors_through_the_map(name: str) -> None:
    """Y_θ T = Y_b on the base columns θ expresses (all but the off-axis MZ1, MZ2), for Y1, Y2,
    momentum and Y4; and Y_θ θ = Y_b θ_b on the URDF's own parameters."""
    paper, base, T = _paper_columns(name)
    R, G = Regressor(paper), GeneralRegressor(base)
    on_axis = [0, 2, 3, 5, 6, 7, 8, 9]  # arm.mx, arm.Iyy, drum.mx, drum.Iyy, friction
    rng = np.random.default_rng(8)
    for _ in range(4):
        q, dq, qd, dqd, ddqd, ddq = (rng.uniform(-2, 2, 2) for _ in range(6))
        pairs = [
            (R.Y1(q, dq, ddq), G.Y1(q, dq, ddq)),
            (R.Y2(q, dq, qd, dqd, ddqd, 1.7), G.Y2(q, dq, qd, dqd, ddqd, 1.7)),
            (R.momentum(q, dq), G.momentum(q, dq)),
            (R.Y4(q, dq), G.Y4(q, dq)),
        ]
        for Yp, Yb in pairs:
            assert _rel((Yp @ T)[:, on_axis], Yb[:, on_axis]) < TOL_EXACT
            assert _rel(Yp @ paper.theta, Yb @ base.theta) < TOL_EXACT
