"""The paper's 9-parameter θ as a view of a robot of the paper's structure.

The paper's model (eqs 1–6) holds for any two-link chain of parallel revolute (or continuous)
joints whose plane of motion is vertical, with (Fig. 1) the arm horizontal at q1 = 0 and lifted
by a positive q1, and the arm's and the drum's centres of mass (at q2 = 0) on the arm's line, the
drum's pointing away from the pivot. :func:`paper_view` checks every condition and refuses
clearly otherwise (such a robot uses its base parameters,
:mod:`rassor_pin.dynamics.parameterization`).

θ's rigid part is read off Pinocchio's joint-torque regressor: ``K`` (5 × 20) maps the bodies'
20 parameters π to (p1, p2, p3, G1, G2) and ``B`` (20 × 5, canonical bodies) turns Pinocchio's
regressor into θ's columns, (Y_π(q, q̇, q̈) − Y_π(q, 0, 0)) B[:, :3] and Y_π(q, 0, 0) B[:, 3:].
θ is *gravity-split*: p3 = a1 G2 / g for every physical body, so no set of bodies gives p3
without G2 and they are separate columns, as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from ..exceptions import (
    AxisError,
    GravityPlaneError,
    JointStructureError,
    NonPhysicalParameterError,
    OffAxisMassError,
)
from ..params import THETA_NAMES, THETA_UNITS, KnownConstants, unit_text
from .inertia import parameters_from_inertia, rotational_inertia

TOL_AXIS = 1e-4
"""Tolerance on axis parallelism and on gravity lying in the plane (|cos|); ``rpy="1.5708 0 0"``
(π/2 rounded) leaves 3.7e-6, well inside."""
TOL_ANGLE = 1e-4
"""Largest accepted angle of a centre of mass off the arm's line, or of the arm off horizontal
at q = 0 [rad]; beyond it the sin terms that θ cannot express are refused."""
TOL_STRUCTURE = 1e-4
"""Largest accepted relative residual |τ_Pinocchio − Y θ| / |τ| on random states: a backstop
behind the geometric checks, of the order of TOL_ANGLE."""


class RobotLike(Protocol):
    """What the view reads of a robot (:class:`rassor_pin.model.robot.RobotModel`, which
    imports this module: a protocol keeps the import one way)."""

    @property
    def model(self) -> pin.Model: ...
    @property
    def urdf_path(self) -> Path | None: ...
    @property
    def q_offset(self) -> np.ndarray: ...
    @property
    def gravity(self) -> float: ...
    @property
    def joints(self) -> tuple[Any, ...]: ...
    @property
    def payloads(self) -> tuple[Any, ...]: ...
    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def body_links(self) -> tuple[str, ...]: ...
    @property
    def pi(self) -> np.ndarray: ...
    def require_paper(self) -> PaperView: ...


@dataclass(frozen=True, eq=False)
class PaperView:
    """θ of a robot of the paper's structure: (arm, drum) ``joint_names`` and ``link_names``,
    the payload link on the drum (``regolith_link``, or ``None``), the known ``constants`` (the
    empty drum's), the regolith mass ``m_reg`` [kg], ``K`` (5, 20) and ``B`` (20, 5) (module
    doc; K[:3] B[:, :3] = I, K[3:] B[:, 3:] = I), the true ``theta`` (9,) and the
    ``structure_residual`` (max relative |τ_Pinocchio − Y θ| / |τ| over random states)."""

    joint_names: tuple[str, str]
    link_names: tuple[str, str]
    regolith_link: str | None
    constants: KnownConstants
    m_reg: float
    K: np.ndarray
    B: np.ndarray
    theta: np.ndarray
    structure_residual: float

    @property
    def m2(self) -> float:
        return self.constants.m_ex + self.m_reg  # drum + regolith [kg]

    def theta_dict(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(THETA_NAMES, self.theta, strict=True)}


@dataclass(frozen=True)
class _ArmFrame:
    """The plane of motion at the paper's q = 0 (world frame): unit joint axes u1, u2, joint
    origins p1, p2 [m], arm length a1 [m], unit vectors along the arm (x_hat) and across it
    (y_hat), joint frame rotations R1, R2."""

    u1: np.ndarray
    u2: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    a1: float
    x_hat: np.ndarray
    y_hat: np.ndarray
    R1: np.ndarray
    R2: np.ndarray


def paper_view(robot: RobotLike, tol_angle: float = TOL_ANGLE) -> PaperView:
    """The θ view of ``robot``; refuses another structure, saying what differs:
    JointStructureError (not two revolute joints in one chain), AxisError (axes not parallel,
    or a positive q1 lowers the arm), GravityPlaneError (gravity not in the plane, or the arm
    not horizontal at q = 0: the message gives the ``q_offset`` that fixes it),
    OffAxisMassError (a centre of mass off the arm's line), NonPhysicalParameterError (a
    massless drum)."""
    model, path, q_offset = robot.model, robot.urdf_path, robot.q_offset
    names = _check_chain(robot)
    link_names = (robot.joints[0].child_link, robot.joints[1].child_link)
    if model.inertias[2].mass <= 0:
        msg = f"the drum body {link_names[1]!r} has no mass; the paper's m2 must be > 0"
        raise NonPhysicalParameterError(msg, f"{link_names[1]}.mass", model.inertias[2].mass)
    data = model.createData()
    frame = _arm_frame(robot, data, names, tol_angle)
    h1, h2 = _check_masses_on_line(robot, data, frame, names, tol_angle)
    pi = robot.pi
    K = rigid_parameter_map(model, q_offset)
    B = _canonical_basis(K, frame)
    residual = _structure_residual(model, pi, B, K, q_offset)
    if residual > TOL_STRUCTURE:
        msg = (
            f"Pinocchio's dynamics differ from the paper's structure by {residual:.3g} "
            "(relative torque residual on random states); check the centres of mass and "
            "joint placements"
        )
        raise OffAxisMassError(msg, path, link_names[1], float("nan"), float("nan"))
    regolith = next((p for p in robot.payloads if p.body == 2), None)
    constants, m_reg = _known_constants(robot, frame, h1, h2, regolith)
    return PaperView(
        joint_names=names,
        link_names=link_names,
        regolith_link=None if regolith is None else regolith.name,
        constants=constants,
        m_reg=m_reg,
        K=K,
        B=B,
        theta=np.concatenate([K @ pi, np.array(model.damping), np.array(model.friction)]),
        structure_residual=residual,
    )


def _check_chain(robot: RobotLike) -> tuple[str, str]:
    """The two joints' names; refuses anything but two revolute (or continuous) joints in one
    chain."""
    path, names = robot.urdf_path, robot.joint_names
    if len(names) != 2:
        msg = (
            f"found {len(names)} actuated joints {list(names)}; the paper's θ needs exactly two "
            "revolute joints in one chain (arm joint, then drum joint; continuous joints count)"
        )
        raise JointStructureError(msg, path, names)
    for j in robot.joints:
        if j.type not in ("revolute", "continuous"):
            msg = (
                f"joint {j.name!r} is {j.type!r}; the paper's θ needs two revolute joints (arm, "
                "drum; revolute or continuous)"
            )
            raise JointStructureError(msg, path, (j.name,))
    if robot.model.parents[2] != 1:
        msg = (
            f"joints {names[0]!r} and {names[1]!r} are not in one chain (the drum joint must "
            "be below the arm joint); attach the drum joint's parent link to the arm"
        )
        raise JointStructureError(msg, path, names)
    return names[0], names[1]


def _config(model: pin.Model, q_urdf: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of URDF joint angles (a continuous joint's (cos, sin))."""
    return pin.integrate(model, pin.neutral(model), np.asarray(q_urdf, dtype=float))


