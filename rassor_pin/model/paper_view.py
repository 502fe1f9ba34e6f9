"""The paper's 9-parameter θ as a view of a robot of the paper's structure.

The paper's model (eqs 1–6) holds for any two-link chain of parallel revolute joints whose
plane of motion is vertical, provided that (paper Fig. 1 conventions):

* the arm is horizontal at q1 = 0 and a positive q1 lifts it,
* the arm's centre of mass and the drum's centre of mass (at q2 = 0) lie on the arm's line,
  the drum's pointing away from the arm's pivot.

Any robot that satisfies these, with real link inertias and any fixed child links, maps exactly
onto θ = [p1, p2, p3, G1, G2, f_v1, f_v2, f_s1, f_s2]; :func:`paper_view` checks every
condition and refuses clearly otherwise (a robot of another structure uses its base
parameters, :mod:`rassor_pin.dynamics.parameterization`).

The map from Pinocchio's 20 dynamic parameters π (10 per body, about the joint frame) to the
rigid part of θ is read off Pinocchio's own joint-torque regressor (``K``, 5 × 20), and its
converse ``B`` (20 × 5, canonical bodies) turns Pinocchio's regressor into θ's columns:
(Y_π(q, q̇, q̈) − Y_π(q, 0, 0)) B[:, :3] gives the (p1, p2, p3) columns and Y_π(q, 0, 0) B[:, 3:]
the (G1, G2) columns. θ is therefore a *gravity-split* parameterization: p3 = a1 G2 / g holds
for every physical body, yet the two are separate columns, as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import AxisError, GravityPlaneError, JointStructureError, NonPhysicalParameterError
from ..exceptions import OffAxisMassError
from ..params import THETA_NAMES, KnownConstants
from .inertia import parameters_from_inertia
from .robot import RobotModel

__all__ = ["TOL_ANGLE", "TOL_AXIS", "TOL_STRUCTURE", "PaperView", "paper_view", "rigid_parameter_map"]

TOL_AXIS = 1e-4
"""Tolerance on axis parallelism and on gravity lying in the plane (|cos|, dimensionless);
``rpy="1.5708 0 0"`` (π/2 rounded) leaves 3.7e-6, well inside."""
TOL_ANGLE = 1e-4
"""Largest accepted angle of a centre of mass off the arm's line, or of the arm off horizontal
at q = 0 [rad]; beyond it the sin terms that θ cannot express are refused."""
TOL_STRUCTURE = 1e-4
"""Largest accepted relative residual |τ_Pinocchio − Y θ| / |τ| on random states: a backstop
behind the geometric checks, of the order of TOL_ANGLE."""


@dataclass(frozen=True, eq=False)
class PaperView:
    """θ of a robot of the paper's structure.

    Attributes:
        joint_names: (arm joint, drum joint).
        link_names: (arm link, drum link).
        regolith_link: The payload link on the drum (``None`` if it has none).
        constants: The paper's known constants (the empty drum's without the regolith).
        m_reg: The regolith link's mass [kg] (0 without one).
        K: π (20,) → (p1, p2, p3, G1, G2), shape (5, 20).
        B: Canonical bodies, shape (20, 5); K[:3] B[:, :3] = I, K[3:] B[:, 3:] = I.
        theta: The robot's true θ, shape (9,).
        structure_residual: max relative |τ_Pinocchio − Y θ| / |τ| over random states.
    """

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
        """Drum + regolith mass [kg]."""
        return self.constants.m_ex + self.m_reg

    def theta_dict(self) -> dict[str, float]:
        """θ keyed by name."""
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


def paper_view(robot: RobotModel, tol_angle: float = TOL_ANGLE) -> PaperView:
    """The θ view of ``robot``; refuses a robot of another structure, saying what differs.

    Raises:
        JointStructureError: not two revolute joints in one chain.
        AxisError: joint axes not parallel, or a positive q1 that lowers the arm.
        GravityPlaneError: gravity not in the plane of motion, or the arm not horizontal at
            q = 0 (the message gives the ``q_offset`` that fixes it).
        OffAxisMassError: a centre of mass off the arm's line.
        NonPhysicalParameterError: a drum without mass.
    """
    model, path = robot.model, robot.urdf_path
    names = _check_chain(robot)
    link_names = (robot.joints[0].child_link, robot.joints[1].child_link)
    if model.inertias[2].mass <= 0:
        raise NonPhysicalParameterError(
            f"the drum body {link_names[1]!r} has no mass; the paper's m2 must be > 0",
            f"{link_names[1]}.mass",
            model.inertias[2].mass,
        )
    q_offset = robot.q_offset
    data = model.createData()
    frame = _arm_frame(model, data, q_offset, names, path, tol_angle)
    h1, h2 = _check_masses_on_line(model, data, frame, names, link_names, q_offset, path, tol_angle)
    pi = robot.pi
    K = rigid_parameter_map(model, q_offset)
    B = _canonical_basis(K, frame)
    theta = np.concatenate([K @ pi, np.array(model.damping), np.array(model.friction)])
    residual = _structure_residual(model, pi, B, K, q_offset)
    if residual > TOL_STRUCTURE:
        raise OffAxisMassError(
            f"Pinocchio's dynamics differ from the paper's structure by {residual:.3g} "
            "(relative torque residual on random states); check the centres of mass and "
            "joint placements",
            path,
            link_names[1],
            float("nan"),
            float("nan"),
        )
    regolith = next((p for p in robot.payloads if p.body == 2), None)
    constants, m_reg = _known_constants(model, frame, h1, h2, robot.gravity, regolith)
    return PaperView(
        joint_names=names,
        link_names=link_names,
        regolith_link=None if regolith is None else regolith.name,
        constants=constants,
        m_reg=m_reg,
        K=K,
        B=B,
        theta=theta,
        structure_residual=residual,
    )


def _check_chain(robot: RobotModel) -> tuple[str, str]:
    """The two joints' names; refuses anything but two revolute joints in one chain."""
    model, path = robot.model, robot.urdf_path
    names = robot.joint_names
    if len(robot.joints) != 2:
        raise JointStructureError(
            f"found {len(names)} actuated joints {list(names)}; the paper's θ needs exactly two "
            "revolute joints in one chain (arm joint, then drum joint); this robot uses its base "
            "parameters instead (`rassor-pin base-params --urdf FILE`)",
            path,
            names,
        )
    for j in robot.joints:
        if j.type != "revolute":
            raise JointStructureError(
                f"joint {j.name!r} is {j.type!r}; the paper's θ needs two revolute joints (arm, "
                "drum); this robot uses its base parameters instead",
                path,
                (j.name,),
            )
    if model.parents[2] != 1:
        raise JointStructureError(
            f"joints {names[0]!r} and {names[1]!r} are not in one chain (the drum joint must "
            "be below the arm joint); attach the drum joint's parent link to the arm",
            path,
            names,
        )
    return names[0], names[1]


