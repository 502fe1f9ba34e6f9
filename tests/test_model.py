"""θ and the known constants of loaded URDFs, against Table 1 and against hand computations.

The hand computations use only rigid-body physics (parallel-axis theorem, the URDF's rpy
rotation) on the numbers written into the URDF, never rassor_pin.model.loading's own method:

    p1 = I1 + I2 + m2 a1²,  p2 = I2,  p3 = a1 (m2 c2),  G1 = g (m1 lc1 + m2 a1),  G2 = g m2 c2,

with I1, I2 the bodies' inertias about their joint axes and m·c their first moments along the
arm's line (paper §II, eqs 2 and 4, generalized from point masses to real bodies).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import urdf_factory as uf

from rassor_pin.dynamics import paper
from rassor_pin.dynamics.parameterization import (
    base_parameterization,
    default_parameterization,
    paper_parameterization,
)
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.exceptions import (
    AxisError,
    GravityPlaneError,
    JointStructureError,
    NonPhysicalParameterError,
    OffAxisMassError,
    UrdfError,
)
from rassor_pin.model.files import example_robot_urdf, urdf_path
from rassor_pin.model.loading import EARTH_GRAVITY, LUNAR_GRAVITY, MARS_GRAVITY, load_model
from rassor_pin.params import THETA_NAMES, theta_from_physical

RTOL_THETA = 1e-12
"""Relative tolerance of θ and the constants: exact numbers through a few float64 operations."""

TABLE_1 = uf.TABLE_1
TABLE_1_THETA = np.array([TABLE_1[n] for n in THETA_NAMES])

Y_AXIS = (0.0, -1.0, 0.0)


def assert_theta(actual, expected, what):
    np.testing.assert_allclose(
        actual,
        expected,
        rtol=RTOL_THETA,
        atol=0,
        err_msg=f"{what}: θ {dict(zip(THETA_NAMES, np.round(actual, 12), strict=True))}",
    )


def hand_theta(*, I1, I2, m1_lc1, m2, c2, a1, g, fv, fs):
    """θ of a two-body arm from the bodies' axis inertias and first moments."""
    return np.array(
        [I1 + I2 + m2 * a1**2, I2, a1 * m2 * c2, g * (m1_lc1 + m2 * a1), g * m2 * c2, *fv, *fs]
    )


# --- the shipped URDF -------------------------------------------------------------------------


def test_shipped_theta_is_table_1(robot):
    assert_theta(robot.paper.theta, TABLE_1_THETA, "shipped URDF vs Table 1")
    assert robot.paper.theta_dict() == pytest.approx(TABLE_1, rel=RTOL_THETA, abs=0)
    assert robot.require_paper() is robot.paper


def test_shipped_known_constants(robot):
    c = robot.paper.constants
    expected = {
        "m1": 5.0,
        "a1": 0.3,
        "m_ex": 5.0,
        "g": 1.65,
        "m1_lc1": 5.0 * 0.3,  # point mass at the tip
        "I1": 5.0 * 0.3**2,
        "drum_first_moment": 5.0 * 0.092,
        "drum_inertia": 5.0 * 0.092**2,
    }
    for name, value in expected.items():
        assert getattr(c, name) == pytest.approx(value, rel=RTOL_THETA), f"constants.{name}"
    assert robot.paper.m_reg == pytest.approx(3.0, rel=RTOL_THETA)
    assert robot.paper.m2 == pytest.approx(8.0, rel=RTOL_THETA)
    assert robot.gravity == 1.65 == LUNAR_GRAVITY
    assert robot.joint_names == robot.paper.joint_names == ("arm_joint", "drum_joint")
    assert robot.joint_types == ("revolute", "revolute")
    assert robot.joint_units == ("rad", "rad")
    assert robot.paper.link_names == robot.body_links == ("arm", "drum")
    assert robot.paper.regolith_link == "regolith"
    assert robot.payload_links == ("regolith",)
    assert robot.payload_masses() == {"regolith": pytest.approx(3.0, rel=RTOL_THETA)}
    assert robot.ignored == ()
    np.testing.assert_array_equal(robot.q_offset, [0.0, 0.0])
    np.testing.assert_array_equal(robot.effort_limit, [80.0, 80.0])
    np.testing.assert_array_equal(robot.velocity_limit, [2.0, 4.0])
    np.testing.assert_allclose(robot.position_limits[0], [-0.5236, -6.2832])
    np.testing.assert_allclose(robot.position_limits[1], [2.618, 6.2832])
    assert robot.paper.structure_residual < 1e-12
    np.testing.assert_allclose(robot.model.gravity.linear, [0, 0, -1.65])


def test_shipped_theta_is_point_mass_formula(robot):
    """The paper's definitions after eqs (2) and (4) with Table 1's masses and lengths."""
    assert_theta(
        robot.paper.theta,
        theta_from_physical(5.0, 8.0, 0.3, 0.092, 1.65, fv=(1.3, 1.1), fs=(0.2, 0.4)),
        "theta_from_physical(m1=5, m2=8, a1=0.3, a2=0.092, g=1.65)",
    )


