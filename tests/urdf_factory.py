"""Build URDF variants of the shipped RASSOR model for the tests.

The variants are edited with yourdfpy (``URDF.load`` → edit ``urdf.robot`` → ``write_xml_string``)
and handed to :func:`rassor_pin.model.loading.load_model` as strings. Plain text surgery is used
only where yourdfpy cannot express the broken file (a truncated document).

Also here: the rigid-body formulas (box/cylinder/sphere inertias, parallel-axis theorem, the
URDF rpy rotation) with which the tests compute θ by hand, independently of rassor_pin.
"""

from __future__ import annotations

import copy
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import yourdfpy

from rassor_pin.model.files import example_robot_urdf, urdf_path

SHIPPED_URDF = urdf_path()
DOUBLE_PENDULUM_URDF = example_robot_urdf("double_pendulum_description/urdf/double_pendulum.urdf")

HALF_PI = math.pi / 2  # full precision: rpy="1.5708 0 0" leaves the axis 3.7e-6 off −y


# --- rigid-body formulas (independent of rassor_pin) ----------------------------------------


TABLE_1 = {
    "p1": 1.237712,
    "p2": 0.067712,
    "p3": 0.2208,
    "G1": 6.435,
    "G2": 1.2144,
    "fv1": 1.3,
    "fv2": 1.1,
    "fs1": 0.2,
    "fs2": 0.4,
}
"""The paper's Table 1 θ (lunar gravity 1.65 m/s²), typed from the paper."""


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw rotation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def box_inertia(mass: float, size: Sequence[float]) -> np.ndarray:
    """Solid box about its centre, edges along the frame's axes [kg·m²]."""
    x, y, z = size
    return mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def cylinder_inertia(mass: float, radius: float, length: float, axis: int) -> np.ndarray:
    """Solid cylinder about its centre, its axis along frame axis ``axis`` (0, 1, 2)."""
    across = mass * (3 * radius**2 + length**2) / 12.0
    diag = np.full(3, across)
    diag[axis] = mass * radius**2 / 2.0
    return np.diag(diag)


def sphere_inertia(mass: float, radius: float) -> np.ndarray:
    """Solid sphere about its centre."""
    return np.eye(3) * (2.0 / 5.0) * mass * radius**2


def inertia_about_axis(
    mass: float, inertia_c: np.ndarray, com: Sequence[float], axis: Sequence[float]
) -> float:
    """Moment of inertia about the line through the origin along ``axis`` (parallel axes).

    I = aᵀ I_c a + m |c − (c·a) a|², everything in one frame.
    """
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    c = np.asarray(com, float)
    perp = c - (c @ a) * a
    return float(a @ inertia_c @ a + mass * (perp @ perp))


# --- editing URDFs ---------------------------------------------------------------------------


def load(path=SHIPPED_URDF) -> yourdfpy.URDF:
    """A yourdfpy URDF (no scene graph, no meshes: fast)."""
    return yourdfpy.URDF.load(
        str(path), build_scene_graph=False, load_meshes=False, build_collision_scene_graph=False
    )


def to_string(urdf: yourdfpy.URDF) -> str:
    """The URDF's XML text."""
    return urdf.write_xml_string().decode("utf-8")


