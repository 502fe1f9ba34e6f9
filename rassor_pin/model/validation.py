"""Checks of a URDF file: well-formedness, joints, plausible and physical numbers, and the
agreement of Pinocchio's model with the file.

The checks run on the XML, where the link and joint names are still known, so that their
messages can name the element to fix. Pinocchio's URDF parser silently drops an element it
cannot read (a number with a trailing space, an XML entity), so after it has built the model,
:func:`check_model_matches_file` compares every number the model uses with the file's and
refuses any difference. The geometric checks of the paper's structure (axes, gravity plane,
centres of mass on the arm's line) run on the Pinocchio model in
:mod:`rassor_pin.model.paper_view`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import (
    AxisError,
    JointStructureError,
    MissingInertiaError,
    NonPhysicalParameterError,
    UrdfMismatchError,
    UrdfParseError,
)


def parse_xml(text: str, path: Path | None) -> ET.Element:
    """The URDF's root element; refuses malformed XML and a root other than ``<robot>``."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        line, col = exc.position
        raise UrdfParseError(
            f"not well-formed XML at line {line}, column {col} ({exc}); is the file truncated?",
            path,
        ) from exc
    if root.tag != "robot":
        raise UrdfParseError(f"the root element is <{root.tag}>, not <robot>", path)
    return root


def has_link(root: ET.Element, name: str) -> bool:
    """Whether the URDF has a link called ``name``."""
    return any(link.get("name") == name for link in root.findall("link"))


IGNORED_TAGS = ("transmission", "gazebo", "ros2_control")
"""Top-level URDF elements that carry no dynamics (ROS control and simulator settings): they
are ignored, and listed in :attr:`RobotModel.ignored <rassor_pin.model.robot.RobotModel>`."""

ACTUATED_TYPES = ("revolute", "continuous", "prismatic")
"""Joint types of an actuated joint; ``fixed`` joints merge their child into the parent."""


def ignored_elements(root: ET.Element) -> tuple[str, ...]:
    """The top-level elements that carry no dynamics, as ``"tag name"`` strings."""
    return tuple(
        f"{el.tag} {el.get('name', '')}".strip() for el in root if el.tag in IGNORED_TAGS
    )


def strip_ignored(root: ET.Element) -> str:
    """The URDF text without its :data:`IGNORED_TAGS` elements (what Pinocchio is given)."""
    clean = ET.Element(root.tag, root.attrib)
    for el in root:
        if el.tag not in IGNORED_TAGS:
            clean.append(el)
    return ET.tostring(clean, encoding="unicode")


def check_xml_structure(root: ET.Element, path: Path | None) -> list[ET.Element]:
    """Joint types, link masses and the moving links' inertials, checked on the XML; returns
    the actuated joints."""
    moving = _moving_joints(root, path)
    _check_numbers(root, path)
    _check_moving_inertials(root, moving, path)
    return moving


def _moving_joints(root: ET.Element, path: Path | None) -> list[ET.Element]:
    """The actuated joints; refuses floating, planar, unknown and ``mimic`` joints."""
    moving = []
    for joint in root.findall("joint"):
        jtype = joint.get("type", "")
        name = joint.get("name", "?")
        mimic = joint.find("mimic")
        if mimic is not None:
            raise JointStructureError(
                f"joint {name!r} mimics joint {mimic.get('joint', '?')!r}: mimic joints (one "
                "motor driving two joints) are not supported; make it an actuated joint of its "
                "own, or fixed",
                path,
                (name,),
            )
        if jtype == "fixed":
            continue
        if jtype not in ACTUATED_TYPES:
            raise JointStructureError(
                f"joint {name!r} is {jtype!r}; only revolute, continuous, prismatic and fixed "
                "joints of a fixed-base robot are handled: make it fixed, or split it into "
                "revolute and prismatic joints",
                path,
                (name,),
            )
        moving.append(joint)
    if not moving:
        raise JointStructureError("has no actuated joint (revolute, continuous or prismatic)", path, ())
    return moving


def _check_numbers(root: ET.Element, path: Path | None) -> None:
    """Every number of the links' inertials and of the joints: finite, plausible, physical."""
    for link in root.findall("link"):
        file_inertial(link, path)
    for joint in root.findall("joint"):
        file_joint(joint, path)


