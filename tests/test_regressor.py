"""rassor_pin.dynamics.regressor (the one regressor, from Pinocchio's joint-torque regressor) in
every parameterization (the paper's θ, base, gravity-split base) and both evaluation plans
(``polar``, ``direct``), against independent references:

* Pinocchio's own dynamics: rnea, crba, computeCoriolisMatrix, computeGeneralizedGravity,
  aba-free identities (eqs 7, 14, 23, 24), kinetic energy;
* central finite differences of crba for Ṁ (Property 3: Ṁ = C + Cᵀ);
* the hand-written closed forms of rassor_pin.dynamics.paper for the paper's robots;
* the other plan, the vectorized twin ``momentum_y4_batch``, and the exact embedding of the
  paper's θ into the split base parameters.

Robots: the shipped rassor.urdf (paper θ, base, split), rassor_drum.urdf, rassor_full.urdf,
excavator_3dof.urdf (g = 9.81), example-robot-data's UR5 (g = 9.81, no payload), a yourdfpy
variant with real inertias, example-robot-data's double pendulum (q_offset = (π/2, 0),
g = 9.81) and the random chains and trees of tests/random_robots.py (prismatic and continuous
joints among them).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
import urdf_factory as uf
from random_robots import RANDOM_ROBOTS, load_random

from rassor_pin.dynamics import paper
from rassor_pin.dynamics.parameterization import (
    Parameterization,
    base_parameterization,
    default_parameterization,
    embedding,
    paper_parameterization,
    parameterization,
)
from rassor_pin.dynamics.regressor import PLANS, Regressor
from rassor_pin.model.files import example_robot_urdf
from rassor_pin.model.loading import LUNAR_GRAVITY, load_model
from rassor_pin.model.robot import RobotModel

# --- tolerances ------------------------------------------------------------------------------

TOL_EXACT = 1e-12
"""Relative error max|Y θ − τ| / max|τ| of an identity that holds to rounding (Y θ against
Pinocchio's rnea, crba, C and g; measured ≤ 6.7e-13, on the random chains; ≤ 1e-14 on the
shipped robots and the UR5)."""
TOL_PLANS = 1e-12
"""Relative difference max|Y_polar − Y_direct| / max|Y| of the two plans (and of the batch
twin against the polar plan): the same quantities through different sums of Pinocchio
evaluations (measured ≤ 2.3e-15)."""
TOL_ABA = 1e-10
"""Relative error of q̈ = M⁻¹ (τ − bias) from the regressors against Pinocchio's aba: the
torque identities' rounding times the condition number of M (≤ 510 here; measured
≤ 3.5e-13)."""
TOL_FD = 1e-9
"""Relative error against fourth-order central finite differences with h = H_FD (truncation
h⁴/30·|M⁽⁵⁾| ~ 3e-14·|M|, rounding ~ε·|M|/h ~ 2e-13·|M|; Ṁ can be 100 times smaller than M,
as on rassor_drum.urdf, where second-order differences with h = 1e-5 leave 5e-9; measured
≤ 2e-11)."""
H_FD = 1e-3
"""Step of the central differences [s along q̇, or rad/m]."""

ATOL_REGRESSOR = 1e-10
"""Regressor (Pinocchio-derived) vs regressor (hand-written paper.py): entries are O(1–25) with
|q̇| ≤ 3, |q̈| ≤ 5; both are float64 evaluations of the same closed forms."""
ATOL_TORQUE = 1e-10
"""Friction [N·m] against paper.py's F_v q̇ + F_s sgn q̇."""

# The double pendulum's centres of mass sit a little off the line between the joint axes
# (its URDF: link1 y = 2.1727e-06 m, link2 y = 1.9371e-10 m; 6e-5 rad and 2e-9 rad), within
# the paper view's TOL_ANGLE. Pinocchio then has a gravity torque g·m·y·sin(·) that the paper's
# 9-parameter structure cannot express, at most g·Σ m_i |y_i| [N·m]; inertial cross terms
# of link2's 2e-10 m are ~1e-10 smaller still.
DP_OFF_LINE_FIRST_MOMENT = 0.26703 * 2.1727e-06 + 0.33238 * 1.9371e-10
"""Σ m_i |y_i| of the double pendulum's two links, from its URDF [kg·m]."""
ATOL_DP_TORQUE = 1.05 * 9.81 * DP_OFF_LINE_FIRST_MOMENT
"""Y1 θ vs rnea + friction for the double pendulum's paper θ [N·m] (≈ 6e-6, ~1e-5 of its
G1 = 0.42)."""

H_QUAD = 1e-3
"""Step of the composite Simpson rule for the integral identity of eq. (22) [s]."""
TOL_QUAD = 1e-8
"""Relative error of the Simpson rule: h⁴/180·|Y1''''|·Δt ≈ 1e-14 of the O(1) entries, plus
rounding of 1000 sums."""