def transform(xyz: Sequence[float] = (0, 0, 0), rpy: Sequence[float] = (0, 0, 0)) -> np.ndarray:
    """4×4 homogeneous transform of a URDF ``<origin xyz rpy>``."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy)
    T[:3, 3] = xyz
    return T


def link(urdf: yourdfpy.URDF, name: str) -> yourdfpy.Link:
    return next(lk for lk in urdf.robot.links if lk.name == name)


def joint(urdf: yourdfpy.URDF, name: str) -> yourdfpy.Joint:
    return next(j for j in urdf.robot.joints if j.name == name)


def set_inertial(
    urdf: yourdfpy.URDF,
    name: str,
    mass: float,
    com: Sequence[float] = (0, 0, 0),
    inertia: np.ndarray | None = None,
    rpy: Sequence[float] = (0, 0, 0),
) -> yourdfpy.URDF:
    """Give link ``name`` an ``<inertial>`` (inertia about the CoM, in the rpy-rotated frame)."""
    link(urdf, name).inertial = yourdfpy.Inertial(
        origin=transform(com, rpy),
        mass=float(mass),
        inertia=np.zeros((3, 3)) if inertia is None else np.asarray(inertia, float),
    )
    return urdf


def remove_inertial(urdf: yourdfpy.URDF, name: str) -> yourdfpy.URDF:
    link(urdf, name).inertial = None
    return urdf


def set_joint(
    urdf: yourdfpy.URDF,
    name: str,
    *,
    type: str | None = None,
    parent: str | None = None,
    axis: Sequence[float] | None = None,
    xyz: Sequence[float] | None = None,
    rpy: Sequence[float] | None = None,
    damping: float | None = None,
    friction: float | None = None,
) -> yourdfpy.URDF:
    """Change some of a joint's fields; ``xyz``/``rpy`` replace those parts of its origin."""
    j = joint(urdf, name)
    if type is not None:
        j.type = type
    if parent is not None:
        j.parent = parent
    if axis is not None:
        j.axis = np.asarray(axis, float)
    if xyz is not None or rpy is not None:
        old = np.eye(4) if j.origin is None else j.origin
        new = transform(old[:3, 3] if xyz is None else xyz, (0, 0, 0) if rpy is None else rpy)
        if rpy is None:
            new[:3, :3] = old[:3, :3]
        j.origin = new
    if damping is not None or friction is not None:
        dyn = j.dynamics or yourdfpy.Dynamics()
        if damping is not None:
            dyn.damping = float(damping)
        if friction is not None:
            dyn.friction = float(friction)
        j.dynamics = dyn
    return urdf


def add_link(
    urdf: yourdfpy.URDF,
    name: str,
    parent: str,
    *,
    joint_type: str = "fixed",
    xyz: Sequence[float] = (0, 0, 0),
    rpy: Sequence[float] = (0, 0, 0),
    axis: Sequence[float] | None = None,
    mass: float | None = None,
    com: Sequence[float] = (0, 0, 0),
    inertia: np.ndarray | None = None,
) -> yourdfpy.URDF:
    """Attach a new link to ``parent`` through a new joint ``<name>_joint``."""
    urdf.robot.links.append(yourdfpy.Link(name=name))
    if mass is not None:
        set_inertial(urdf, name, mass, com, inertia)
    limit = None
    if joint_type in ("revolute", "prismatic"):
        limit = yourdfpy.Limit(effort=10.0, velocity=1.0, lower=-1.0, upper=1.0)
    urdf.robot.joints.append(
        yourdfpy.Joint(
            name=f"{name}_joint",
            type=joint_type,
            parent=parent,
            child=name,
            origin=transform(xyz, rpy),
            axis=None if axis is None else np.asarray(axis, float),
            limit=limit,
        )
    )
    return urdf


def shipped() -> yourdfpy.URDF:
    """A fresh, editable copy of the shipped URDF."""
    return copy.deepcopy(_SHIPPED_CACHE)


_SHIPPED_CACHE = load()


# --- a fully physical variant (real inertias, a motor, another size) -----------------------


@dataclass(frozen=True)
class InertiaVariant:
    """The numbers of :func:`inertia_variant` (world frame at q = 0: arm along +x, axes −y).

    Attributes (SI): arm box ``arm_size`` of mass ``m_arm`` centred ``lc_arm`` along the arm;
    a motor (fixed link on the arm) of mass ``m_motor`` at ``motor_xyz`` rotated by
    ``motor_rpy``, solid cylinder ``motor_radius`` × ``motor_length`` about its own z;
    arm length ``a1``; drum, solid cylinder about the drum axis, mass ``m_drum``, centre of mass
    ``c_drum`` along the arm's line; regolith sphere ``m_reg``, radius ``r_reg`` at ``a_reg``;
    friction ``fv``, ``fs``.
    """

    m_arm: float = 4.0
    arm_size: tuple[float, float, float] = (0.40, 0.05, 0.06)
    lc_arm: float = 0.16
    m_motor: float = 1.5
    motor_xyz: tuple[float, float, float] = (0.30, 0.08, 0.0)  # 8 cm along the axis: no effect
    motor_rpy: tuple[float, float, float] = (0.3, -0.2, 0.5)
    motor_radius: float = 0.04
    motor_length: float = 0.09
    a1: float = 0.35
    m_drum: float = 3.0
    drum_radius: float = 0.15
    drum_length: float = 0.30
    c_drum: float = 0.01
    m_reg: float = 2.5
    r_reg: float = 0.05
    a_reg: float = 0.08
    fv: tuple[float, float] = (0.9, 0.7)
    fs: tuple[float, float] = (0.15, 0.25)

    def arm_inertia_c(self) -> np.ndarray:
        return box_inertia(self.m_arm, self.arm_size)

    def motor_inertia_c(self) -> np.ndarray:
        """In the motor's own (rotated) frame."""
        return cylinder_inertia(self.m_motor, self.motor_radius, self.motor_length, axis=2)

    def drum_inertia_c(self) -> np.ndarray:
        return cylinder_inertia(self.m_drum, self.drum_radius, self.drum_length, axis=1)

    def reg_inertia_c(self) -> np.ndarray:
        return sphere_inertia(self.m_reg, self.r_reg)


