"""Refusals with a precise error: load_model refuses a file that no robot can be built from
(malformed, missing or non-physical numbers, a moving link without inertia); a robot of
another structure than the paper's loads, and RobotModel.require_paper() refuses it the
paper's θ.

Each case checks the exception's subclass, its attributes, that the message names the joint or
link concerned and says what to change, and that it is a ValueError (bad input).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import urdf_factory as uf

from rassor_pin.exceptions import (
    AxisError,
    GravityPlaneError,
    JointStructureError,
    MissingInertiaError,
    NonPhysicalParameterError,
    OffAxisMassError,
    RassorError,
    UrdfError,
    UrdfMismatchError,
    UrdfParseError,
)
from rassor_pin.model.loading import load_model
from rassor_pin.model.paper_view import TOL_ANGLE

TABLE_1_THETA = np.array([1.237712, 0.067712, 0.2208, 6.435, 1.2144, 1.3, 1.1, 0.2, 0.4])
RTOL_THETA = 1e-12


def load_text(text: str, **kwargs):
    return load_model(urdf_string=text, with_geometry=False, **kwargs)


def load_edited(urdf, **kwargs):
    return load_text(uf.to_string(urdf), **kwargs)


def paper_of_edited(urdf, **kwargs):
    """The paper view of an edited URDF: the robot loads; require_paper() may refuse it."""
    robot = load_edited(urdf, **kwargs)
    try:
        return robot.require_paper()
    except UrdfError:
        assert robot.paper is None
        raise


def check_common(err: Exception, *fragments: str) -> None:
    """A ValueError and a RassorError, whose message contains every fragment."""
    assert isinstance(err, ValueError), type(err).__mro__
    assert isinstance(err, RassorError)
    for fragment in fragments:
        assert fragment in str(err), f"{fragment!r} not in message: {err}"


# --- files and XML ---------------------------------------------------------------------------


def test_truncated_file(write_urdf):
    path = write_urdf(uf.truncated(), "truncated.urdf")
    with pytest.raises(UrdfParseError, match="not well-formed XML at line") as info:
        load_model(path, with_geometry=False)
    check_common(info.value, str(path), "truncated")
    assert info.value.path == path


def test_missing_file(tmp_path):
    path = tmp_path / "nope.urdf"
    with pytest.raises(UrdfParseError, match="no such file") as info:
        load_model(path)
    check_common(info.value, str(path), "give the path of a .urdf file")
    assert info.value.path == path


def test_not_utf8(tmp_path):
    path = tmp_path / "latin.urdf"
    path.write_bytes(b"<robot name='\xff\xfe'/>")
    with pytest.raises(UrdfParseError, match="UTF-8") as info:
        load_model(path)
    check_common(info.value, str(path))


def test_root_not_robot():
    with pytest.raises(UrdfParseError, match=r"root element is <sdf>, not <robot>") as info:
        load_text("<sdf version='1.6'/>")
    check_common(info.value)
    assert info.value.path is None


# --- joint structure -------------------------------------------------------------------------


def test_third_revolute_joint():
    u = uf.shipped()
    uf.add_link(
        u,
        "scoop",
        "drum",
        joint_type="revolute",
        axis=(0, -1, 0),
        xyz=(0.1, 0, 0),
        mass=0.5,
        com=(0.05, 0, 0),  # off its axis: the scoop joint moves a mass
    )
    with pytest.raises(JointStructureError, match="found 3 actuated joints") as info:
        paper_of_edited(u)
    check_common(info.value, "scoop_joint", "exactly two revolute joints in one chain")
    assert info.value.joints == ("arm_joint", "drum_joint", "scoop_joint")


def test_continuous_joints_fit_the_paper():
    """Continuous arm and drum joints are revolute joints without limits: the same θ."""
    u = uf.shipped()
    uf.set_joint(u, "drum_joint", type="continuous")
    uf.set_joint(u, "arm_joint", type="continuous")
    np.testing.assert_array_equal(paper_of_edited(u).theta, paper_of_edited(uf.shipped()).theta)


def test_prismatic_joint():
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", type="prismatic", axis=(1, 0, 0))
    with pytest.raises(JointStructureError, match="'arm_joint' is 'prismatic'") as info:
        paper_of_edited(u)
    check_common(info.value, "needs two revolute joints")
    assert info.value.joints == ("arm_joint",)


def test_joints_not_in_one_chain():
    u = uf.shipped()
    uf.set_joint(u, "drum_joint", parent="base_link")
    with pytest.raises(JointStructureError, match="not in one chain") as info:
        paper_of_edited(u)
    check_common(info.value, "'arm_joint'", "'drum_joint'", "attach the drum joint's parent")
    assert info.value.joints == ("arm_joint", "drum_joint")


def test_drum_axis_on_arm_axis():
    u = uf.shipped()
    uf.set_joint(u, "drum_joint", xyz=(0, 0.2, 0))  # along the axis: arm length 0
    with pytest.raises(JointStructureError, match="coincides") as info:
        paper_of_edited(u)
    check_common(info.value, "'drum_joint'", "must sit at the arm's end")


# --- inertia ---------------------------------------------------------------------------------


def test_missing_inertial_on_drum():
    u = uf.shipped()
    uf.remove_inertial(u, "drum")
    with pytest.raises(MissingInertiaError, match="link 'drum'") as info:
        load_edited(u)
    check_common(info.value, "'drum_joint'", "no <inertial>", "give it <inertial>")
    assert info.value.link == "drum"


def test_missing_inertial_on_arm_from_file(write_urdf):
    u = uf.shipped()
    uf.remove_inertial(u, "arm")
    path = write_urdf(uf.to_string(u))
    with pytest.raises(MissingInertiaError) as info:
        load_model(path, with_geometry=False)
    check_common(info.value, str(path), "link 'arm'", "'arm_joint'")
    assert info.value.link == "arm" and info.value.path == path


# --- axes and the gravity plane --------------------------------------------------------------


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 0, 1), (0, -1, 0.1)])
def test_non_parallel_axes(axis):
    """(The drum gets a rotational inertia: about x its point masses would lie on its axis and
    move nothing, test_drum_axis_through_its_point_masses.)"""
    u = uf.shipped()
    uf.set_inertial(u, "drum", 5.0, (0.092, 0, 0), np.diag([1e-3, 1e-3, 1e-3]))
    uf.set_joint(u, "drum_joint", axis=axis)
    with pytest.raises(AxisError, match=r"joint 'drum_joint'.* not parallel") as info:
        paper_of_edited(u)
    check_common(info.value, "'arm_joint'", "give both joints the same axis")
    assert info.value.joint == "drum_joint"
    np.testing.assert_allclose(info.value.axis, np.asarray(axis) / np.linalg.norm(axis))


def test_drum_axis_through_its_point_masses():
    """A drum turning about the line of its point masses moves no mass (M(q) singular): no
    robot, refused at load."""
    u = uf.shipped()
    uf.set_joint(u, "drum_joint", axis=(1, 0, 0))
    with pytest.raises(MissingInertiaError, match="move no mass or inertia") as info:
        load_edited(u)
    check_common(info.value, "'drum_joint'", "give the moving links their <inertial>")
    assert info.value.link == "drum"


def test_antiparallel_axes():
    u = uf.shipped()
    uf.set_joint(u, "drum_joint", axis=(0, 1, 0))
    with pytest.raises(AxisError, match="same direction") as info:
        paper_of_edited(u)
    check_common(info.value, "'drum_joint'", "give both joints the same axis")
    assert info.value.joint == "drum_joint"


def test_plus_y_axes_lower_the_arm():
    """Axis +y: a positive q1 lowers the arm (G1, G2 < 0)."""
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", axis=(0, 1, 0))
    uf.set_joint(u, "drum_joint", axis=(0, 1, 0))
    with pytest.raises(AxisError, match="positive angle lowers the arm") as info:
        paper_of_edited(u)
    check_common(info.value, "'arm_joint'", "reverse both joint axes")
    assert info.value.joint == "arm_joint"
    np.testing.assert_allclose(info.value.axis, [0, 1, 0])


def test_vertical_arm_axis():
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", axis=(0, 0, 1))
    uf.set_joint(u, "drum_joint", axis=(0, 0, 1))
    with pytest.raises(GravityPlaneError, match="not horizontal") as info:
        paper_of_edited(u)
    check_common(info.value, "'arm_joint'", "gravity", "rotate the joint so its axis")
    assert info.value.joint == "arm_joint"
    assert info.value.value == pytest.approx(1.0)


def test_tilted_arm_axis():
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", rpy=(0.2, 0, 0))  # axis −y tilted 0.2 rad out of horizontal
    with pytest.raises(GravityPlaneError, match="not horizontal") as info:
        paper_of_edited(u)
    assert info.value.joint == "arm_joint"
    assert abs(info.value.value) == pytest.approx(math.sin(0.2), rel=1e-9)


@pytest.mark.parametrize("pitch", [-0.3, 0.05, 1e-3])
def test_arm_not_horizontal_at_zero(pitch):
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", rpy=(0, pitch, 0))
    with pytest.raises(GravityPlaneError, match="away from horizontal") as info:
        paper_of_edited(u)
    check_common(info.value, "'arm_joint'", "q_offset", f"({-pitch:.6f}, 0.000000)")
    assert info.value.joint == "arm_joint"
    assert info.value.value == pytest.approx(pitch, rel=1e-9)
    # and the suggestion works
    view = paper_of_edited(u, q_offset=(-pitch, 0.0))
    np.testing.assert_allclose(view.theta, TABLE_1_THETA, rtol=RTOL_THETA, err_msg=f"{pitch=}")


def test_arm_within_tolerance_is_accepted():
    """A tilt below TOL_ANGLE is accepted (the residual sin terms are that small)."""
    u = uf.shipped()
    uf.set_joint(u, "arm_joint", rpy=(0, 0.5 * TOL_ANGLE, 0))
    assert paper_of_edited(u).structure_residual < 1e-4


# --- centres of mass off the arm's line ------------------------------------------------------


def test_drum_body_com_5mm_off_the_line():
    """Drum and regolith both 5 mm above the arm's line: the drum body's CoM is 5 mm off."""
    u = uf.shipped()
    uf.set_inertial(u, "drum", 5.0, (0.092, 0, 0.005))
    uf.set_joint(u, "regolith_joint", xyz=(0.092, 0, 0.005))
    pattern = re.escape("link 'drum': centre of mass is 0.005 m")
    with pytest.raises(OffAxisMassError, match=pattern) as info:
        paper_of_edited(u)
    err = info.value
    check_common(err, "'drum_joint'", "move its <inertial> origin onto the line", "q_offset")
    assert err.link == "drum"
    assert err.offset_m == pytest.approx(0.005, rel=1e-9)
    assert err.angle_rad == pytest.approx(math.atan2(0.005, 0.092), rel=1e-9)


def test_drum_link_com_5mm_off_the_line():
    """Only the drum link's CoM 5 mm off: the error reports the drum body's (drum + regolith)
    combined CoM, m_ex·5 mm / m2 = 3.125 mm off the line."""
    u = uf.shipped()
    uf.set_inertial(u, "drum", 5.0, (0.092, 0, -0.005))
    with pytest.raises(OffAxisMassError, match="link 'drum'") as info:
        paper_of_edited(u)
    assert info.value.offset_m == pytest.approx(5.0 * 0.005 / 8.0, rel=1e-9)
    assert info.value.angle_rad == pytest.approx(-math.atan2(5.0 * 0.005, 8.0 * 0.092), rel=1e-9)


def test_arm_com_off_the_line():
    u = uf.shipped()
    uf.set_inertial(u, "arm", 5.0, (0.3, 0, 0.01))
    with pytest.raises(OffAxisMassError, match="link 'arm'") as info:
        paper_of_edited(u)
    err = info.value
    check_common(
        err, "'arm_joint'", "move its <inertial> origin onto the line", "pivot–drum-axis line"
    )
    assert err.link == "arm"
    assert err.offset_m == pytest.approx(0.01, rel=1e-9)
    assert err.angle_rad == pytest.approx(math.atan2(0.01, 0.3), rel=1e-9)


def test_com_offset_along_the_axis_is_fine():
    """A CoM displaced along the joint axis (out of the plane) changes nothing."""
    u = uf.shipped()
    uf.set_inertial(u, "arm", 5.0, (0.3, 0.05, 0))
    uf.set_inertial(u, "drum", 5.0, (0.092, -0.04, 0))
    np.testing.assert_allclose(paper_of_edited(u).theta, TABLE_1_THETA, rtol=RTOL_THETA)


# --- non-physical numbers --------------------------------------------------------------------


def test_negative_arm_mass():
    u = uf.shipped()
    uf.set_inertial(u, "arm", -5.0, (0.3, 0, 0))
    pattern = re.escape("link 'arm': mass -5.0 kg")
    with pytest.raises(NonPhysicalParameterError, match=pattern) as info:
        load_edited(u)
    check_common(info.value, "must be >= 0")
    assert info.value.name == "arm.mass" and info.value.value == -5.0


def test_negative_principal_inertia():
    u = uf.shipped()
    uf.set_inertial(u, "arm", 5.0, (0.3, 0, 0), np.diag([-0.01, 0.02, 0.02]))
    with pytest.raises(NonPhysicalParameterError, match="link 'arm'") as info:
        load_edited(u)
    check_common(info.value, "eigenvalue", "fix ixx..izz")
    assert info.value.name == "arm.inertia"


def test_massless_drum():
    """Without mass and inertia the drum joint moves nothing (M(q) singular): refused at
    load."""
    u = uf.shipped()
    uf.set_inertial(u, "drum", 0.0, (0.092, 0, 0))
    uf.set_inertial(u, "regolith", 0.0)
    with pytest.raises(MissingInertiaError, match="move no mass or inertia") as info:
        load_edited(u)
    check_common(info.value, "'drum_joint'", "give the moving links their <inertial>")
    assert info.value.link == "drum"


def test_zero_mass_drum_with_inertia_has_no_paper_theta():
    """A drum of zero mass with a rotational inertia moves something (it loads), but the
    paper's θ needs m2 > 0."""
    u = uf.shipped()
    uf.set_inertial(u, "regolith", 0.0)
    uf.set_inertial(u, "drum", 0.0, (0.092, 0, 0), np.diag([0.01, 0.02, 0.01]))
    with pytest.raises(NonPhysicalParameterError, match="'drum' has no mass") as info:
        paper_of_edited(u)
    check_common(info.value, "m2 must be > 0")
    assert info.value.name == "drum.mass"