def test_eq17_recovers_regolith_mass(robot):
    """m_reg = G2² / (p2 g²) − m_ex (eq. 17) from the true θ."""
    view = robot.paper
    p2, G2 = view.theta[1], view.theta[4]
    m_reg = G2**2 / (p2 * view.constants.g**2) - view.constants.m_ex
    assert m_reg == pytest.approx(view.m_reg, rel=1e-12)


def test_default_load_equals_explicit_path(robot):
    r = load_model(uf.SHIPPED_URDF, with_geometry=False)
    assert r.urdf_path == uf.SHIPPED_URDF
    np.testing.assert_array_equal(r.paper.theta, robot.paper.theta)


def test_geometry_loads(robot):
    r = load_model()
    assert r.visual_model is not None and r.visual_model.ngeoms > 0
    assert r.collision_model is not None
    np.testing.assert_array_equal(r.paper.theta, robot.paper.theta)


@pytest.mark.parametrize("g", [MARS_GRAVITY, EARTH_GRAVITY, 0.5])
def test_gravity_scales_G1_G2_only(robot, g):
    expected = TABLE_1_THETA.copy()
    expected[3:5] *= g / LUNAR_GRAVITY
    for r, how in (
        (load_model(gravity=g, with_geometry=False), "load_model(gravity=g)"),
        (robot.with_gravity(g), "with_gravity(g)"),
    ):
        assert_theta(r.paper.theta, expected, f"{how} with {g=}")
        assert r.paper.constants.g == g and r.gravity == g
        np.testing.assert_allclose(r.model.gravity.linear, [0, 0, -g])
    # the original is untouched
    assert_theta(robot.paper.theta, TABLE_1_THETA, "robot after with_gravity")
    np.testing.assert_allclose(robot.model.gravity.linear, [0, 0, -LUNAR_GRAVITY])


def test_mars_gravity_value():
    assert MARS_GRAVITY == 3.721


@pytest.mark.parametrize("m_reg", [0.0, 1.0, 3.0, 7.5])
def test_with_regolith_mass(robot, m_reg):
    r = robot.with_payload_masses({"regolith": m_reg})
    assert_theta(
        r.paper.theta,
        theta_from_physical(5.0, 5.0 + m_reg, 0.3, 0.092, 1.65, fv=(1.3, 1.1), fs=(0.2, 0.4)),
        f"with_payload_masses(regolith={m_reg})",
    )
    assert r.paper.m_reg == pytest.approx(m_reg, abs=1e-15)
    assert r.paper.m2 == pytest.approx(5.0 + m_reg, rel=1e-15)
    assert r.paper.constants.m_ex == pytest.approx(5.0, rel=1e-15)
    c = r.paper.constants
    assert c.m1 == 5.0 and c.a1 == pytest.approx(0.3, rel=1e-15)
    assert r.payload_masses() == {"regolith": pytest.approx(m_reg, abs=1e-15)}
    assert_theta(robot.paper.theta, TABLE_1_THETA, "robot after with_payload_masses")


def test_with_regolith_mass_then_gravity_commute(robot):
    a = robot.with_payload_masses({"regolith": 2.0}).with_gravity(MARS_GRAVITY)
    b = robot.with_gravity(MARS_GRAVITY).with_payload_masses({"regolith": 2.0})
    assert_theta(a.paper.theta, b.paper.theta, "regolith then gravity vs gravity then regolith")


def test_with_regolith_mass_needs_regolith_link(double_pendulum):
    assert double_pendulum.payload_links == ()
    with pytest.raises(UrdfError, match="'regolith' is not a payload link"):
        double_pendulum.with_payload_masses({"regolith": 1.0})


# --- variants with θ by hand --------------------------------------------------------------------


def inertia_variant_expected(v: uf.InertiaVariant, g: float = LUNAR_GRAVITY, m_reg=None):
    """θ and constants of :func:`urdf_factory.inertia_variant`, by hand (world frame, q = 0)."""
    m_reg = v.m_reg if m_reg is None else m_reg
    R = uf.rpy_matrix(v.motor_rpy)
    motor_I_arm = R @ v.motor_inertia_c() @ R.T  # the motor's inertia in the arm's frame
    I_arm = uf.inertia_about_axis(v.m_arm, v.arm_inertia_c(), (v.lc_arm, 0, 0), Y_AXIS)
    I_motor = uf.inertia_about_axis(v.m_motor, motor_I_arm, v.motor_xyz, Y_AXIS)
    I_drum = uf.inertia_about_axis(v.m_drum, v.drum_inertia_c(), (v.c_drum, 0, 0), Y_AXIS)
    reg_I_c = uf.sphere_inertia(m_reg, v.r_reg)  # the regolith keeps its radius
    I_reg = uf.inertia_about_axis(m_reg, reg_I_c, (v.a_reg, 0, 0), Y_AXIS)
    m1 = v.m_arm + v.m_motor
    m1_lc1 = v.m_arm * v.lc_arm + v.m_motor * v.motor_xyz[0]
    m2 = v.m_drum + m_reg
    m2_c2 = v.m_drum * v.c_drum + m_reg * v.a_reg
    theta = hand_theta(
        I1=I_arm + I_motor,
        I2=I_drum + I_reg,
        m1_lc1=m1_lc1,
        m2=m2,
        c2=m2_c2 / m2,
        a1=v.a1,
        g=g,
        fv=v.fv,
        fs=v.fs,
    )
    constants = {
        "m1": m1,
        "a1": v.a1,
        "m_ex": v.m_drum,
        "g": g,
        "m1_lc1": m1_lc1,
        "I1": I_arm + I_motor,
        "drum_first_moment": v.m_drum * v.c_drum,
        "drum_inertia": I_drum,
    }
    return theta, constants, m2