def inertia_variant(v: InertiaVariant | None = None) -> str:
    """URDF text of the shipped model with real inertias, a motor, other sizes and friction."""
    v = v or InertiaVariant()
    u = shipped()
    set_inertial(u, "arm", v.m_arm, (v.lc_arm, 0, 0), v.arm_inertia_c())
    add_link(
        u,
        "motor",
        "arm",
        xyz=v.motor_xyz,
        rpy=v.motor_rpy,
        mass=v.m_motor,
        inertia=v.motor_inertia_c(),
    )
    set_joint(u, "drum_joint", xyz=(v.a1, 0, 0))
    set_inertial(u, "drum", v.m_drum, (v.c_drum, 0, 0), v.drum_inertia_c())
    set_joint(u, "regolith_joint", xyz=(v.a_reg, 0, 0))
    set_inertial(u, "regolith", v.m_reg, (0, 0, 0), v.reg_inertia_c())
    set_joint(u, "arm_joint", damping=v.fv[0], friction=v.fs[0])
    set_joint(u, "drum_joint", damping=v.fv[1], friction=v.fs[1])
    return to_string(u)


def rotated_frame_variant(v: InertiaVariant | None = None) -> str:
    """Like :func:`inertia_variant` without the motor, but the revolute axes are ``0 0 1`` in
    joint frames rotated by rpy = (π/2, 0, 0) (local z = world −y, local y = world +z).

    The arm's and drum's inertial data are given in the rotated link frames, so the box and
    cylinder axes are permuted accordingly; the regolith joint lies along local x.
    """
    v = v or InertiaVariant()
    u = shipped()
    set_joint(u, "arm_joint", axis=(0, 0, 1), rpy=(HALF_PI, 0, 0))
    set_joint(u, "drum_joint", axis=(0, 0, 1), xyz=(v.a1, 0, 0))
    # In the rotated frames the world's y (the joint axis line) is the local z.
    sx, sy, sz = v.arm_size
    set_inertial(u, "arm", v.m_arm, (v.lc_arm, 0, 0), box_inertia(v.m_arm, (sx, sz, sy)))
    drum_c = cylinder_inertia(v.m_drum, v.drum_radius, v.drum_length, axis=2)
    set_inertial(u, "drum", v.m_drum, (v.c_drum, 0, 0), drum_c)
    set_joint(u, "regolith_joint", xyz=(v.a_reg, 0, 0))
    set_inertial(u, "regolith", v.m_reg, (0, 0, 0), v.reg_inertia_c())
    set_joint(u, "arm_joint", damping=v.fv[0], friction=v.fs[0])
    set_joint(u, "drum_joint", damping=v.fv[1], friction=v.fs[1])
    return to_string(u)


def truncated(path=SHIPPED_URDF, fraction: float = 0.6) -> str:
    """The first ``fraction`` of a URDF's text (not well-formed XML any more)."""
    text = open(path, encoding="utf-8").read()
    return text[: int(len(text) * fraction)]


# --- robots of other structures (the model layer takes any fixed-base URDF) ---------------


def continuous_drum() -> str:
    """The shipped URDF with its drum joint ``continuous`` (a drum that turns without end)."""
    u = shipped()
    set_joint(u, "drum_joint", type="continuous")
    return to_string(u)