def _joint_axes_world(model: pin.Model, data: pin.Data, q: np.ndarray) -> list[np.ndarray]:
    pin.computeJointJacobians(model, data, q)
    axes = []
    for j in (1, 2):
        J = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.WORLD)
        w = np.array(J[3:, j - 1], dtype=float)
        axes.append(w / np.linalg.norm(w))
    return axes


def rigid_parameter_map(model: pin.Model, q_offset: np.ndarray) -> np.ndarray:
    """The 5×20 map K from Pinocchio's π to (p1, p2, p3, G1, G2), read off its regressor.

    With Y_π(q, v, a) Pinocchio's joint-torque regressor (τ = Y_π π) in paper angles:

    * p2 = M22 → row 2 of Y_π(0, 0, e2) − Y_π(0, 0, 0);
    * p1 ± 2 p3 = M11 at q2 = 0 and q2 = π → row 1 of Y_π(q, 0, e1) − Y_π(q, 0, 0);
    * G2 = G_2(0), G1 = G_1(0) − G_2(0) → Y_π(0, 0, 0) (eq. 4 at q = 0).
    """
    data = model.createData()
    z = np.zeros(2)

    def Y(q_paper: np.ndarray, a: np.ndarray) -> np.ndarray:
        return np.array(pin.computeJointTorqueRegressor(model, data, q_paper - q_offset, z, a))

    e1, e2 = np.eye(2)
    q0 = np.zeros(2)
    qpi = np.array([0.0, np.pi])
    G0 = Y(q0, z)
    M11_0 = (Y(q0, e1) - G0)[0]
    Gpi = Y(qpi, z)
    M11_pi = (Y(qpi, e1) - Gpi)[0]
    p2 = (Y(q0, e2) - G0)[1]
    p1 = 0.5 * (M11_0 + M11_pi)
    p3 = 0.25 * (M11_0 - M11_pi)
    return np.vstack([p1, p2, p3, G0[0] - G0[1], G0[1]])


def _first_moment_params(direction: np.ndarray) -> np.ndarray:
    """Parameters [m, mc, I] of a pure first moment (m = 0, mc = direction, I = 0)."""
    params = np.zeros(10)
    params[1:4] = direction
    return params