N_STATES = 4
"""Random states per check and robot (the paper's robots get conftest's 20 more)."""

# --- the robots ------------------------------------------------------------------------------

UR5 = "ur_description/urdf/ur5_robot.urdf"
EARTH = 9.81

ROBOTS = {
    "rassor": lambda: load_model("rassor.urdf", LUNAR_GRAVITY, with_geometry=False),
    "rassor_drum": lambda: load_model("rassor_drum.urdf", LUNAR_GRAVITY, with_geometry=False),
    "rassor_full": lambda: load_model("rassor_full.urdf", LUNAR_GRAVITY, with_geometry=False),
    "excavator_3dof": lambda: load_model("excavator_3dof.urdf", EARTH, with_geometry=False),
    "ur5": lambda: load_model(
        example_robot_urdf(UR5), EARTH, payload_links=[], with_geometry=False
    ),
    "inertia_variant": lambda: load_model(urdf_string=uf.inertia_variant(), with_geometry=False),
    "double_pendulum": lambda: load_model(
        uf.DOUBLE_PENDULUM_URDF, EARTH, q_offset=(math.pi / 2, 0.0), with_geometry=False
    ),
    **{r.name: functools.partial(load_random, r) for r in RANDOM_ROBOTS},
}
PAPER_ROBOTS = ("rassor", "rassor_drum", "inertia_variant", "double_pendulum")
"""The robots of the paper's structure (test_paper_robots_are_those_of_the_paper checks it)."""
APPROXIMATE = {("double_pendulum", "paper")}
"""(robot, kind) whose θ does not reproduce Pinocchio exactly (the off-line centres of mass)."""

CASES = [
    (name, kind)
    for name in ROBOTS
    for kind in (("paper", "base", "split") if name in PAPER_ROBOTS else ("base", "split"))
]
EXACT_CASES = [c for c in CASES if c not in APPROXIMATE]


@functools.cache
def robot_of(name: str) -> RobotModel:
    return ROBOTS[name]()


@functools.cache
def param_of(name: str, kind: str) -> Parameterization:
    return parameterization(robot_of(name), kind)


@functools.cache
def regressor_of(name: str, kind: str, plan: str) -> Regressor:
    return Regressor(robot_of(name), param_of(name, kind), plan)


@dataclass(frozen=True)
class Case:
    name: str
    kind: str
    robot: RobotModel
    param: Parameterization
    theta: np.ndarray
    reg: Regressor

    @property
    def model(self) -> pin.Model:
        return self.robot.model


def make_case(name: str, kind: str, plan: str) -> Case:
    robot, param = robot_of(name), param_of(name, kind)
    return Case(name, kind, robot, param, param.theta_of(robot), regressor_of(name, kind, plan))


def _ids(cases):
    return [f"{n}-{k}" for n, k in cases]


@pytest.fixture(params=PLANS)
def plan(request) -> str:
    return request.param


@pytest.fixture(params=CASES, ids=_ids(CASES))
def case(request, plan) -> Case:
    return make_case(*request.param, plan)


@pytest.fixture(params=EXACT_CASES, ids=_ids(EXACT_CASES))
def exact(request, plan) -> Case:
    return make_case(*request.param, plan)


@pytest.fixture(params=list(ROBOTS))
def any_robot(request) -> RobotModel:
    return robot_of(request.param)


PAPER_CASES = [(name, "paper") for name in PAPER_ROBOTS]


@pytest.fixture(params=PAPER_CASES, ids=_ids(PAPER_CASES))
def paper_case(request, plan) -> Case:
    return make_case(*request.param, plan)


# --- references ------------------------------------------------------------------------------


def rel(actual: np.ndarray, expected: np.ndarray) -> float:
    """max|actual − expected| / max|expected|."""
    return float(np.abs(actual - expected).max() / max(np.abs(expected).max(), 1e-300))


def close(actual, expected, atol, msg):
    np.testing.assert_allclose(actual, expected, rtol=0, atol=atol, err_msg=msg)


def joint_states(robot: RobotModel, n: int = N_STATES, seed: int = 3):
    """n random (q, q̇, q̈) in joint coordinates: angles within ±4 rad (±7 rad for continuous
    joints, past ±π on purpose), prismatic displacements within ±0.5 m, q̇ within ±2, q̈
    within ±3; and the generator, for more."""
    rng = np.random.default_rng(seed)
    span = np.array([{"prismatic": 0.5, "continuous": 7.0}.get(t, 4.0) for t in robot.joint_types])
    N = robot.nv
    q = robot.q_offset + span * rng.uniform(-1, 1, (n, N))
    return q, rng.uniform(-2, 2, (n, N)), rng.uniform(-3, 3, (n, N)), rng


def crba(model: pin.Model, data: pin.Data, config: np.ndarray) -> np.ndarray:
    """Pinocchio's joint-space inertia matrix, symmetrized from its upper triangle."""
    M = np.array(pin.crba(model, data, config))
    return np.triu(M) + np.triu(M, 1).T