def rigid_parameter_map(model: pin.Model, q_offset: np.ndarray) -> np.ndarray:
    """The 5×20 map K from Pinocchio's π to (p1, p2, p3, G1, G2), read off its regressor
    Y_π(q, v, a) (τ = Y_π π) in paper angles: p2 = M22 (row 2 of Y_π(0, 0, e2) − Y_π(0, 0, 0));
    p1 ± 2 p3 = M11 at q2 = 0 and π (row 1 of Y_π(q, 0, e1) − Y_π(q, 0, 0)); G2 = G_2(0),
    G1 = G_1(0) − G_2(0) (Y_π(0, 0, 0), eq. 4 at q = 0)."""
    data = model.createData()
    z = np.zeros(2)

    def Y(q_paper: np.ndarray, a: np.ndarray) -> np.ndarray:
        c = _config(model, q_paper - q_offset)
        return np.array(pin.computeJointTorqueRegressor(model, data, c, z, a))

    e1, e2 = np.eye(2)
    q0, qpi = np.zeros(2), np.array([0.0, np.pi])
    G0 = Y(q0, z)
    M11_0 = (Y(q0, e1) - G0)[0]
    M11_pi = (Y(qpi, e1) - Y(qpi, z))[0]
    p2 = (Y(q0, e2) - G0)[1]
    return np.vstack([0.5 * (M11_0 + M11_pi), p2, 0.25 * (M11_0 - M11_pi), G0[0] - G0[1], G0[1]])


