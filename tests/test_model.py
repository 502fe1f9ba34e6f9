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
import pytest
import urdf_factory as uf

from rassor_pin.dynamics import paper
from rassor_pin.exceptions import (
    GravityPlaneError,
    OffAxisMassError,
    UrdfError,
)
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
    assert_theta(robot.theta, TABLE_1_THETA, "shipped URDF vs Table 1")
    assert robot.theta_dict() == pytest.approx(TABLE_1, rel=RTOL_THETA, abs=0)


def test_shipped_known_constants(robot):
    c = robot.constants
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
    assert robot.m_reg == pytest.approx(3.0, rel=RTOL_THETA)
    assert robot.m2 == pytest.approx(8.0, rel=RTOL_THETA)
    assert robot.gravity == 1.65 == LUNAR_GRAVITY
    assert robot.joint_names == ("arm_joint", "drum_joint")
    assert robot.link_names == ("arm", "drum")
    assert robot.regolith_link == "regolith"
    np.testing.assert_array_equal(robot.q_offset, [0.0, 0.0])
    np.testing.assert_array_equal(robot.effort_limit, [80.0, 80.0])
    np.testing.assert_array_equal(robot.velocity_limit, [2.0, 4.0])
    np.testing.assert_allclose(robot.position_limits[0], [-0.5236, -6.2832])
    np.testing.assert_allclose(robot.position_limits[1], [2.618, 6.2832])
    assert robot.structure_residual < 1e-12
    np.testing.assert_allclose(robot.model.gravity.linear, [0, 0, -1.65])


def test_shipped_theta_is_point_mass_formula(robot):
    """The paper's definitions after eqs (2) and (4) with Table 1's masses and lengths."""
    assert_theta(
        robot.theta,
        theta_from_physical(5.0, 8.0, 0.3, 0.092, 1.65, fv=(1.3, 1.1), fs=(0.2, 0.4)),
        "theta_from_physical(m1=5, m2=8, a1=0.3, a2=0.092, g=1.65)",
    )


def test_eq17_recovers_regolith_mass(robot):
    """m_reg = G2² / (p2 g²) − m_ex (eq. 17) from the true θ."""
    p2, G2 = robot.theta[1], robot.theta[4]
    m_reg = G2**2 / (p2 * robot.constants.g**2) - robot.constants.m_ex
    assert m_reg == pytest.approx(robot.m_reg, rel=1e-12)


def test_default_load_equals_explicit_path(robot):
    r = load_model(uf.SHIPPED_URDF, with_geometry=False)
    assert r.urdf_path == uf.SHIPPED_URDF
    np.testing.assert_array_equal(r.theta, robot.theta)


def test_geometry_loads(robot):
    r = load_model()
    assert r.visual_model is not None and r.visual_model.ngeoms > 0
    assert r.collision_model is not None
    np.testing.assert_array_equal(r.theta, robot.theta)


@pytest.mark.parametrize("g", [MARS_GRAVITY, EARTH_GRAVITY, 0.5])
def test_gravity_scales_G1_G2_only(robot, g):
    expected = TABLE_1_THETA.copy()
    expected[3:5] *= g / LUNAR_GRAVITY
    for r, how in (
        (load_model(gravity=g, with_geometry=False), "load_model(gravity=g)"),
        (robot.with_gravity(g), "with_gravity(g)"),
    ):
        assert_theta(r.theta, expected, f"{how} with {g=}")
        assert r.constants.g == g and r.gravity == g
        np.testing.assert_allclose(r.model.gravity.linear, [0, 0, -g])
    # the original is untouched
    assert_theta(robot.theta, TABLE_1_THETA, "robot after with_gravity")
    np.testing.assert_allclose(robot.model.gravity.linear, [0, 0, -LUNAR_GRAVITY])


def test_mars_gravity_value():
    assert MARS_GRAVITY == 3.721


@pytest.mark.parametrize("m_reg", [0.0, 1.0, 3.0, 7.5])
def test_with_regolith_mass(robot, m_reg):
    r = robot.with_regolith_mass(m_reg)
    assert_theta(
        r.theta,
        theta_from_physical(5.0, 5.0 + m_reg, 0.3, 0.092, 1.65, fv=(1.3, 1.1), fs=(0.2, 0.4)),
        f"with_regolith_mass({m_reg})",
    )
    assert r.m_reg == pytest.approx(m_reg, abs=1e-15)
    assert r.m2 == pytest.approx(5.0 + m_reg, rel=1e-15)
    assert r.constants.m_ex == pytest.approx(5.0, rel=1e-15)
    assert r.constants.m1 == 5.0 and r.constants.a1 == pytest.approx(0.3, rel=1e-15)
    assert_theta(robot.theta, TABLE_1_THETA, "robot after with_regolith_mass")


def test_with_regolith_mass_then_gravity_commute(robot):
    a = robot.with_regolith_mass(2.0).with_gravity(MARS_GRAVITY)
    b = robot.with_gravity(MARS_GRAVITY).with_regolith_mass(2.0)
    assert_theta(a.theta, b.theta, "regolith then gravity vs gravity then regolith")