@dataclass(frozen=True)
class PrismaticLift:
    """The numbers of :func:`prismatic_lift` (SI).

    A carriage of mass ``m1`` slides on a vertical prismatic joint (axis world +z, q1 [m]); on
    it a revolute joint about world +y (q2 [rad]) swings a point mass ``m2`` at ``l`` along
    its x axis. Its position is (l cos q2, 0, q1 − l sin q2), so by Lagrange

        τ1 = (m1 + m2)(q̈1 + g) − m2 l cos q2 q̈2 + m2 l sin q2 q̇2²,
        τ2 = m2 l² q̈2 − m2 l cos q2 q̈1 − m2 g l cos q2,

    plus the joints' friction ``fv`` q̇ + ``fs`` sgn q̇.
    """

    m1: float = 2.0
    m2: float = 0.7
    l: float = 0.4
    fv: tuple[float, float] = (3.0, 0.2)
    fs: tuple[float, float] = (1.5, 0.05)

    def torque(self, q, dq, ddq, g: float) -> np.ndarray:
        """τ of the rigid bodies (no friction) [N, N·m], from the Lagrange equations above."""
        m1, m2, l = self.m1, self.m2, self.l
        c, s = math.cos(q[1]), math.sin(q[1])
        return np.array(
            [
                (m1 + m2) * (ddq[0] + g) - m2 * l * c * ddq[1] + m2 * l * s * dq[1] ** 2,
                m2 * l * l * ddq[1] - m2 * l * c * ddq[0] - m2 * g * l * c,
            ]
        )


def prismatic_lift(v: PrismaticLift | None = None) -> str:
    """URDF text of :class:`PrismaticLift` (one prismatic and one revolute joint)."""
    v = v or PrismaticLift()
    zero = 'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"'
    return f"""<?xml version="1.0"?>
<robot name="prismatic_lift">
  <link name="base_link"/>
  <joint name="lift_joint" type="prismatic">
    <parent link="base_link"/><child link="carriage"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.4" upper="0.4" effort="200" velocity="0.5"/>
    <dynamics damping="{v.fv[0]}" friction="{v.fs[0]}"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0 0 0"/><mass value="{v.m1}"/><inertia {zero}/></inertial>
  </link>
  <joint name="swing_joint" type="revolute">
    <parent link="carriage"/><child link="pendulum"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="20" velocity="3"/>
    <dynamics damping="{v.fv[1]}" friction="{v.fs[1]}"/>
  </joint>
  <link name="pendulum">
    <inertial><origin xyz="{v.l} 0 0"/><mass value="{v.m2}"/><inertia {zero}/></inertial>
  </link>
</robot>
"""


ONE_JOINT = """<?xml version="1.0"?>
<robot name="one_joint"><link name="base_link"/>
<joint name="j" type="{kind}"><parent link="base_link"/><child link="b"/>
<origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 -1 0"/>
<limit lower="-1" upper="1" effort="5" velocity="2"/><dynamics damping="0.3" friction="0.1"/>
</joint>
<link name="b"><inertial><origin xyz="0.2 0 0" rpy="0 0 0"/><mass value="1.5"/>
<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial></link></robot>"""
"""A one-joint robot (``{kind}``: revolute, continuous or prismatic) about / along world −y."""


def link_block(text: str, name: str) -> tuple[int, int]:
    """(start, end) of ``<link name="name"> … </link>`` in URDF text."""
    start = text.index(f'<link name="{name}"')
    return start, text.index("</link>", start) + len("</link>")


def edit_link(text: str, name: str, old: str, new: str) -> str:
    """URDF text with the first ``old`` inside link ``name`` replaced by ``new`` (text surgery:
    yourdfpy cannot write a trailing space or an entity)."""
    start, end = link_block(text, name)
    block = text[start:end]
    assert old in block, (name, old)
    return text[:start] + block.replace(old, new, 1) + text[end:]


def load_string(text: str) -> yourdfpy.URDF:
    """A yourdfpy URDF of XML text (no scene graph, no meshes)."""
    return yourdfpy.URDF.load(
        io.BytesIO(text.encode("utf-8")),
        build_scene_graph=False,
        load_meshes=False,
        build_collision_scene_graph=False,
    )


def joint_block(text: str, name: str) -> tuple[int, int]:
    """(start, end) of ``<joint name="name" …> … </joint>`` in URDF text."""
    start = text.index(f'<joint name="{name}"')
    return start, text.index("</joint>", start) + len("</joint>")


def edit_joint(text: str, name: str, old: str, new: str) -> str:
    """URDF text with the first ``old`` inside joint ``name`` replaced by ``new``."""
    start, end = joint_block(text, name)
    block = text[start:end]
    assert old in block, (name, old)
    return text[:start] + block.replace(old, new, 1) + text[end:]