def _arm_frame(
    robot: RobotLike, data: pin.Data, names: tuple[str, str], tol_angle: float
) -> _ArmFrame:
    """The plane of motion at the paper's q = 0; refuses axes not parallel and horizontal, and
    an arm not horizontal-and-lifted-by-positive-q1."""
    model, path, q_offset = robot.model, robot.urdf_path, robot.q_offset
    q0 = _config(model, -q_offset)  # the paper's q = 0
    pin.computeJointJacobians(model, data, q0)
    w = [np.array(pin.getJointJacobian(model, data, j, pin.WORLD)[3:, j - 1]) for j in (1, 2)]
    u1, u2 = (x / np.linalg.norm(x) for x in w)
    _check_axes(u1, u2, names, path)
    pin.forwardKinematics(model, data, q0)
    p1w, p2w = np.array(data.oMi[1].translation), np.array(data.oMi[2].translation)
    arm = p2w - p1w
    arm -= (arm @ u1) * u1
    a1 = float(np.linalg.norm(arm))
    if a1 < 1e-9:
        msg = (
            f"joint {names[1]!r}'s axis coincides with joint {names[0]!r}'s (arm length {a1} m); "
            "the drum joint must sit at the arm's end"
        )
        raise JointStructureError(msg, path, names)
    x_hat = arm / a1
    # the paper's arm direction at q1 = 0: horizontal, and lifted by a positive q1
    target = np.cross(np.array([0.0, 0.0, 1.0]), u1)
    target /= np.linalg.norm(target)
    delta = math.atan2(float(np.cross(u1, x_hat) @ target), float(x_hat @ target))
    if abs(abs(delta) - math.pi) <= tol_angle:
        msg = (
            f"joint {names[0]!r}: a positive angle lowers the arm (axis "
            f"{np.round(u1, 6).tolist()}), so G1 and G2 would be negative; reverse both joint "
            "axes (e.g. 0 1 0 -> 0 -1 0)"
        )
        raise AxisError(msg, path, names[0], u1)
    if abs(delta) > tol_angle:
        msg = (
            f"joint {names[0]!r}: at the paper's q1 = 0 the arm is {math.degrees(delta):.4g}° "
            "away from horizontal-and-lifting-with-positive-q1; the paper needs it horizontal "
            "(G = G1 cos q1 + ...). Rotate the joint's origin, or load with q_offset = "
            f"({q_offset[0] - delta:.6f}, {q_offset[1]:.6f}) rad"
        )
        raise GravityPlaneError(msg, path, names[0], delta)
    R1, R2 = np.array(data.oMi[1].rotation), np.array(data.oMi[2].rotation)
    return _ArmFrame(u1, u2, p1w, p2w, a1, x_hat, np.cross(u1, x_hat), R1, R2)