def friction(model: pin.Model, v: np.ndarray) -> np.ndarray:
    return np.asarray(model.damping) * v + np.asarray(model.friction) * np.sign(v)


def derivative(f, x: np.ndarray, dx: np.ndarray):
    """d/ds f(x + s dx) at s = 0 by fourth-order central differences with step H_FD."""
    h = H_FD
    return (8 * (f(x + h * dx) - f(x - h * dx)) - (f(x + 2 * h * dx) - f(x - 2 * h * dx))) / (
        12 * h
    )


def mdot_fd(robot: RobotModel, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Ṁ(q, q̇) by central differences of crba along q̇ (in joint coordinates)."""
    return derivative(lambda x: crba(robot.model, data, robot.config(x)), q, v)


def pin_terms(robot: RobotModel, q: np.ndarray, v: np.ndarray):
    """Pinocchio's M (symmetrized), C(q, q̇), g(q) and the URDF's friction at q."""
    m, d = robot.model, robot.model.createData()
    c = robot.config(q)
    M = crba(m, d, c)
    C = np.array(pin.computeCoriolisMatrix(m, d, c, v))
    g = np.array(pin.computeGeneralizedGravity(m, d, c))
    return M, C, g, friction(m, v)


def random_inertia(rng: np.random.Generator) -> pin.Inertia:
    """A physically consistent body: mass in [0.5, 5] kg, centre of mass within 0.3 m,
    principal moments of a box (triangle inequality) along random axes."""
    mass = rng.uniform(0.5, 5.0)
    sides = rng.uniform(0.05, 0.5, 3)
    a2 = sides**2
    moments = mass / 12.0 * np.array([a2[1] + a2[2], a2[0] + a2[2], a2[0] + a2[1]])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return pin.Inertia(mass, rng.uniform(-0.3, 0.3, 3), Q @ np.diag(moments) @ Q.T)


def desired(rng: np.random.Generator, n: int):
    """Random desired (q_d, q̇_d, q̈_d) and gain α > 0."""
    return (
        rng.uniform(-np.pi, np.pi, n),
        rng.uniform(-3, 3, n),
        rng.uniform(-5, 5, n),
        float(rng.uniform(0.1, 10.0)),
    )


def four_regressors(reg: Regressor, q, dq, ddq, qd, dqd, ddqd, alpha) -> dict[str, np.ndarray]:
    """Y1(q, q̇, q̈), Y2(q, q̇, q_d, q̇_d, q̈_d, α), M q̇ and Y4(q, q̇) of one regressor."""
    return {
        "Y1": reg.Y1(q, dq, ddq),
        "Y2": reg.Y2(q, dq, qd, dqd, ddqd, alpha),
        "momentum": reg.momentum(q, dq),
        "Y4": reg.Y4(q, dq),
    }


# --- the robots and parameterizations --------------------------------------------------------


@pytest.mark.parametrize("name", list(ROBOTS))
def test_paper_robots_are_those_of_the_paper(name):
    """PAPER_ROBOTS is exactly the robots with the paper's structure; the default
    parameterization is the paper's θ for them and the base parameters otherwise."""
    any_robot = robot_of(name)
    assert (any_robot.paper is not None) == (name in PAPER_ROBOTS), name
    kind = default_parameterization(any_robot).kind
    assert kind == ("paper" if name in PAPER_ROBOTS else "base"), (name, kind)
    reg = Regressor(any_robot)
    assert reg.param.kind == kind
    assert reg.plan == ("polar" if any_robot.nv <= 3 else "direct")
    assert reg.n == any_robot.nv and reg.p == reg.param.n == reg.r + 2 * reg.n


def test_paper_theta_is_the_paper_view(paper_case):
    np.testing.assert_array_equal(paper_case.theta, paper_case.robot.paper.theta)
    assert paper_case.param.n == 9 and paper_case.param.n_rigid == 5


def test_bad_plan_and_parameterization_are_refused():
    robot = robot_of("rassor")
    with pytest.raises(ValueError, match="plan 'fast'"):
        Regressor(robot, plan="fast")
    with pytest.raises(ValueError, match="joints"):
        Regressor(robot, base_parameterization(robot_of("excavator_3dof")))
    with pytest.raises(ValueError, match="parameterization 'standard'"):
        parameterization(robot, "standard")


# --- Y θ == Pinocchio's dynamics -------------------------------------------------------------


def test_Y1_theta_is_rnea_plus_friction(exact):
    m, d = exact.model, exact.model.createData()
    q, v, a, _ = joint_states(exact.robot)
    for k in range(len(q)):
        tau = np.array(pin.rnea(m, d, exact.robot.config(q[k]), v[k], a[k])) + friction(m, v[k])
        err = rel(exact.reg.Y1(q[k], v[k], a[k]) @ exact.theta, tau)
        assert err < TOL_EXACT, f"{exact.name} {exact.kind}: Y1 θ vs rnea + F: {err=:.3g}"


def test_Y2_theta_is_eq14_from_pinocchio(exact):
    q, v, _, rng = joint_states(exact.robot)
    for k in range(len(q)):
        qd, dqd, ddqd, alpha = desired(rng, exact.robot.nv)
        M, C, g, F = pin_terms(exact.robot, q[k], v[k])
        ref = M @ (ddqd + alpha * (dqd - v[k])) + C @ (dqd + alpha * (qd - q[k])) + g + F
        got = exact.reg.Y2(q[k], v[k], qd, dqd, ddqd, alpha) @ exact.theta
        assert rel(got, ref) < TOL_EXACT, f"{exact.name} {exact.kind}: {rel(got, ref)=:.3g}"


def test_momentum_and_Y3_theta_are_crba(exact):
    q, v, _, _ = joint_states(exact.robot)
    mom = [pin_terms(exact.robot, q[k], v[k])[0] @ v[k] for k in range(len(q))]
    for k in range(len(q)):
        got = exact.reg.momentum(q[k], v[k]) @ exact.theta
        assert rel(got, mom[k]) < TOL_EXACT, f"{exact.name} {exact.kind}: M q̇ {k=}"
        j = (k + 1) % len(q)
        got = exact.reg.Y3(q[k], v[k], q[j], v[j]) @ exact.theta  # eq. (23)
        assert rel(got, mom[k] - mom[j]) < TOL_EXACT, f"{exact.name} {exact.kind}: Y3 {k=}"


def test_Y4_theta_is_eq24_with_finite_difference_mdot(exact):
    """Y4 θ = −Ṁ q̇ + C q̇ + g + F (Ṁ by differences of crba) = −∂T/∂q + g + F (T by
    Pinocchio's kinetic energy, differenced)."""
    robot = exact.robot
    m, d = robot.model, robot.model.createData()
    q, v, _, _ = joint_states(robot)
    for k in range(len(q)):
        _, C, g, F = pin_terms(robot, q[k], v[k])
        got = exact.reg.Y4(q[k], v[k]) @ exact.theta
        ref = -mdot_fd(robot, d, q[k], v[k]) @ v[k] + C @ v[k] + g + F
        assert rel(got, ref) < TOL_FD, f"{exact.name} {exact.kind}: {rel(got, ref)=:.3g}"

        def T(x, vk=v[k]):
            return float(pin.computeKineticEnergy(m, d, robot.config(x), vk))

        dT = np.array([derivative(T, q[k], e) for e in np.eye(robot.nv)])
        assert rel(got, -dT + g + F) < TOL_FD, f"{exact.name} {exact.kind}: −∂T/∂q form"


def test_forward_dynamics_from_the_regressor_is_aba(exact):
    """M(q) from the momentum regressor (M e_j = momentum(q, e_j) θ) and the bias from
    Y1(q, q̇, 0) θ give q̈ = M⁻¹ (τ − bias), Pinocchio's aba of τ − F."""
    robot = exact.robot
    m, d = robot.model, robot.model.createData()
    q, v, _, rng = joint_states(robot)
    z = np.zeros(robot.nv)
    for k in range(len(q)):
        tau = rng.uniform(-10, 10, robot.nv)
        M = np.column_stack([exact.reg.momentum(q[k], e) @ exact.theta for e in np.eye(robot.nv)])
        bias = exact.reg.Y1(q[k], v[k], z) @ exact.theta
        ddq = np.linalg.solve(M, tau - bias)
        ref = np.array(pin.aba(m, d, robot.config(q[k]), v[k], tau - friction(m, v[k])))
        err = rel(ddq, ref)
        assert err < TOL_ABA, f"{exact.name} {exact.kind}: q̈ vs aba: {err=:.3g}"


def test_Y4_at_rest_is_gravity(exact):
    q = joint_states(exact.robot, 1)[0][0]
    z = np.zeros(exact.robot.nv)
    Y = exact.reg.Y4(q, z)
    g = pin.computeGeneralizedGravity(exact.model, exact.model.createData(), exact.robot.config(q))
    assert rel(Y @ exact.theta, np.array(g)) < TOL_EXACT
    assert not np.any(Y[:, exact.param.n_rigid :]), "friction columns at rest"


def test_pinocchio_coriolis_is_the_christoffel_form(any_robot):
    """C(q, x) y = C(q, y) x and Ṁ = C + Cᵀ (Property 3, by finite differences): the
    polarization the regressors use holds for Pinocchio's C."""
    m, d = any_robot.model, any_robot.model.createData()
    q, v, _, rng = joint_states(any_robot)
    for k in range(len(q)):
        y = rng.uniform(-1, 1, any_robot.nv)
        c = any_robot.config(q[k])
        Cv = np.array(pin.computeCoriolisMatrix(m, d, c, v[k]))
        Cy = np.array(pin.computeCoriolisMatrix(m, d, c, y))
        assert rel(Cv @ y, Cy @ v[k]) < TOL_EXACT
        assert rel(Cv + Cv.T, mdot_fd(any_robot, d, q[k], v[k])) < TOL_FD


def test_regressors_hold_for_any_inertias(plan):
    """The regressors do not depend on the URDF's values: Y θ(π) for random physical bodies
    given to the same kinematics equals Pinocchio's dynamics of those bodies (base and split
    kinds of every non-paper robot, whose columns span every π)."""
    for name in ROBOTS:
        robot = robot_of(name)
        model = robot.model.copy()
        rng = np.random.default_rng(7)
        for j in range(1, model.njoints):
            model.inertias[j] = random_inertia(rng)
        d = model.createData()
        pi = np.concatenate(
            [model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)]
        )
        q, v, a, _ = joint_states(robot, 2, seed=int(rng.integers(1000)))
        for kind in ("base", "split"):
            param = param_of(name, kind)
            reg = regressor_of(name, kind, plan)
            theta = param.values(pi, model.damping, model.friction)
            for k in range(len(q)):
                c = robot.config(q[k])
                tau = np.array(pin.rnea(model, d, c, v[k], a[k])) + friction(model, v[k])
                assert rel(reg.Y1(q[k], v[k], a[k]) @ theta, tau) < TOL_EXACT, (name, kind)
                Mv = crba(model, d, c) @ v[k]
                assert rel(reg.momentum(q[k], v[k]) @ theta, Mv) < TOL_EXACT, (name, kind)