def _check_moving_inertials(root: ET.Element, moving: list[ET.Element], path: Path | None) -> None:
    """The child link of each moving joint has an ``<inertial>``."""
    inertial_links = {
        link.get("name") for link in root.findall("link") if link.find("inertial") is not None
    }
    for joint in moving:
        child = joint.find("child")
        child_name = child.get("link") if child is not None else None
        if child_name not in inertial_links:
            raise MissingInertiaError(
                f"link {child_name!r} (child of joint {joint.get('name')!r}) has no <inertial>; "
                "give it <inertial><mass .../><inertia .../></inertial> (a point mass has "
                "zero inertia entries)",
                path,
                str(child_name),
            )


# --- numbers: plausible ranges ---------------------------------------------------------------

MAX_LINK_MASS_KG = 1e5
"""Largest accepted link mass [kg]: ten times a large excavator's boom."""
MAX_LENGTH_M = 100.0
"""Largest accepted |coordinate| of an ``<origin xyz>`` [m]."""
MAX_INERTIA_KG_M2 = 1e6
"""Largest accepted |entry| of a link's rotational inertia [kg·m²]."""
MIN_AXIS_NORM = 1e-9
"""Shortest accepted ``<axis xyz>`` (it is normalized; a zero axis has no direction)."""
TOL_INERTIA = 1e-9
"""Relative tolerance (to the largest principal moment) of the positivity and triangle
inequality checks of a rotational inertia; CAD exports round to about 1e-12."""
TOL_MATCH = 1e-9
"""Largest accepted relative difference between a number in the file and Pinocchio's."""

_INERTIA_ATTRS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def numbers(
    element: ET.Element | None,
    attr: str,
    n: int,
    where: str,
    path: Path | None,
    default: Sequence[float] | None = None,
) -> np.ndarray:
    """The ``n`` finite numbers of ``<element attr="...">`` (``default`` if the element or
    attribute is absent; refused when there is no default)."""
    raw = None if element is None else element.get(attr)
    tag = "?" if element is None else element.tag
    if raw is None:
        if default is None:
            raise UrdfParseError(f"{where}: <{tag}> has no {attr}=... attribute; add it", path)
        return np.array(default, dtype=float)
    parts = raw.split()
    try:
        values = np.array([float(p) for p in parts], dtype=float)
    except ValueError:
        values = None
    if values is None or values.size != n or not np.all(np.isfinite(values)):
        want = "a finite number" if n == 1 else f"{n} finite numbers separated by spaces"
        raise UrdfParseError(
            f"{where}: <{tag} {attr}={raw!r}> is not {want}; write plain numbers (e.g. "
            f'{attr}="{" ".join(["0.5"] * n)}")',
            path,
        )
    return values


def _rotation_rpy(rpy: np.ndarray) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw rotation Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _origin(parent: ET.Element, where: str, path: Path | None) -> np.ndarray:
    """The 4×4 transform of ``parent``'s ``<origin>`` (identity if absent)."""
    el = parent.find("origin")
    xyz = numbers(el, "xyz", 3, where, path, (0.0, 0.0, 0.0))
    rpy = numbers(el, "rpy", 3, where, path, (0.0, 0.0, 0.0))
    if np.max(np.abs(xyz)) > MAX_LENGTH_M:
        raw_xyz = "" if el is None else el.get("xyz", "")
        raise NonPhysicalParameterError(
            f"{path or '<string>'}: {where}: <origin xyz={raw_xyz!r}> is more than "
            f"{MAX_LENGTH_M:g} m from its frame; is it in mm? Give metres",
            f"{where}.origin",
            xyz.tolist(),
        )
    T = np.eye(4)
    T[:3, :3] = _rotation_rpy(rpy)
    T[:3, 3] = xyz
    return T


@dataclass(frozen=True)
class FileInertial:
    """A link's ``<inertial>`` as written in the file (link frame).

    Attributes:
        mass: [kg].
        origin: 4×4 transform of the centre-of-mass frame in the link frame.
        inertia: Rotational inertia about the centre of mass, in the link frame [kg·m²].
    """

    mass: float
    origin: np.ndarray
    inertia: np.ndarray