def test_inertia_variant_theta_by_hand(inertia_robot):
    """Box arm + rotated cylinder motor (fixed link) + cylinder drum + sphere regolith."""
    v = uf.InertiaVariant()
    theta, constants, m2 = inertia_variant_expected(v)
    view = inertia_robot.paper
    assert_theta(view.theta, theta, "inertia variant vs hand computation")
    for name, value in constants.items():
        got = getattr(view.constants, name)
        assert got == pytest.approx(value, rel=RTOL_THETA), f"constants.{name}: {got} vs {value}"
    assert view.m2 == pytest.approx(m2, rel=RTOL_THETA)
    assert view.m_reg == pytest.approx(v.m_reg, rel=RTOL_THETA)
    # Real inertias make p1 > (m1 + m2) a1² + m2 a2² of any point-mass reading.
    assert view.structure_residual < 1e-12


def test_inertia_variant_regolith_and_gravity(inertia_robot):
    v = uf.InertiaVariant()
    r = inertia_robot.with_payload_masses({"regolith": 1.0}).with_gravity(MARS_GRAVITY)
    theta, constants, m2 = inertia_variant_expected(v, g=MARS_GRAVITY, m_reg=1.0)
    assert_theta(r.paper.theta, theta, "inertia variant, m_reg = 1, Mars, vs hand computation")
    assert r.paper.m2 == pytest.approx(m2, rel=RTOL_THETA)
    assert r.paper.constants.drum_inertia == pytest.approx(
        constants["drum_inertia"], rel=RTOL_THETA
    )


def test_inertia_variant_from_file(inertia_robot, write_urdf):
    path = write_urdf(uf.inertia_variant(), "variant.urdf")
    r = load_model(path, with_geometry=False)
    assert r.urdf_path == path
    assert_theta(r.paper.theta, inertia_robot.paper.theta, "variant from file vs from string")


def test_rotated_joint_frames_theta_by_hand():
    """Axes ``0 0 1`` in joint frames rotated by rpy = (π/2, 0, 0): local z is world −y.

    The hand computation is done in world coordinates, where the arm is the same box along +x
    and the drum the same cylinder about −y as in the unrotated variant.
    """
    v = uf.InertiaVariant()
    r = load_model(urdf_string=uf.rotated_frame_variant(v), with_geometry=False)
    I_arm = uf.inertia_about_axis(v.m_arm, v.arm_inertia_c(), (v.lc_arm, 0, 0), Y_AXIS)
    I_drum = uf.inertia_about_axis(v.m_drum, v.drum_inertia_c(), (v.c_drum, 0, 0), Y_AXIS)
    I_reg = uf.inertia_about_axis(v.m_reg, v.reg_inertia_c(), (v.a_reg, 0, 0), Y_AXIS)
    m2 = v.m_drum + v.m_reg
    expected = hand_theta(
        I1=I_arm,
        I2=I_drum + I_reg,
        m1_lc1=v.m_arm * v.lc_arm,
        m2=m2,
        c2=(v.m_drum * v.c_drum + v.m_reg * v.a_reg) / m2,
        a1=v.a1,
        g=LUNAR_GRAVITY,
        fv=v.fv,
        fs=v.fs,
    )
    th = r.paper.theta
    assert_theta(th, expected, "rpy-rotated joint frames vs hand computation")
    # Conventions: positive q1 lifts the arm (G1 > 0), drum CoM pointing outwards (p3 > 0).
    assert th[3] > 0 and th[4] > 0 and th[2] > 0
    G = paper.gravity_vector(th, np.array([0.0, 0.0]))
    assert G[0] > 0


@pytest.mark.parametrize("yaw", [0.7, -2.0, math.pi])
def test_yawed_robot_has_same_theta(robot, yaw):
    """Turning the whole robot about the vertical changes nothing (axis stays horizontal)."""
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", rpy=(0, 0, yaw))
    r = load_model(urdf_string=uf.to_string(u), with_geometry=False)
    assert_theta(r.paper.theta, robot.paper.theta, f"robot yawed by {yaw} rad")