def test_double_pendulum_torque_identity(plan, states):
    """The paper's θ of the double pendulum holds only to ATOL_DP_TORQUE: the off-line centres
    of mass (see the constant's note); its base parameters hold exactly."""
    c = make_case("double_pendulum", "paper", plan)
    worst = 0.0
    for q, dq, ddq in states:
        err = c.reg.Y1(q, dq, ddq) @ c.theta - (c.reg.rnea(q, dq, ddq) + c.reg.friction(dq))
        assert np.abs(err).max() <= ATOL_DP_TORQUE, (
            f"double pendulum Y1 θ vs rnea: {err=} > {ATOL_DP_TORQUE=}: {q=} {dq=} {ddq=}"
        )
        worst = max(worst, float(np.abs(err).max()))
    # The deviation is real (not a regressor bug hidden by a loose tolerance elsewhere).
    assert worst > 1e3 * ATOL_TORQUE, f"expected the off-line CoM to show: {worst=}"


# --- the paper's robots: Regressor == paper.py -----------------------------------------------


def test_paper_regressors_match_the_closed_forms(paper_case, states, rng):
    reg = paper_case.reg
    for q, dq, ddq in states:
        qd, dqd, ddqd, alpha = desired(rng, 2)
        q_prev, dq_prev = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        pairs = [
            ("Y1", reg.Y1(q, dq, ddq), paper.Y1(q, dq, ddq)),
            ("Y2", reg.Y2(q, dq, qd, dqd, ddqd, alpha), paper.Y2(q, dq, qd, dqd, ddqd, alpha)),
            ("Y3", reg.Y3(q, dq, q_prev, dq_prev), paper.Y3(q, dq, q_prev, dq_prev)),
            ("Y4", reg.Y4(q, dq), paper.Y4(q, dq)),
            ("momentum", reg.momentum(q, dq), paper.momentum_regressor(q, dq)),
        ]
        for what, got, ref in pairs:
            close(got, ref, ATOL_REGRESSOR, f"{paper_case.name} {what}: {q=} {dq=}")