def test_with_regolith_mass_needs_regolith_link(double_pendulum):
    with pytest.raises(UrdfError, match="regolith"):
        double_pendulum.with_regolith_mass(1.0)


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
    assert_theta(inertia_robot.theta, theta, "inertia variant vs hand computation")
    for name, value in constants.items():
        got = getattr(inertia_robot.constants, name)
        assert got == pytest.approx(value, rel=RTOL_THETA), f"constants.{name}: {got} vs {value}"
    assert inertia_robot.m2 == pytest.approx(m2, rel=RTOL_THETA)
    assert inertia_robot.m_reg == pytest.approx(v.m_reg, rel=RTOL_THETA)
    # Real inertias make p1 > (m1 + m2) a1² + m2 a2² of any point-mass reading.
    assert inertia_robot.structure_residual < 1e-12


def test_inertia_variant_regolith_and_gravity(inertia_robot):
    v = uf.InertiaVariant()
    r = inertia_robot.with_regolith_mass(1.0).with_gravity(MARS_GRAVITY)
    theta, constants, m2 = inertia_variant_expected(v, g=MARS_GRAVITY, m_reg=1.0)
    assert_theta(r.theta, theta, "inertia variant, m_reg = 1, Mars, vs hand computation")
    assert r.m2 == pytest.approx(m2, rel=RTOL_THETA)
    assert r.constants.drum_inertia == pytest.approx(constants["drum_inertia"], rel=RTOL_THETA)


def test_inertia_variant_from_file(inertia_robot, write_urdf):
    path = write_urdf(uf.inertia_variant(), "variant.urdf")
    r = load_model(path, with_geometry=False)
    assert r.urdf_path == path
    assert_theta(r.theta, inertia_robot.theta, "variant from file vs from string")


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
    assert_theta(r.theta, expected, "rpy-rotated joint frames vs hand computation")
    # Conventions: positive q1 lifts the arm (G1 > 0), drum CoM pointing outwards (p3 > 0).
    assert r.theta[3] > 0 and r.theta[4] > 0 and r.theta[2] > 0
    G = paper.gravity_vector(r.theta, np.array([0.0, 0.0]))
    assert G[0] > 0


@pytest.mark.parametrize("yaw", [0.7, -2.0, math.pi])
def test_yawed_robot_has_same_theta(robot, yaw):
    """Turning the whole robot about the vertical changes nothing (axis stays horizontal)."""
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", rpy=(0, 0, yaw))
    r = load_model(urdf_string=uf.to_string(u), with_geometry=False)
    assert_theta(r.theta, robot.theta, f"robot yawed by {yaw} rad")


def test_pitched_arm_loads_with_suggested_q_offset(robot):
    """An arm lifted 0.3 rad at q_urdf = 0 is refused, and loads with the q_offset suggested."""
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", rpy=(0, -0.3, 0))
    text = uf.to_string(u)
    with pytest.raises(GravityPlaneError, match=r"q_offset = \(0\.300000, 0\.000000\)"):
        load_model(urdf_string=text, with_geometry=False)
    r = load_model(urdf_string=text, q_offset=(0.3, 0.0), with_geometry=False)
    assert_theta(r.theta, robot.theta, "pitched arm with q_offset = (0.3, 0)")
    np.testing.assert_allclose(r.to_pinocchio(np.array([0.3, 0.0])), [0.0, 0.0])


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
    with pytest.raises(OffAxisMassError, match=rf"q_offset = \(0\.000000, {-ang:.6f}\)"):
        load_model(urdf_string=text, with_geometry=False)
    r = load_model(urdf_string=text, q_offset=(0.0, -ang), with_geometry=False)
    assert_theta(r.theta, robot.theta, "rotated drum CoM with q2 offset")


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
    assert_theta(double_pendulum.theta, theta, "double pendulum vs hand computation")
    # spelled out for p2: Ixx2 + m2 (y2² + z2²) about joint2's x axis
    p2 = 0.0011753 + 0.33238 * (1.9371e-10**2 + 0.10088**2)
    assert double_pendulum.theta[1] == pytest.approx(p2, rel=RTOL_THETA)
    for name, value in constants.items():
        got = getattr(double_pendulum.constants, name)
        assert got == pytest.approx(value, rel=RTOL_THETA), f"constants.{name}: {got} vs {value}"
    assert double_pendulum.constants.g == 9.81
    assert double_pendulum.m_reg == 0.0 and double_pendulum.regolith_link is None
    assert double_pendulum.joint_names == ("joint1", "joint2")
    np.testing.assert_allclose(double_pendulum.q_offset, [math.pi / 2, 0.0])
    # off-line CoMs of 6e-5 rad: accepted, with a small (documented) structure residual
    assert 1e-7 < double_pendulum.structure_residual < 1e-4


def test_double_pendulum_without_offset_is_refused():
    with pytest.raises(GravityPlaneError, match="q_offset") as info:
        load_model(uf.DOUBLE_PENDULUM_URDF, 9.81, with_geometry=False)
    err = info.value
    assert err.joint == "joint1"
    assert "1.570796" in str(err), str(err)  # the offset to use
    assert err.value == pytest.approx(-math.pi / 2, abs=1e-9)
    assert err.path == uf.DOUBLE_PENDULUM_URDF
    assert isinstance(err, ValueError)