def file_inertial(link: ET.Element, path: Path | None) -> FileInertial | None:
    """The link's inertial, its numbers checked: finite, plausible, physical."""
    el = link.find("inertial")
    if el is None:
        return None
    name = link.get("name", "?")
    where = f"link {name!r}"
    mass_el = el.find("mass")
    mass = float(numbers(mass_el, "value", 1, where, path)[0])
    if mass < 0 or mass > MAX_LINK_MASS_KG:
        raise NonPhysicalParameterError(
            f"{path or '<string>'}: link {name!r}: mass {mass} kg must be >= 0 (and at most "
            f"{MAX_LINK_MASS_KG:g} kg); fix its <mass value=...>",
            f"{name}.mass",
            mass,
        )
    T = _origin(el, f"{where} <inertial>", path)
    inertia_el = el.find("inertia")
    if inertia_el is None:
        raise UrdfParseError(
            f"{where}: <inertial> has no <inertia ixx=... iyy=... izz=... ixy=... ixz=... "
            'iyz=.../>; add one (a point mass has all six "0")',
            path,
        )
    v = {a: float(numbers(inertia_el, a, 1, where, path)[0]) for a in _INERTIA_ATTRS}
    Ic = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    _check_rotational_inertia(Ic, name, path)
    R = T[:3, :3]
    return FileInertial(mass, T, R @ Ic @ R.T)


def _check_rotational_inertia(Ic: np.ndarray, link: str, path: Path | None) -> None:
    """Entries within MAX_INERTIA_KG_M2, principal moments >= 0 and each at most the sum of
    the other two (the triangle inequality every rigid body satisfies)."""
    if np.max(np.abs(Ic)) > MAX_INERTIA_KG_M2:
        raise NonPhysicalParameterError(
            f"{path or '<string>'}: link {link!r}: an <inertia> entry is "
            f"{np.max(np.abs(Ic)):.3g} kg·m², more than {MAX_INERTIA_KG_M2:g}; fix ixx..izz "
            "(in kg·m², not g·mm²)",
            f"{link}.inertia",
            Ic.tolist(),
        )
    eig = np.linalg.eigvalsh(Ic)
    scale = max(float(eig.max()), 0.0)
    if eig.min() < -TOL_INERTIA * max(1.0, scale):
        raise NonPhysicalParameterError(
            f"link {link!r}: rotational inertia about its centre of mass has eigenvalue "
            f"{eig.min():.3g} kg·m² < 0; fix ixx..izz",
            f"{link}.inertia",
            eig.tolist(),
        )
    if eig[0] + eig[1] < eig[2] - TOL_INERTIA * scale:
        raise NonPhysicalParameterError(
            f"{path or '<string>'}: link {link!r}: principal moments of inertia "
            f"{', '.join(f'{e:.6g}' for e in eig)} kg·m² break the triangle inequality "
            f"({eig[0]:.6g} + {eig[1]:.6g} < {eig[2]:.6g}): no rigid body has them; fix "
            "ixx..izz (a point mass has all six 0)",
            f"{link}.inertia",
            eig.tolist(),
        )


# --- the file's model, compared with Pinocchio's ---------------------------------------------


@dataclass(frozen=True)
class FileJoint:
    """A joint as written in the file.

    Attributes:
        name, type, parent, child: As in the file.
        origin: 4×4 transform of the joint frame in the parent link's frame.
        axis: Unit axis in the joint frame (revolute joints).
        limits: (lower, upper, effort, velocity) (revolute joints).
        dynamics: (damping, friction).
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, float, float, float]
    dynamics: tuple[float, float]


def file_joint(joint: ET.Element, path: Path | None) -> FileJoint:
    """A joint's numbers, checked: finite, plausible origin, non-zero axis."""
    name = joint.get("name", "?")
    where = f"joint {name!r}"
    parent, child = joint.find("parent"), joint.find("child")
    axis = numbers(joint.find("axis"), "xyz", 3, where, path, (1.0, 0.0, 0.0))
    norm = float(np.linalg.norm(axis))
    jtype = joint.get("type", "")
    if jtype != "fixed" and norm < MIN_AXIS_NORM:
        raise AxisError(
            f'joint {name!r}: <axis xyz="{" ".join(f"{a:g}" for a in axis)}"> has no direction '
            '(zero length); give the joint\'s axis as a unit vector, e.g. xyz="0 -1 0"',
            path,
            name,
            axis,
        )
    limits = (0.0, 0.0, 0.0, 0.0)
    lim = joint.find("limit")
    if jtype in ("revolute", "prismatic", "continuous") and lim is not None:
        limits = tuple(
            float(numbers(lim, a, 1, where, path, (0.0,))[0])
            for a in ("lower", "upper", "effort", "velocity")
        )  # type: ignore[assignment]
    dyn = joint.find("dynamics")
    dynamics = tuple(
        float(numbers(dyn, a, 1, where, path, (0.0,))[0]) for a in ("damping", "friction")
    )
    return FileJoint(
        name=name,
        type=jtype,
        parent="" if parent is None else parent.get("link", ""),
        child="" if child is None else child.get("link", ""),
        origin=_origin(joint, where, path),
        axis=axis / norm if norm >= MIN_AXIS_NORM else axis,
        limits=limits,  # type: ignore[arg-type]
        dynamics=dynamics,  # type: ignore[arg-type]
    )