def test_paper_friction(paper_case, states):
    reg, th = paper_case.reg, paper_case.theta
    for _, dq, _ in states:
        close(
            reg.friction(dq),
            paper.viscous_friction(th) @ dq + paper.static_friction(th, dq),
            ATOL_TORQUE,
            f"friction: {dq=}",
        )


def test_friction_and_its_columns(case):
    """F = F_v q̇ + F_s sgn q̇ from the URDF, sgn(0) = 0 (a joint at rest feels no Coulomb
    torque); Y's friction columns are [diag q̇ | diag sgn q̇]."""
    reg, N, r = case.reg, case.robot.nv, case.param.n_rigid
    np.testing.assert_array_equal(reg.friction(np.zeros(N)), np.zeros(N))
    q, v, a, _ = joint_states(case.robot, 1)
    v = v[0].copy()
    v[0] = 0.0
    np.testing.assert_array_equal(reg.friction(v), friction(case.model, v))
    Y = reg.Y1(q[0], v, a[0])
    np.testing.assert_array_equal(Y[:, r : r + N], np.diag(v))
    np.testing.assert_array_equal(Y[:, r + N :], np.diag(np.sign(v)))
    np.testing.assert_array_equal(case.theta[r:], [*case.model.damping, *case.model.friction])


def test_wrappers_are_pinocchio(any_robot):
    """Regressor.rnea / mass_matrix / pinocchio_regressor are Pinocchio's, through
    robot.config; Y_π π reproduces rnea (Pinocchio's identity)."""
    reg = Regressor(any_robot, base_parameterization(any_robot))
    m, d = any_robot.model, any_robot.model.createData()
    q, v, a, _ = joint_states(any_robot)
    for k in range(len(q)):
        c = any_robot.config(q[k])
        tau = np.array(pin.rnea(m, d, c, v[k], a[k]))
        np.testing.assert_array_equal(reg.rnea(q[k], v[k], a[k]), tau)
        M = reg.mass_matrix(q[k])
        np.testing.assert_array_equal(M, M.T)
        np.testing.assert_array_equal(M, crba(m, d, c))
        Ypi = reg.pinocchio_regressor(q[k], v[k], a[k])
        assert Ypi.shape == (any_robot.nv, 10 * any_robot.nv)
        assert rel(Ypi @ any_robot.pi, tau) < TOL_EXACT