def _check_axes(u1: np.ndarray, u2: np.ndarray, names: tuple[str, str], path: Path | None) -> None:
    """Joint 1's axis horizontal (gravity in the plane); joint 2's parallel to it."""
    if abs(u1[2]) > TOL_AXIS:
        msg = (
            f"joint {names[0]!r}: its axis {np.round(u1, 6).tolist()} (world frame) is not "
            f"horizontal (cos to the vertical {u1[2]:.3g}), so gravity (−z) is not in the plane "
            "of motion; rotate the joint so its axis is horizontal"
        )
        raise GravityPlaneError(msg, path, names[0], float(u1[2]))
    if np.linalg.norm(np.cross(u1, u2)) > TOL_AXIS or float(u1 @ u2) < 0:
        msg = (
            f"joint {names[1]!r}: axis {np.round(u2, 6).tolist()} is not parallel to, and in the "
            f"same direction as, joint {names[0]!r}'s axis {np.round(u1, 6).tolist()} (world "
            "frame); give both joints the same axis"
        )
        raise AxisError(msg, path, names[1], u2)


def _check_masses_on_line(
    robot: RobotLike, data: pin.Data, frame: _ArmFrame, names: tuple[str, str], tol_angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """The bodies' first moments about their joints in the plane (world frame, paper q = 0);
    refuses a centre of mass off the arm's line."""
    model, path, q_offset = robot.model, robot.urdf_path, robot.q_offset
    link_names = robot.body_links
    moments = []
    for j, origin in ((1, frame.p1), (2, frame.p2)):
        inertia = model.inertias[j]
        h = inertia.mass * (data.oMi[j].act(np.array(inertia.lever)) - origin)
        moments.append(h - (h @ frame.u1) * frame.u1)
        mass = float(inertia.mass)
        along, across = float(moments[-1] @ frame.x_hat), float(moments[-1] @ frame.y_hat)
        if math.hypot(along, across) <= 1e-12 * max(mass, 1.0):
            continue
        angle = math.atan2(across, along)
        if abs(angle) > tol_angle and abs(across) > 1e-12:
            offset = abs(across) / mass if mass > 0 else float("inf")
            fix = (
                f"or load with q_offset = ({q_offset[0]:.6f}, {q_offset[1] + angle:.6f}) rad"
                if j == 2
                else "the arm's mass must lie on the pivot–drum-axis line"
            )
            msg = (
                f"link {link_names[j - 1]!r}: centre of mass is {offset:.4g} m off the arm's line "
                f"through joint {names[j - 1]!r} ({math.degrees(angle):.4g}°), which adds sin "
                "terms the paper's 9-parameter model cannot express; move its <inertial> origin "
                f"onto the line, {fix}"
            )
            raise OffAxisMassError(msg, path, link_names[j - 1], offset, angle)
    return moments[0], moments[1]


def _canonical_basis(K: np.ndarray, frame: _ArmFrame) -> np.ndarray:
    """B: five canonical bodies spanning the paper's structure, in each joint's frame."""
    z10 = np.zeros(10)
    u1l, u2l = frame.R1.T @ frame.u1, frame.R2.T @ frame.u2
    h1_body = np.concatenate([[0.0, *(frame.R1.T @ frame.x_hat)], np.zeros(6), z10])
    h2_body = np.concatenate([z10, [0.0, *(frame.R2.T @ frame.x_hat)], np.zeros(6)])

    def spin(u: np.ndarray) -> np.ndarray:  # a massless body of inertia u uᵀ
        return parameters_from_inertia(pin.Inertia(0.0, np.zeros(3), np.outer(u, u)))

    basis_in = np.column_stack(
        [np.concatenate([spin(u1l), z10]), np.concatenate([z10, spin(u2l)]), h2_body]
    )
    basis_g = np.column_stack([h1_body, h2_body])
    return np.hstack(
        [basis_in @ np.linalg.inv(K[:3] @ basis_in), basis_g @ np.linalg.inv(K[3:] @ basis_g)]
    )


def _known_constants(
    robot: RobotLike, frame: _ArmFrame, h1: np.ndarray, h2: np.ndarray, regolith: Any | None
) -> tuple[KnownConstants, float]:
    """The known constants (the drum's without the regolith link), the regolith mass."""
    model = robot.model
    u1l, u2l = frame.R1.T @ frame.u1, frame.R2.T @ frame.u2
    m_reg = h_reg = I_reg = 0.0
    if regolith is not None:
        params = regolith.body_parameters(regolith.mass)
        m_reg = float(params[0])
        h_reg = float((frame.R2 @ params[1:4]) @ frame.x_hat)
        I_reg = float(u2l @ rotational_inertia(params[4:]) @ u2l)
    constants = KnownConstants(
        m1=float(model.inertias[1].mass),
        a1=frame.a1,
        m_ex=float(model.inertias[2].mass) - m_reg,
        g=float(robot.gravity),
        m1_lc1=float(h1 @ frame.x_hat),
        I1=float(u1l @ _origin_inertia(model.inertias[1]) @ u1l),
        drum_first_moment=float(h2 @ frame.x_hat) - h_reg,
        drum_inertia=float(u2l @ _origin_inertia(model.inertias[2]) @ u2l) - I_reg,
    )
    return constants, m_reg


def _origin_inertia(inertia: pin.Inertia) -> np.ndarray:
    c = np.array(inertia.lever)  # about the frame's origin, by the parallel-axis theorem
    return np.array(inertia.inertia) + inertia.mass * (float(c @ c) * np.eye(3) - np.outer(c, c))


def _structure_residual(
    model: pin.Model, pi: np.ndarray, B: np.ndarray, K: np.ndarray, q_offset: np.ndarray
) -> float:
    """max over random states of |Y_π π − Y_θ K π| / (|Y_π π| + scale)."""
    rng, data, worst = np.random.default_rng(0), model.createData(), 0.0
    theta_r = K @ pi
    scale = float(np.abs(theta_r).max()) + 1e-12
    for _ in range(8):
        q = _config(model, rng.uniform(-np.pi, np.pi, 2) - q_offset)
        v, a = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        Y = np.array(pin.computeJointTorqueRegressor(model, data, q, v, a))
        Yg = np.array(pin.computeJointTorqueRegressor(model, data, q, 0 * v, 0 * a))
        tau = Y @ pi
        tau_theta = (Y - Yg) @ (B[:, :3] @ theta_r[:3]) + Yg @ (B[:, 3:] @ theta_r[3:])
        err = float(np.abs(tau - tau_theta).max())
        worst = max(worst, err / (float(np.abs(tau).max()) + scale))
    return worst


def describe(robot: RobotLike) -> str:
    """Known constants and θ of a robot of the paper's structure (else UrdfError, saying why)."""
    view = robot.require_paper()
    c = view.constants
    lines = [
        f"URDF: {robot.urdf_path if robot.urdf_path else '<string>'}",
        f"joints: {view.joint_names[0]} (q1), {view.joint_names[1]} (q2); "
        f"q_offset = {robot.q_offset.tolist()} rad",
        f"known: m1 = {c.m1:.6g} kg, a1 = {c.a1:.6g} m, m_ex = {c.m_ex:.6g} kg, g = {c.g:.6g} m/s²",
        f"       m1·lc1 = {c.m1_lc1:.6g} kg·m, I1 = {c.I1:.6g} kg·m²",
        f"regolith: {view.m_reg:.6g} kg (link {view.regolith_link!r}); m2 = {view.m2:.6g} kg",
        "θ:",
    ]
    for name, value, unit in zip(THETA_NAMES, view.theta, THETA_UNITS, strict=True):
        lines.append(f"  {name:4s} = {value:.9g} {unit_text(unit)}")
    return "\n".join(lines)