def test_pitched_arm_loads_with_suggested_q_offset(robot):
    """An arm lifted 0.3 rad at q_urdf = 0 loads but is refused the paper's θ, and has it with
    the q_offset suggested."""
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", rpy=(0, -0.3, 0))
    text = uf.to_string(u)
    pitched = load_model(urdf_string=text, with_geometry=False)
    assert pitched.paper is None
    with pytest.raises(GravityPlaneError, match=r"q_offset = \(0\.300000, 0\.000000\)"):
        pitched.require_paper()
    r = load_model(urdf_string=text, q_offset=(0.3, 0.0), with_geometry=False)
    assert_theta(r.paper.theta, robot.paper.theta, "pitched arm with q_offset = (0.3, 0)")
    np.testing.assert_allclose(r.config(np.array([0.3, 0.0])), [0.0, 0.0])
    np.testing.assert_allclose(r.coordinates(np.array([0.0, 0.0])), [0.3, 0.0])


def test_drum_com_rotated_loads_with_q2_offset(robot):
    """A drum whose CoM (and regolith) sits 30° below the arm's line at q2_urdf = 0 is refused
    (OffAxisMassError suggesting q_offset) and loads with q_offset = (0, −30°), giving
    Table 1's θ (q_paper = q_urdf + q_offset)."""
    ang = math.radians(30.0)
    u = uf.shipped()
    # rotating the CoM by −ang about −y is +ang about +y: x → (cos, 0, −sin)
    com = (0.092 * math.cos(ang), 0.0, -0.092 * math.sin(ang))
    uf.set_inertial(u, "drum", 5.0, com)
    uf.set_joint(u, "regolith_joint", xyz=com)
    text = uf.to_string(u)
    rotated = load_model(urdf_string=text, with_geometry=False)
    with pytest.raises(OffAxisMassError, match=rf"q_offset = \(0\.000000, {-ang:.6f}\)"):
        rotated.require_paper()
    r = load_model(urdf_string=text, q_offset=(0.0, -ang), with_geometry=False)
    assert_theta(r.paper.theta, robot.paper.theta, "rotated drum CoM with q2 offset")


# --- the double pendulum of example-robot-data ------------------------------------------------


def double_pendulum_expected(g: float):
    """θ of the double pendulum from its URDF's numbers (read with yourdfpy), by hand."""
    u = uf.load(uf.DOUBLE_PENDULUM_URDF)
    j1, j2 = uf.joint(u, "joint1"), uf.joint(u, "joint2")
    l1, l2 = uf.link(u, "link1"), uf.link(u, "link2")
    axis = np.asarray(j1.axis, float)
    np.testing.assert_array_equal(axis, j2.axis)
    np.testing.assert_array_equal(j2.origin[:3, :3], np.eye(3))  # frames parallel at q2 = 0
    r12 = j2.origin[:3, 3]
    r_perp = r12 - (r12 @ axis) * axis
    a1 = float(np.linalg.norm(r_perp))
    e = r_perp / a1  # the arm's line (joint1 frame)

    def body(link):
        R = link.inertial.origin[:3, :3]
        c = link.inertial.origin[:3, 3]
        m = float(link.inertial.mass)
        return m, c, uf.inertia_about_axis(m, R @ link.inertial.inertia @ R.T, c, axis)

    m1, c1, I1 = body(l1)
    m2, c2, I2 = body(l2)
    fv = (float(j1.dynamics.damping), float(j2.dynamics.damping))
    theta = hand_theta(
        I1=I1, I2=I2, m1_lc1=m1 * (c1 @ e), m2=m2, c2=c2 @ e, a1=a1, g=g, fv=fv, fs=(0.0, 0.0)
    )
    return theta, {"m1": m1, "a1": a1, "m_ex": m2, "m1_lc1": m1 * (c1 @ e), "I1": I1}


def test_double_pendulum_theta_by_hand(double_pendulum):
    theta, constants = double_pendulum_expected(9.81)
    view = double_pendulum.paper
    assert_theta(view.theta, theta, "double pendulum vs hand computation")
    # spelled out for p2: Ixx2 + m2 (y2² + z2²) about joint2's x axis
    p2 = 0.0011753 + 0.33238 * (1.9371e-10**2 + 0.10088**2)
    assert view.theta[1] == pytest.approx(p2, rel=RTOL_THETA)
    for name, value in constants.items():
        got = getattr(view.constants, name)
        assert got == pytest.approx(value, rel=RTOL_THETA), f"constants.{name}: {got} vs {value}"
    assert view.constants.g == 9.81
    assert view.m_reg == 0.0 and view.regolith_link is None
    assert double_pendulum.joint_names == view.joint_names == ("joint1", "joint2")
    np.testing.assert_allclose(double_pendulum.q_offset, [math.pi / 2, 0.0])
    # off-line CoMs of 6e-5 rad: accepted, with a small (documented) structure residual
    assert 1e-7 < view.structure_residual < 1e-4