# --- plans, blocks and the batch twin --------------------------------------------------------


def test_plans_agree(case):
    """The polar and direct plans give the same regressors."""
    other = regressor_of(case.name, case.kind, "direct" if case.reg.plan == "polar" else "polar")
    q, v, a, rng = joint_states(case.robot)
    for k in range(len(q)):
        qd, dqd, ddqd, alpha = desired(rng, case.robot.nv)
        args = (q[k], v[k], a[k], qd, dqd, ddqd, alpha)
        theirs = four_regressors(other, *args)
        for what, mine in four_regressors(case.reg, *args).items():
            assert mine.shape == (case.robot.nv, case.param.n)
            assert rel(mine, theirs[what]) < TOL_PLANS, f"{case.name} {case.kind} {what}"


def test_batch_is_the_single_sample_twin(case):
    """momentum_y4_batch (the offline twin, direct plan) equals the one-sample momentum and Y4:
    to the bit under the direct plan, to rounding under the polar one; with u given, its
    momentum is M(q) u; Y1_batch is Y1 sample by sample."""
    q, v, a, rng = joint_states(case.robot, 5)
    v[1, 0] = 0.0  # a joint at rest in one sample
    v[2] = 0.0  # a robot at rest
    mom, Y4 = case.reg.momentum_y4_batch(q, v)
    assert mom.shape == Y4.shape == (len(q), case.robot.nv, case.param.n)
    for k in range(len(q)):
        m1, y1 = case.reg.momentum(q[k], v[k]), case.reg.Y4(q[k], v[k])
        if case.reg.plan == "direct":
            np.testing.assert_array_equal(mom[k], m1, err_msg=f"momentum {k=}")
            np.testing.assert_array_equal(Y4[k], y1, err_msg=f"Y4 {k=}")
        else:
            assert rel(mom[k], m1) < TOL_PLANS if np.any(m1) else not np.any(mom[k])
            assert rel(Y4[k], y1) < TOL_PLANS, f"Y4 {k=}"
    u = rng.uniform(-1, 1, v.shape)
    mom_u, Y4_u = case.reg.momentum_y4_batch(q, v, u)
    np.testing.assert_array_equal(Y4_u, Y4)
    if (case.name, case.kind) not in APPROXIMATE:
        for k in range(len(q)):
            Mu = pin_terms(case.robot, q[k], v[k])[0] @ u[k]
            assert rel(mom_u[k] @ case.theta, Mu) < TOL_EXACT, f"M u {k=}"
    Y1s = case.reg.Y1_batch(q, v, a)
    for k in range(len(q)):
        np.testing.assert_array_equal(Y1s[k], case.reg.Y1(q[k], v[k], a[k]))


def test_polar_blocks_equal_the_one_call_methods(case, rng):
    """One polar(q) serves every regressor at q; identical to the one-call methods."""
    reg = Regressor(case.robot, case.param, "polar")
    N = case.robot.nv
    q, v, a, _ = joint_states(case.robot)
    z = np.zeros(N)
    for k in range(len(q)):
        qd, dqd, ddqd, alpha = desired(rng, N)
        reg.polar(q[k])
        blocks = {
            "Y1": reg.blocks_rows(a[k], v[k], v[k], v[k]),
            "Y2": reg.blocks_rows(
                ddqd + alpha * (dqd - v[k]), v[k], dqd + alpha * (qd - q[k]), v[k]
            ),
            "momentum": reg.blocks_rows(v[k], z, z, v[k], full=False),
            "Y4": reg.blocks_y4(v[k]),
        }
        calls = {
            "Y1": reg.Y1(q[k], v[k], a[k]),
            "Y2": reg.Y2(q[k], v[k], qd, dqd, ddqd, alpha),
            "momentum": reg.momentum(q[k], v[k]),
            "Y4": reg.Y4(q[k], v[k]),
        }
        for what, Y in blocks.items():
            np.testing.assert_array_equal(Y, calls[what], err_msg=f"{case.name} {what} {k=}")