def check_model_matches_file(
    model: pin.Model, root: ET.Element, path: Path | None, parser_said: str = ""
) -> None:
    """Refuse any number of Pinocchio's model that differs from the file's.

    Compared: each moving body's mass, centre of mass and rotational inertia (the sum of its
    links'), each fixed link's inertia, the joints' placements, axes, limits, damping and
    friction. ``parser_said`` is what Pinocchio's parser printed (quoted in the message).
    """
    joints = {j.get("name", "?"): file_joint(j, path) for j in root.findall("joint")}
    inertials = {link.get("name", "?"): file_inertial(link, path) for link in root.findall("link")}
    by_child = {j.child: j for j in joints.values()}
    hint = _parser_hint(parser_said)
    for jid in range(1, model.njoints):
        fj = joints.get(model.names[jid])
        if fj is None:
            continue
        parent_T = _in_body_frame(fj.parent, by_child)[1]
        _compare_joint(model, jid, fj, parent_T, path, hint)
    for jid in range(1, model.njoints):
        _compare_body(model, jid, by_child, inertials, path, hint)


def _in_body_frame(link: str, by_child: dict[str, FileJoint]) -> tuple[str | None, np.ndarray]:
    """The moving joint that carries ``link`` (``None``: the root) and the link frame's
    transform in that joint's frame, through the fixed joints above it."""
    T = np.eye(4)
    seen: set[str] = set()
    while link in by_child and link not in seen:
        seen.add(link)
        j = by_child[link]
        if j.type != "fixed":
            return j.name, T
        T = j.origin @ T
        link = j.parent
    return None, T


def _close(a: Any, b: Any, scale: float = 1.0) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.all(np.abs(a - b) <= TOL_MATCH * max(scale, float(np.max(np.abs(a))), 1e-300)))


def _mismatch(
    path: Path | None, element: str, attribute: str, file_value: Any, model_value: Any, hint: str
) -> UrdfMismatchError:
    fv = np.round(np.asarray(file_value, dtype=float), 12).tolist()
    mv = np.round(np.asarray(model_value, dtype=float), 12).tolist()
    return UrdfMismatchError(
        f"{element}: the file gives {attribute} = {fv}, but Pinocchio's URDF parser read "
        f"{mv}{hint}; write every number of {element} plainly (no spaces inside the quotes, "
        'no XML entities, e.g. value="5.0"), so that the model uses the numbers checked',
        path,
        element,
        attribute,
        file_value,
        model_value,
    )


def _parser_hint(said: str) -> str:
    lines = [ln.strip() for ln in said.splitlines() if ln.strip() and " at line " not in ln]
    return f" (the parser said: {'; '.join(lines[:4])})" if lines else ""