def test_double_pendulum_without_offset_is_refused():
    hanging = load_model(uf.DOUBLE_PENDULUM_URDF, 9.81, with_geometry=False)
    assert hanging.paper is None
    with pytest.raises(GravityPlaneError, match="q_offset") as info:
        hanging.require_paper()
    err = info.value
    assert err.joint == "joint1"
    assert "1.570796" in str(err), str(err)  # the offset to use
    assert err.value == pytest.approx(-math.pi / 2, abs=1e-9)
    assert err.path == uf.DOUBLE_PENDULUM_URDF
    assert isinstance(err, ValueError)


# --- the model layer: any fixed-base URDF ------------------------------------------------------

RTOL_DYNAMICS = 1e-12
"""Relative error of torques through two routes of the same float64 dynamics (Pinocchio's
rnea against Y θ or a closed form)."""
UR5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
PANDA = example_robot_urdf("panda_description/urdf/panda.urdf")


def rel(actual, expected) -> float:
    return float(np.abs(actual - expected).max() / max(np.abs(expected).max(), 1e-300))


def rnea(robot, q, dq, ddq) -> np.ndarray:
    """Pinocchio's rnea through robot.config, plus the URDF's friction."""
    m = robot.model
    tau = pin.rnea(m, m.createData(), robot.config(q), dq, ddq)
    return np.array(tau) + np.asarray(m.damping) * dq + np.asarray(m.friction) * np.sign(dq)