def _dense_dot(y: np.ndarray, col: np.ndarray) -> float:
    s = 0.0
    for a, b in zip(y.tolist(), col.tolist(), strict=True):
        s += a * b
    return s


DENSE_CASES = [
    (name, kind)
    for name in ("rassor", "inertia_variant", "double_pendulum", "chain3", "tree4_continuous")
    for kind in (("paper", "base", "split") if name in PAPER_ROBOTS else ("base", "split"))
]


@pytest.mark.parametrize(("name", "kind"), DENSE_CASES, ids=_ids(DENSE_CASES))
def test_polar_blocks_are_the_dense_projection_to_the_bit(name, kind):
    """The kernels' sparse projections give exactly g = Y_π(q, 0, 0) B_g, M e_j =
    (Y_π(q, 0, e_j) − Y_π(q, 0, 0)) B_in and the Coriolis form C(e_j, e_k) by polarization of
    Y_π(q, e_j + e_k, 0) (same terms added in the same order, the zeros skipped)."""
    robot = robot_of(name)
    param = param_of(name, kind)
    reg = Regressor(robot, param, "polar")
    m, d = robot.model, robot.model.createData()
    N, r = robot.nv, param.n_rigid
    Bin, Bg = param.B_inertial, param.B_gravity
    E, z = np.eye(N), np.zeros(N)
    q = joint_states(robot, 2)[0]
    for k in range(len(q)):
        c = robot.config(q[k])

        def Y(v, a, c=c):
            return np.array(pin.computeJointTorqueRegressor(m, d, c, v, a))

        Y0 = Y(z, z)
        reg.polar(q[k])
        for i in range(N):
            for col in range(r):
                z0 = _dense_dot(Y0[i], Bin[:, col])
                assert reg.G[i, col] == _dense_dot(Y0[i], Bg[:, col]), (i, col)
                cjj = []
                for j in range(N):
                    Mj = _dense_dot(Y(z, E[j])[i], Bin[:, col]) - z0
                    assert reg.Mc[j, i, col] == Mj, (name, kind, k, i, col, j)
                    cjj.append(_dense_dot(Y(E[j], z)[i], Bin[:, col]) - z0)
                    assert reg.Cb[j, j, i, col] == cjj[j], (name, kind, k, i, col, j)
                for j in range(N):
                    for jj in range(j + 1, N):
                        cjk = _dense_dot(Y(E[j] + E[jj], z)[i], Bin[:, col]) - z0
                        v = 0.5 * (cjk - cjj[j] - cjj[jj])
                        assert reg.Cb[j, jj, i, col] == v == reg.Cb[jj, j, i, col]


# --- the integral identity -------------------------------------------------------------------


@pytest.mark.parametrize(("name", "kind"), CASES, ids=_ids(CASES))
def test_eq22_integral_identity(name, kind):
    """∫ Y1 dσ over [t − Δt, t] = Y3 + ∫ Y4 dσ (eq. 22), with a composite Simpson rule (the
    robot's default plan; the plans agree, test_plans_agree)."""
    robot = robot_of(name)
    reg = regressor_of(name, kind, "polar" if robot.nv <= 3 else "direct")
    rng = np.random.default_rng(5)
    N = robot.nv
    scale = np.array([0.2 if t == "prismatic" else 1.0 for t in robot.joint_types])
    a0, b, w = (
        rng.uniform(-1, 1, N) * scale,
        rng.uniform(0.3, 1.6, N) * scale,
        rng.uniform(1, 2.5, N),
    )

    def traj(t):
        return a0 + b * np.sin(w * t), b * w * np.cos(w * t), -b * w * w * np.sin(w * t)

    t0, t1 = 0.4, 1.4
    ts = np.linspace(t0, t1, round((t1 - t0) / H_QUAD) + 1)
    wts = np.ones(ts.size)
    wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
    wts *= (ts[1] - ts[0]) / 3.0
    Q, DQ, DDQ = (np.array(x) for x in zip(*(traj(t) for t in ts), strict=True))
    int_Y1 = np.einsum("k,kij->ij", wts, reg.Y1_batch(Q, DQ, DDQ))
    int_Y4 = np.einsum("k,kij->ij", wts, reg.momentum_y4_batch(Q, DQ)[1])
    q1, dq1, _ = traj(t1)
    q0, dq0, _ = traj(t0)
    err = rel(int_Y1, reg.Y3(q1, dq1, q0, dq0) + int_Y4)
    assert err < TOL_QUAD, f"eq. (22) on [{t0}, {t1}]: {name} {kind}: {err=:.3g}"


# --- the paper's θ as a view of the split base parameters ------------------------------------