def _compare_joint(
    model: pin.Model,
    jid: int,
    fj: FileJoint,
    parent_T: np.ndarray,
    path: Path | None,
    hint: str,
) -> None:
    where = f"joint {fj.name!r}"
    T = parent_T @ fj.origin
    M = model.jointPlacements[jid]
    if not _close(T[:3, 3], M.translation, MAX_LENGTH_M * 1e-6):
        raise _mismatch(path, where, "origin xyz", T[:3, 3], M.translation, hint)
    if not _close(T[:3, :3], M.rotation):
        raise _mismatch(path, where, "origin rotation", T[:3, :3], M.rotation, hint)
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL)
    iv = model.joints[jid].idx_v
    iq = model.joints[jid].idx_q
    motion = J[:3, iv] if fj.type == "prismatic" else J[3:, iv]
    axis = np.array(motion, dtype=float)
    if not _close(fj.axis, axis):
        raise _mismatch(path, where, "axis xyz", fj.axis, axis, hint)
    if fj.type == "continuous":  # no position limits (Pinocchio's are on cos and sin)
        want: tuple[float, ...] = fj.limits[2:]
        got: tuple[float, ...] = (model.effortLimit[iv], model.velocityLimit[iv])
    else:
        want = fj.limits
        got = (
            model.lowerPositionLimit[iq],
            model.upperPositionLimit[iq],
            model.effortLimit[iv],
            model.velocityLimit[iv],
        )
    if not _close(want, got):
        raise _mismatch(path, where, "limit (lower, upper, effort, velocity)", want, got, hint)
    got_dyn = (model.damping[iv], model.friction[iv])
    if not _close(fj.dynamics, got_dyn):
        raise _mismatch(path, where, "dynamics (damping, friction)", fj.dynamics, got_dyn, hint)


def _link_inertia(fi: FileInertial | None, T: np.ndarray) -> pin.Inertia:
    """A link's inertia in its body's joint frame (``T``: the link frame in that frame)."""
    if fi is None:
        return pin.Inertia.Zero()
    M = pin.SE3(T[:3, :3], T[:3, 3])
    com = fi.origin[:3, 3]
    return M.act(pin.Inertia(fi.mass, com, fi.inertia))


def _compare_body(
    model: pin.Model,
    jid: int,
    by_child: dict[str, FileJoint],
    inertials: dict[str, FileInertial | None],
    path: Path | None,
    hint: str,
) -> None:
    """The body's inertia against the sum of its links'; on a difference, the link (fixed
    links are compared one by one with their frames) whose numbers Pinocchio read otherwise."""
    name = model.names[jid]
    links = [
        (link, T)
        for link in inertials
        for carrier, T in [_in_body_frame(link, by_child)]
        if carrier == name
    ]
    total = pin.Inertia.Zero()
    for link, T in links:
        total = total + _link_inertia(inertials[link], T)
    got = model.inertias[jid]
    if _inertia_close(total, got):
        return
    for link, T in links:
        if by_child[link].type != "fixed":
            continue
        want = _link_inertia(inertials[link], T)
        have = _frame_inertia(model, link, by_child[link].name)
        if have is not None and not _inertia_close(want, have):
            raise _inertia_mismatch(path, link, want, have, hint)
    own = by_child_name(by_child, name)
    raise _inertia_mismatch(path, own, total, got, hint)


def by_child_name(by_child: dict[str, FileJoint], joint: str) -> str:
    """The child link of the joint called ``joint``."""
    return next((j.child for j in by_child.values() if j.name == joint), joint)


def _frame_inertia(model: pin.Model, link: str, joint: str) -> pin.Inertia | None:
    """Pinocchio's inertia of a fixed link (on its fixed joint's and its body's frames)."""
    total = None
    for fname in (joint, link):
        if model.existFrame(fname):
            f = model.frames[model.getFrameId(fname)]
            part = f.placement.act(f.inertia)
            total = part if total is None else total + part
    return total


def _inertia_close(a: pin.Inertia, b: pin.Inertia) -> bool:
    scale = max(abs(a.mass), abs(b.mass), 1e-300)
    return (
        _close(a.mass, b.mass, scale)
        and _close(a.mass * np.array(a.lever), b.mass * np.array(b.lever), scale * 1e-3)
        and _close(a.inertia, b.inertia, scale * 1e-6)
    )


def _inertia_mismatch(
    path: Path | None, link: str, want: pin.Inertia, have: pin.Inertia, hint: str
) -> UrdfMismatchError:
    where = f"link {link!r} <inertial>"
    if not _close(want.mass, have.mass, max(want.mass, have.mass, 1e-300)):
        return _mismatch(path, where, "mass [kg]", want.mass, have.mass, hint)
    if not _close(want.lever, have.lever, 1e-3):
        return _mismatch(path, where, "centre of mass [m]", want.lever, have.lever, hint)
    return _mismatch(path, where, "rotational inertia [kg·m²]", want.inertia, have.inertia, hint)