def test_bare_shipped_name_resolves(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no such file here: the shipped one
    r = load_model("rassor_full.urdf", with_geometry=False)
    assert r.urdf_path == urdf_path("rassor_full.urdf")
    assert r.name == "rassor_full.urdf"
    local = tmp_path / "rassor_full.urdf"  # a file of that name here wins
    local.write_text(uf.SHIPPED_URDF.read_text(encoding="utf-8"), encoding="utf-8")
    assert load_model("rassor_full.urdf", with_geometry=False).urdf_path == local


def test_continuous_drum_joint(robot, states):
    """A drum joint of type ``continuous`` loads: Pinocchio's configuration of it is
    (cos q2, sin q2), its angle is unbounded, its dynamics are the revolute drum's (the paper's
    closed form with Table 1's θ), its paper θ is the revolute drum's, and Y1 θ (paper θ and
    base parameters) equals rnea + friction through robot.config."""
    r = load_model(urdf_string=uf.continuous_drum(), with_geometry=False)
    assert r.joint_types == ("revolute", "continuous") and r.has_continuous
    assert r.model.nq == 3 and r.nv == 2
    assert r.joint_units == ("rad", "rad")
    lo, hi = r.position_limits
    assert lo[1] == -math.inf and hi[1] == math.inf
    np.testing.assert_allclose([lo[0], hi[0]], [-0.5236, 2.618])
    for q in (
        np.array([0.3, 0.0]),
        np.array([-0.2, 2.5]),
        np.array([1.0, 7.0]),
        np.array([0, -40.0]),
    ):
        np.testing.assert_allclose(r.config(q), [q[0], math.cos(q[1]), math.sin(q[1])], atol=1e-15)
        back = r.coordinates(r.config(q))
        assert back[0] == q[0]
        assert math.isclose(math.remainder(back[1] - q[1], 2 * math.pi), 0.0, abs_tol=1e-12)
    np.testing.assert_array_equal(r.configs(np.array([[0.3, 7.0]])), [r.config([0.3, 7.0])])
    shifted = load_model(urdf_string=uf.continuous_drum(), q_offset=(0.0, 0.4), with_geometry=False)
    np.testing.assert_allclose(shifted.config([0.1, 1.4]), [0.1, math.cos(1.0), math.sin(1.0)])
    assert default_parameterization(r).kind == "paper"
    np.testing.assert_array_equal(r.require_paper().theta, robot.require_paper().theta)
    for param in (default_parameterization(r), base_parameterization(r)):
        reg = Regressor(r, param)
        theta = param.theta_of(r)
        for q, dq, ddq in states[:8]:
            for q2 in (q, q + np.array([0.0, 4 * math.pi])):  # past ±π: no wrapping needed
                tau = rnea(r, q2, dq, ddq)
                assert rel(reg.Y1(q2, dq, ddq) @ theta, tau) < RTOL_DYNAMICS, f"{q2=}"
                assert rel(tau, rnea(robot, q, dq, ddq)) < RTOL_DYNAMICS, "vs the revolute drum"
                ref = paper.Y1(q, dq, ddq) @ TABLE_1_THETA
                np.testing.assert_allclose(tau, ref, rtol=0, atol=1e-10, err_msg=f"{q2=}")


def test_ur5_loads_with_its_ros_blocks_ignored():
    """example-robot-data's UR5: six revolute joints; its <transmission> and <gazebo> blocks
    are ignored and listed; no payload link; the model is Pinocchio's own reading of the
    file; not of the paper's structure."""
    r = load_model(UR5, 9.81, with_geometry=False)
    assert r.joint_names == (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    )
    assert r.joint_types == ("revolute",) * 6
    transmissions = [x for x in r.ignored if x.startswith("transmission")]
    assert transmissions == [
        f"transmission {j.removesuffix('_joint')}_trans" for j in r.joint_names
    ]
    assert "gazebo" in r.ignored
    assert set(r.ignored) == {"gazebo", *transmissions}
    assert r.payload_links == () and r.payload_masses() == {}
    ref = pin.buildModelFromUrdf(str(UR5))
    assert ref.nv == r.nv
    for j in range(1, ref.njoints):
        np.testing.assert_allclose(
            r.model.inertias[j].toDynamicParameters(),
            ref.inertias[j].toDynamicParameters(),
            rtol=1e-14,
            atol=1e-15,
        )
        assert r.model.jointPlacements[j].isApprox(ref.jointPlacements[j])
    np.testing.assert_allclose(r.effort_limit, ref.effortLimit)
    assert r.paper is None
    with pytest.raises(JointStructureError, match="found 6 actuated joints"):
        r.require_paper()


def test_ur5_geometry_loads_from_example_robot_data():
    r = load_model(UR5, 9.81)
    assert r.visual_model is not None and r.visual_model.ngeoms > 0, r.notes
    assert r.collision_model is not None


def test_panda_is_refused_for_its_mimic_finger():
    with pytest.raises(JointStructureError, match="mimic") as info:
        load_model(PANDA, 9.81, with_geometry=False)
    err = info.value
    assert "joint 'panda_finger_joint2' mimics joint 'panda_finger_joint1'" in str(err)
    assert err.joints == ("panda_finger_joint2",)
    assert err.path == PANDA and isinstance(err, ValueError)


def test_prismatic_joint_robot(states):
    """A vertical prismatic lift carrying a pendulum: rnea and Y1 θ (base parameters) equal
    the Lagrange equations of urdf_factory.PrismaticLift."""
    v = uf.PrismaticLift()
    g = EARTH_GRAVITY
    r = load_model(urdf_string=uf.prismatic_lift(v), gravity=g, with_geometry=False)
    assert r.joint_types == ("prismatic", "revolute")
    assert r.joint_units == ("m", "rad")
    np.testing.assert_allclose(r.position_limits[0], [-0.4, -3.0])
    param = default_parameterization(r)
    assert param.kind == "base" and r.paper is None
    assert param.units[param.n_rigid :] == ("N*s/m", "N*m*s/rad", "N", "N*m")
    reg = Regressor(r)
    theta = param.theta_of(r)
    for q, dq, ddq in states:
        q = np.array([0.3 * math.sin(q[0]), q[1]])  # within the lift's range
        F = np.array(v.fv) * dq + np.array(v.fs) * np.sign(dq)
        ref = v.torque(q, dq, ddq, g) + F
        assert rel(rnea(r, q, dq, ddq), ref) < RTOL_DYNAMICS, f"rnea: {q=}"
        assert rel(reg.Y1(q, dq, ddq) @ theta, ref) < RTOL_DYNAMICS, f"Y1 θ: {q=}"
    with pytest.raises(JointStructureError, match="'lift_joint' is 'prismatic'"):
        r.require_paper()


@pytest.mark.parametrize("kind", ["revolute", "continuous", "prismatic"])
def test_one_joint_robot_loads(kind):
    """A robot of one joint (N = 1) loads, and Y1 θ is its rnea + friction."""
    r = load_model(urdf_string=uf.ONE_JOINT.format(kind=kind), with_geometry=False)
    assert r.joint_types == (kind,) and r.nv == 1
    reg = Regressor(r)
    theta = reg.param.theta_of(r)
    for q, dq, ddq in ((0.3, 0.5, -1.0), (-0.7, -1.5, 2.0)):
        q, dq, ddq = np.array([q]), np.array([dq]), np.array([ddq])
        assert rel(reg.Y1(q, dq, ddq) @ theta, rnea(r, q, dq, ddq)) < RTOL_DYNAMICS


# --- payload links ---------------------------------------------------------------------------


def payload_named_variant() -> str:
    """The shipped arm with more fixed links: ``tool_payload`` on the drum, ``scoop`` on the
    regolith (two fixed joints below the drum), ``payloads`` and ``regolith_bin`` on the arm,
    ``stand`` on the base."""
    u = uf.shipped()
    uf.add_link(
        u,
        "tool_payload",
        "drum",
        xyz=(0.05, 0.02, -0.03),
        rpy=(0.2, -0.4, 1.1),
        mass=0.4,
        com=(0.01, 0.0, 0.02),
        inertia=np.diag([1e-3, 2e-3, 2.5e-3]),
    )
    uf.add_link(
        u,
        "scoop",
        "regolith",
        xyz=(0.02, 0.0, 0.01),
        rpy=(0.0, 0.3, 0.0),
        mass=0.2,
        com=(0.0, 0.01, 0.0),
        inertia=np.diag([4e-4, 3e-4, 5e-4]),
    )
    uf.add_link(u, "payloads", "arm", xyz=(0.1, 0, 0), mass=0.1)
    uf.add_link(u, "regolith_bin", "arm", xyz=(0.2, 0, 0), mass=0.1)
    uf.add_link(u, "stand", "base_link", xyz=(0, 0, 0.1), mass=2.0)
    return uf.to_string(u)


def test_default_payload_links():
    """Fixed links named ``regolith``/``payload`` or ending ``_regolith``/``_payload``, in file
    order; not ``payloads``, ``regolith_bin``, nor a link fixed to the world."""
    assert load_model(with_geometry=False).payload_links == ("regolith",)
    full = load_model("rassor_full.urdf", with_geometry=False)
    assert full.payload_links == ("front_regolith", "rear_regolith")
    assert [p.body for p in full.payloads] == [2, 4]
    assert load_model("excavator_3dof.urdf", 9.81, with_geometry=False).payload_links == (
        "payload",
    )
    r = load_model(urdf_string=payload_named_variant(), with_geometry=False)
    assert r.payload_links == ("regolith", "tool_payload")
    assert (
        load_model(
            urdf_string=payload_named_variant(), payload_links=[], with_geometry=False
        ).payloads
        == ()
    )
    # a link called payload that moves is not a payload link
    u = uf.shipped()
    uf.add_link(
        u, "payload", "drum", joint_type="revolute", axis=(0, -1, 0), mass=0.5, com=(0.05, 0, 0)
    )
    assert load_model(urdf_string=uf.to_string(u), with_geometry=False).payload_links == (
        "regolith",
    )


def test_payload_link_through_fixed_joints():
    """A payload link two fixed joints below the drum is carried by the drum body, at the
    composed placement, with its own URDF parameters; the drum body's π is the sum."""
    r = load_model(
        urdf_string=payload_named_variant(),
        payload_links=["scoop", "tool_payload"],
        with_geometry=False,
    )
    assert r.payload_links == ("scoop", "tool_payload")
    scoop = r.payload("scoop")
    assert scoop.body == 2 and scoop.mass == pytest.approx(0.2)
    T = uf.transform((0.092, 0, 0)) @ uf.transform((0.02, 0.0, 0.01), (0.0, 0.3, 0.0))
    np.testing.assert_allclose(scoop.placement.homogeneous, T, atol=1e-15)
    own = pin.Inertia(0.2, np.array([0.0, 0.01, 0.0]), np.diag([4e-4, 3e-4, 5e-4]))
    np.testing.assert_allclose(scoop.nominal, own.toDynamicParameters(), atol=1e-15)
    # the drum body: drum link (point mass 5 kg at 0.092) + regolith (3 kg at 0.092) + both
    drum = pin.Inertia(5.0, np.array([0.092, 0, 0]), np.zeros((3, 3)))
    regolith = pin.Inertia(3.0, np.array([0.092, 0, 0]), np.zeros((3, 3)))
    total = drum.toDynamicParameters() + regolith.toDynamicParameters()
    total = total + scoop.body_parameters(0.2)
    total = total + r.payload("tool_payload").body_parameters(0.4)
    np.testing.assert_allclose(r.pi[10:], total, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    ("links", "pattern"),
    [
        (["bucket"], r"no link named 'bucket'.*'regolith'"),
        (["drum"], r"'drum' is the child of a moving joint"),
        (["base_link"], r"'base_link' is fixed to the world"),
        (["stand"], r"'stand' is fixed to the world"),
    ],
)
def test_bad_payload_links(links, pattern):
    with pytest.raises(UrdfError, match=pattern) as info:
        load_model(urdf_string=payload_named_variant(), payload_links=links, with_geometry=False)
    assert isinstance(info.value, ValueError)


def test_with_payload_masses_is_the_edited_urdf(inertia_robot):
    """Setting a payload's mass equals loading the URDF with that link's mass set and its
    inertia scaled (centre of mass kept); the robot it came from is untouched."""
    v = uf.InertiaVariant()
    for m in (0.0, 1.0, 6.0):
        u = uf.load_string(uf.inertia_variant())
        uf.set_inertial(u, "regolith", m, (0, 0, 0), uf.sphere_inertia(m, v.r_reg))
        ref = load_model(urdf_string=uf.to_string(u), with_geometry=False)
        r = inertia_robot.with_payload_masses({"regolith": m})
        np.testing.assert_allclose(r.pi, ref.pi, rtol=1e-12, atol=1e-15, err_msg=f"{m=}")
        assert r.payload_masses() == pytest.approx({"regolith": m})
        np.testing.assert_allclose(r.paper.theta, ref.paper.theta, rtol=1e-12, atol=1e-15)
        assert r.gravity == inertia_robot.gravity and r.payload_links == ("regolith",)
    assert inertia_robot.payload_masses() == pytest.approx({"regolith": v.m_reg})


def test_with_payload_masses_of_two_payloads():
    full = load_model("rassor_full.urdf", with_geometry=False)
    r = full.with_payload_masses({"front_regolith": 1.0, "rear_regolith": 2.0})
    assert r.payload_masses() == pytest.approx({"front_regolith": 1.0, "rear_regolith": 2.0})
    dm = [r.model.inertias[j].mass - full.model.inertias[j].mass for j in range(1, 5)]
    np.testing.assert_allclose(dm, [0.0, -2.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_array_equal(r.pi[:10], full.pi[:10])
    np.testing.assert_array_equal(r.pi[20:30], full.pi[20:30])


def test_with_payload_masses_round_trip_through_empty():
    """Emptying a payload and filling it again restores the robot: the link's centre of mass
    and inertia per kilogram are kept through 0 kg (a payload off its link's origin, with its
    own inertia)."""
    r = load_model(urdf_string=payload_named_variant(), with_geometry=False)
    m = r.payload("tool_payload").mass
    back = r.with_payload_masses({"tool_payload": 0.0}).with_payload_masses({"tool_payload": m})
    np.testing.assert_allclose(back.pi, r.pi, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(
        back.payload("tool_payload").per_kg(), r.payload("tool_payload").per_kg(), atol=1e-15
    )


@pytest.mark.parametrize("m", [-1.0, float("nan"), float("inf"), True, "3"])
def test_bad_payload_mass(robot, m):
    with pytest.raises(NonPhysicalParameterError, match="payload mass of 'regolith'") as info:
        robot.with_payload_masses({"regolith": m})
    assert info.value.name == "regolith"
    assert info.value.value is m or (isinstance(m, float) and math.isnan(info.value.value))
    with pytest.raises(UrdfError, match="'bucket' is not a payload link"):
        robot.with_payload_masses({"bucket": 1.0})
    assert robot.payload_masses() == pytest.approx({"regolith": 3.0})


# --- robots of another structure: loaded, refused the paper's θ --------------------------------


def _off_axis_drum() -> str:
    u = uf.shipped()
    uf.set_inertial(u, "drum", 5.0, (0.092, 0, 0.005))
    uf.set_joint(u, "regolith_joint", xyz=(0.092, 0, 0.005))
    return uf.to_string(u)


def _skew_drum_axis() -> str:
    u = uf.shipped()
    uf.set_joint(u, "drum_joint", axis=(0, 0, 1))
    return uf.to_string(u)


def _vertical_axes() -> str:
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", axis=(0, 0, 1))
    uf.set_joint(u, "drum_joint", axis=(0, 0, 1))
    return uf.to_string(u)


OTHER_STRUCTURES = {
    "rassor_full": (
        lambda: load_model("rassor_full.urdf", with_geometry=False),
        JointStructureError,
        "found 4 actuated joints",
    ),
    "excavator_3dof": (
        lambda: load_model("excavator_3dof.urdf", 9.81, with_geometry=False),
        JointStructureError,
        "found 3 actuated joints",
    ),
    "off_axis_drum": (
        lambda: load_model(urdf_string=_off_axis_drum(), with_geometry=False),
        OffAxisMassError,
        "centre of mass is 0.005 m off the arm's line",
    ),
    "skew_drum_axis": (
        lambda: load_model(urdf_string=_skew_drum_axis(), with_geometry=False),
        AxisError,
        "not parallel",
    ),
    "vertical_axes": (
        lambda: load_model(urdf_string=_vertical_axes(), with_geometry=False),
        GravityPlaneError,
        "not horizontal",
    ),
}


@pytest.mark.parametrize("name", list(OTHER_STRUCTURES))
def test_other_structures_load_but_refuse_the_paper(name, states):
    """A robot of another structure loads (robot.paper is None), works through its base
    parameters (Y1 θ = rnea + friction), and require_paper() / the paper's parameterization
    raise the structure error that says why."""
    build, error, fragment = OTHER_STRUCTURES[name]
    r = build()
    assert r.paper is None
    with pytest.raises(error, match=fragment):
        r.require_paper()
    with pytest.raises(error, match=fragment):
        paper_parameterization(r)
    param = default_parameterization(r)
    assert param.kind == "base"
    reg = Regressor(r)
    theta = param.theta_of(r)
    rng = np.random.default_rng(1)
    for q, dq, ddq in states[:5]:
        q, dq, ddq = (np.resize(x, r.nv) * rng.uniform(0.5, 1.0, r.nv) for x in (q, dq, ddq))
        assert rel(reg.Y1(q, dq, ddq) @ theta, rnea(r, q, dq, ddq)) < RTOL_DYNAMICS