@pytest.mark.parametrize("name", PAPER_ROBOTS)
def test_embedding_maps_the_paper_theta_exactly(name, plan):
    """V = embedding(paper, split): Y_split V = Y_θ for Y1, Y2, momentum and Y4; V has full
    column rank; θ_split = V θ and θ = V⁺ θ_split for the robots that fit the paper exactly
    (the double pendulum's off-line centres of mass are in θ_split, not in θ)."""
    robot = robot_of(name)
    P, S = param_of(name, "paper"), param_of(name, "split")
    V = embedding(P, S)
    assert V.shape == (S.n, P.n)
    assert np.linalg.matrix_rank(V) == P.n
    Rp, Rs = regressor_of(name, "paper", plan), regressor_of(name, "split", plan)
    q, v, a, rng = joint_states(robot)
    for k in range(len(q)):
        qd, dqd, ddqd, alpha = desired(rng, 2)
        args = (q[k], v[k], a[k], qd, dqd, ddqd, alpha)
        Ys = four_regressors(Rs, *args)
        for what, Yp in four_regressors(Rp, *args).items():
            assert rel(Ys[what] @ V, Yp) < TOL_EXACT, f"{name} {what}: Y_split V vs Y_θ"
    theta, theta_split = P.theta_of(robot), S.theta_of(robot)
    if (name, "paper") in APPROXIMATE:
        # The difference is the off-line first moments: its torques stay below their bound.
        for k in range(len(q)):
            dtau = Rs.Y1(q[k], v[k], a[k]) @ (theta_split - V @ theta)
            assert np.abs(dtau).max() <= ATOL_DP_TORQUE
        return
    assert rel(V @ theta, theta_split) < TOL_EXACT, f"{name}: θ_split vs V θ"
    assert rel(np.linalg.pinv(V) @ theta_split, theta) < TOL_EXACT, f"{name}: θ vs V⁺ θ_split"


def test_embedding_base_into_split(any_robot):
    """embedding(base, split) too is exact: Y_split V = Y_base and θ_split = V θ_base."""
    B, S = base_parameterization(any_robot), base_parameterization(any_robot, split=True)
    V = embedding(B, S)
    Rb, Rs = Regressor(any_robot, B, "direct"), Regressor(any_robot, S, "direct")
    q, v, a, _ = joint_states(any_robot, 2)
    for k in range(len(q)):
        assert rel(Rs.Y1(q[k], v[k], a[k]) @ V, Rb.Y1(q[k], v[k], a[k])) < TOL_EXACT
        assert rel(Rs.Y4(q[k], v[k]) @ V, Rb.Y4(q[k], v[k])) < TOL_EXACT
    assert rel(V @ B.theta_of(any_robot), S.theta_of(any_robot)) < TOL_EXACT


def test_embedding_needs_a_split_target_of_the_same_robot():
    rassor = robot_of("rassor")
    with pytest.raises(ValueError, match="gravity-split"):
        embedding(paper_parameterization(rassor), base_parameterization(rassor))
    with pytest.raises(ValueError, match="same robot"):
        embedding(
            paper_parameterization(rassor),
            base_parameterization(robot_of("excavator_3dof"), split=True),
        )


@pytest.mark.parametrize("name", ["rassor", "rassor_drum"])
def test_paper_regressors_through_the_base_map(name, plan):
    """θ = T θ_b (docs/base-parameters.md): Y_θ T = Y_b on the base columns θ expresses (all but
    the off-axis MZ1, MZ2), for Y1, Y2, momentum and Y4; and Y_θ θ = Y_b θ_b on the URDF's
    own parameters."""
    robot = robot_of(name)
    g, a1 = robot.gravity, robot.paper.constants.a1
    base = param_of(name, "base")
    assert base.names[:6] == ("arm.mx", "arm.mz", "arm.Iyy", "drum.mx", "drum.mz", "drum.Iyy")
    T = np.zeros((9, 10))
    T[0, 2] = T[0, 5] = T[1, 5] = 1.0
    T[2, 3], T[3, 0], T[4, 3] = a1, g, g
    T[5:, 6:] = np.eye(4)
    on_axis = [0, 2, 3, 5, 6, 7, 8, 9]  # arm.mx, arm.Iyy, drum.mx, drum.Iyy, friction
    Rp, Rb = regressor_of(name, "paper", plan), regressor_of(name, "base", plan)
    theta, theta_b = robot.paper.theta, base.theta_of(robot)
    rng = np.random.default_rng(8)
    for _ in range(4):
        q, dq, qd, dqd, ddqd, ddq = (rng.uniform(-2, 2, 2) for _ in range(6))
        Yb = four_regressors(Rb, q, dq, ddq, qd, dqd, ddqd, 1.7)
        for what, Yp in four_regressors(Rp, q, dq, ddq, qd, dqd, ddqd, 1.7).items():
            assert rel((Yp @ T)[:, on_axis], Yb[what][:, on_axis]) < TOL_EXACT, what
            assert rel(Yp @ theta, Yb[what] @ theta_b) < TOL_EXACT, what