def test_negative_regolith_mass_is_refused():
    u = uf.shipped()
    uf.set_inertial(u, "regolith", -1.0)
    try:
        r = load_edited(u)
    except NonPhysicalParameterError as err:
        assert "regolith" in str(err)
        return
    raise AssertionError(f"loaded with payload masses {r.payload_masses()}")


@pytest.mark.parametrize("g", [0.0, -1.65, float("nan"), float("inf")])
def test_bad_gravity(robot, g):
    with pytest.raises(NonPhysicalParameterError, match="must be a positive number") as info:
        load_model(gravity=g, with_geometry=False)
    check_common(info.value, "gravity")
    assert info.value.name == "gravity"
    with pytest.raises(NonPhysicalParameterError, match="gravity"):
        robot.with_gravity(g)


@pytest.mark.parametrize("m", [-1.0, float("nan"), float("inf")])
def test_bad_regolith_mass(robot, m):
    with pytest.raises(NonPhysicalParameterError, match="payload mass of 'regolith'") as info:
        robot.with_payload_masses({"regolith": m})
    check_common(info.value, "kg must be")
    assert info.value.name == "regolith"
    assert info.value.value == m or (math.isnan(m) and math.isnan(info.value.value))


def test_every_urdf_error_is_a_value_error():
    for cls in (
        UrdfParseError,
        JointStructureError,
        MissingInertiaError,
        AxisError,
        GravityPlaneError,
        OffAxisMassError,
        UrdfMismatchError,
    ):
        assert issubclass(cls, UrdfError) and issubclass(cls, ValueError), cls
    assert issubclass(NonPhysicalParameterError, ValueError)