def _arm_frame(
    model: pin.Model,
    data: pin.Data,
    q_offset: np.ndarray,
    names: tuple[str, str],
    path: object,
    tol_angle: float,
) -> _ArmFrame:
    """The plane of motion at the paper's q = 0; refuses axes that are not parallel and
    horizontal, and an arm that is not horizontal-and-lifted-by-positive-q1."""
    q0 = -q_offset  # the paper's q = 0 in URDF angles
    u1, u2 = _joint_axes_world(model, data, q0)
    _check_axes(u1, u2, names, path)
    pin.forwardKinematics(model, data, q0)
    p1w = np.array(data.oMi[1].translation)
    p2w = np.array(data.oMi[2].translation)
    arm = p2w - p1w
    arm -= (arm @ u1) * u1
    a1 = float(np.linalg.norm(arm))
    if a1 < 1e-9:
        raise JointStructureError(
            f"joint {names[1]!r}'s axis coincides with joint {names[0]!r}'s (arm length {a1} m); "
            "the drum joint must sit at the arm's end",
            path,  # type: ignore[arg-type]
            names,
        )
    x_hat = arm / a1
    _check_arm_direction(u1, x_hat, q_offset, names[0], path, tol_angle)
    return _ArmFrame(
        u1=u1,
        u2=u2,
        p1=p1w,
        p2=p2w,
        a1=a1,
        x_hat=x_hat,
        y_hat=np.cross(u1, x_hat),
        R1=np.array(data.oMi[1].rotation),
        R2=np.array(data.oMi[2].rotation),
    )


def _check_axes(u1: np.ndarray, u2: np.ndarray, names: tuple[str, str], path: object) -> None:
    """Joint 1's axis horizontal (gravity in the plane); joint 2's parallel to it."""
    if abs(u1[2]) > TOL_AXIS:
        raise GravityPlaneError(
            f"joint {names[0]!r}: its axis {np.round(u1, 6).tolist()} (world frame) is not "
            f"horizontal (cos to the vertical {u1[2]:.3g}), so gravity (−z) is not in the plane "
            "of motion; rotate the joint so its axis is horizontal",
            path,  # type: ignore[arg-type]
            names[0],
            float(u1[2]),
        )
    if np.linalg.norm(np.cross(u1, u2)) > TOL_AXIS or float(u1 @ u2) < 0:
        raise AxisError(
            f"joint {names[1]!r}: axis {np.round(u2, 6).tolist()} is not parallel to, and in the "
            f"same direction as, joint {names[0]!r}'s axis {np.round(u1, 6).tolist()} (world "
            "frame); give both joints the same axis",
            path,  # type: ignore[arg-type]
            names[1],
            u2,
        )


def _check_arm_direction(
    u1: np.ndarray,
    x_hat: np.ndarray,
    q_offset: np.ndarray,
    joint: str,
    path: object,
    tol_angle: float,
) -> None:
    """The paper's arm direction at q1 = 0: horizontal, and lifted by a positive q1."""
    target = np.cross(np.array([0.0, 0.0, 1.0]), u1)
    target /= np.linalg.norm(target)
    delta = math.atan2(float(np.cross(u1, x_hat) @ target), float(x_hat @ target))
    if abs(abs(delta) - math.pi) <= tol_angle:
        raise AxisError(
            f"joint {joint!r}: a positive angle lowers the arm (axis "
            f"{np.round(u1, 6).tolist()}), so G1 and G2 would be negative; reverse both joint "
            "axes (e.g. 0 1 0 -> 0 -1 0)",
            path,  # type: ignore[arg-type]
            joint,
            u1,
        )
    if abs(delta) > tol_angle:
        raise GravityPlaneError(
            f"joint {joint!r}: at the paper's q1 = 0 the arm is {math.degrees(delta):.4g}° "
            "away from horizontal-and-lifting-with-positive-q1; the paper needs it horizontal "
            "(G = G1 cos q1 + ...). Rotate the joint's origin, or load with q_offset = "
            f"({q_offset[0] - delta:.6f}, {q_offset[1]:.6f}) rad",
            path,  # type: ignore[arg-type]
            joint,
            delta,
        )


def _check_masses_on_line(
    model: pin.Model,
    data: pin.Data,
    frame: _ArmFrame,
    names: tuple[str, str],
    link_names: tuple[str, str],
    q_offset: np.ndarray,
    path: object,
    tol_angle: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The bodies' first moments about their joints, in the plane (world frame, paper q = 0);
    refuses a centre of mass off the arm's line."""
    u1 = frame.u1

    def first_moment(j: int, origin: np.ndarray) -> np.ndarray:
        inertia = model.inertias[j]
        c = data.oMi[j].act(np.array(inertia.lever))
        h = inertia.mass * (c - origin)
        return h - (h @ u1) * u1

    h1 = first_moment(1, frame.p1)
    h2 = first_moment(2, frame.p2)
    for j, h, origin_name in ((1, h1, names[0]), (2, h2, names[1])):
        mass = float(model.inertias[j].mass)
        along, across = float(h @ frame.x_hat), float(h @ frame.y_hat)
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
            raise OffAxisMassError(
                f"link {link_names[j - 1]!r}: centre of mass is {offset:.4g} m off the arm's line "
                f"through joint {origin_name!r} ({math.degrees(angle):.4g}°), which adds sin "
                "terms the paper's 9-parameter model cannot express; move its <inertial> origin "
                f"onto the line, {fix}",
                path,  # type: ignore[arg-type]
                link_names[j - 1],
                offset,
                angle,
            )
    return h1, h2


def _canonical_basis(K: np.ndarray, frame: _ArmFrame) -> np.ndarray:
    """B: five canonical bodies spanning the paper's structure, in each joint's local frame.

    p3 = a1 G2 / g for every physical body, so no single set of bodies gives p3 without G2:
    the inertial part (p1, p2, p3) and the gravity part (G1, G2) of Pinocchio's regressor
    are mapped separately.
    """
    z10 = np.zeros(10)
    u1l, u2l = frame.R1.T @ frame.u1, frame.R2.T @ frame.u2
    h1_body = np.concatenate([_first_moment_params(frame.R1.T @ frame.x_hat), z10])
    h2_body = np.concatenate([z10, _first_moment_params(frame.R2.T @ frame.x_hat)])
    basis_in = np.column_stack(
        [
            np.concatenate([_dyn(pin.Inertia(0.0, np.zeros(3), np.outer(u1l, u1l))), z10]),
            np.concatenate([z10, _dyn(pin.Inertia(0.0, np.zeros(3), np.outer(u2l, u2l)))]),
            h2_body,
        ]
    )
    basis_g = np.column_stack([h1_body, h2_body])
    return np.hstack(
        [
            basis_in @ np.linalg.inv(K[:3] @ basis_in),
            basis_g @ np.linalg.inv(K[3:] @ basis_g),
        ]
    )


def _dyn(inertia: pin.Inertia) -> np.ndarray:
    return parameters_from_inertia(inertia)


def _known_constants(
    model: pin.Model,
    frame: _ArmFrame,
    h1: np.ndarray,
    h2: np.ndarray,
    gravity: float,
    regolith: object | None,
) -> tuple[KnownConstants, float]:
    """The known constants (the drum's without the regolith link) and the regolith mass."""
    u1l, u2l = frame.R1.T @ frame.u1, frame.R2.T @ frame.u2
    m_reg = h_reg = I_reg = 0.0
    if regolith is not None:
        params = regolith.body_parameters(regolith.mass)  # type: ignore[attr-defined]
        m_reg = float(params[0])
        h_reg = float((frame.R2 @ params[1:4]) @ frame.x_hat)
        I_reg = float(u2l @ _origin_inertia_of(params) @ u2l)
    constants = KnownConstants(
        m1=float(model.inertias[1].mass),
        a1=frame.a1,
        m_ex=float(model.inertias[2].mass) - m_reg,
        g=float(gravity),
        m1_lc1=float(h1 @ frame.x_hat),
        I1=float(u1l @ _origin_inertia(model.inertias[1]) @ u1l),
        drum_first_moment=float(h2 @ frame.x_hat) - h_reg,
        drum_inertia=float(u2l @ _origin_inertia(model.inertias[2]) @ u2l) - I_reg,
    )
    return constants, m_reg


def _origin_inertia(inertia: pin.Inertia) -> np.ndarray:
    """Rotational inertia about the frame's origin [kg·m²] (parallel-axis theorem)."""
    c = np.array(inertia.lever)
    return np.array(inertia.inertia) + inertia.mass * (float(c @ c) * np.eye(3) - np.outer(c, c))


def _origin_inertia_of(params: np.ndarray) -> np.ndarray:
    """The rotational inertia about the origin held by 10 parameters."""
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = params[4:]
    return np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])


def _structure_residual(
    model: pin.Model, pi: np.ndarray, B: np.ndarray, K: np.ndarray, q_offset: np.ndarray
) -> float:
    """max over random states of |Y_π π − Y_θ K π| / (|Y_π π| + scale)."""
    rng = np.random.default_rng(0)
    data = model.createData()
    worst = 0.0
    theta_r = K @ pi
    scale = float(np.abs(theta_r).max()) + 1e-12
    for _ in range(8):
        q = rng.uniform(-np.pi, np.pi, 2) - q_offset
        v = rng.uniform(-2, 2, 2)
        a = rng.uniform(-2, 2, 2)
        Y = np.array(pin.computeJointTorqueRegressor(model, data, q, v, a))
        Yg = np.array(pin.computeJointTorqueRegressor(model, data, q, 0 * v, 0 * a))
        tau = Y @ pi
        tau_theta = (Y - Yg) @ (B[:, :3] @ theta_r[:3]) + Yg @ (B[:, 3:] @ theta_r[3:])
        err = float(np.abs(tau - tau_theta).max())
        worst = max(worst, err / (float(np.abs(tau).max()) + scale))
    return worst
