"""Checks of a URDF on its XML, where a message can name the link or joint to fix: joint types,
every number finite, plausible and physical. Pinocchio's parser silently drops what it cannot
read (a number with a trailing space, an XML entity), so :func:`check_model_matches_file` then
compares every number the model uses with the file's."""

from __future__ import annotations

import math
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
from .inertia import rotational_inertia
from .robot import fixed_link_inertia

IGNORED_TAGS = ("transmission", "gazebo", "ros2_control")
"""Top-level elements that carry no dynamics (ROS control, simulator settings): ignored."""
ACTUATED_TYPES = ("revolute", "continuous", "prismatic")
"""Joint types of an actuated joint; ``fixed`` joints merge their child into the parent."""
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


def ignored_elements(root: ET.Element) -> tuple[str, ...]:
    """The top-level :data:`IGNORED_TAGS` elements, as ``"tag name"`` strings."""
    return tuple(f"{el.tag} {el.get('name', '')}".strip() for el in root if el.tag in IGNORED_TAGS)


def strip_ignored(root: ET.Element) -> str:
    """The URDF text without its :data:`IGNORED_TAGS` elements (what Pinocchio is given)."""
    clean = ET.Element(root.tag, root.attrib)
    clean.extend(el for el in root if el.tag not in IGNORED_TAGS)
    return ET.tostring(clean, encoding="unicode")


def check_xml_structure(
    root: ET.Element, path: Path | None
) -> tuple[dict[str, FileJoint], dict[str, pin.Inertia | None]]:
    """Joint types (floating, planar, unknown and ``mimic`` joints refused), every number of
    the links' inertials and of the joints, an ``<inertial>`` on each moving link; returns the
    file's joints and links' inertials by name."""
    moving = []
    for joint in root.findall("joint"):
        jtype, name, mimic = joint.get("type", ""), joint.get("name", "?"), joint.find("mimic")
        if mimic is not None:
            msg = (
                f"joint {name!r} mimics joint {mimic.get('joint', '?')!r}: mimic joints (one "
                "motor driving two joints) are not supported; make it an actuated joint of its "
                "own, or fixed"
            )
            raise JointStructureError(msg, path, (name,))
        if jtype != "fixed" and jtype not in ACTUATED_TYPES:
            msg = (
                f"joint {name!r} is {jtype!r}; only revolute, continuous, prismatic and fixed "
                "joints of a fixed-base robot are handled: make it fixed, or split it into "
                "revolute and prismatic joints"
            )
            raise JointStructureError(msg, path, (name,))
        if jtype != "fixed":
            moving.append(joint)
    if not moving:
        msg = "has no actuated joint (revolute, continuous or prismatic)"
        raise JointStructureError(msg, path, ())
    inertials = {link.get("name", "?"): file_inertial(link, path) for link in root.findall("link")}
    joints = {j.get("name", "?"): file_joint(j, path) for j in root.findall("joint")}
    with_inertial = {
        lk.get("name") for lk in root.findall("link") if lk.find("inertial") is not None
    }
    for joint in moving:
        child = joint.find("child")
        child_name = child.get("link") if child is not None else None
        if child_name not in with_inertial:
            msg = (
                f"link {child_name!r} (child of joint {joint.get('name')!r}) has no <inertial>; "
                "give it <inertial><mass .../><inertia .../></inertial> (a point mass has "
                "zero inertia entries)"
            )
            raise MissingInertiaError(msg, path, str(child_name))
    return joints, inertials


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
    try:
        values = np.array([float(p) for p in raw.split()], dtype=float)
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


def _number(element: ET.Element | None, attr: str, where: str, path: Path | None) -> float:
    """One finite number of ``<element attr>``, 0 if absent."""
    return float(numbers(element, attr, 1, where, path, (0.0,))[0])


def _origin(parent: ET.Element, where: str, path: Path | None) -> np.ndarray:
    """The 4×4 transform of ``parent``'s ``<origin>`` (identity if absent)."""
    el = parent.find("origin")
    xyz = numbers(el, "xyz", 3, where, path, (0.0, 0.0, 0.0))
    rpy = numbers(el, "rpy", 3, where, path, (0.0, 0.0, 0.0))
    if np.max(np.abs(xyz)) > MAX_LENGTH_M:
        raw_xyz = "" if el is None else el.get("xyz", "")
        msg = (
            f"{path or '<string>'}: {where}: <origin xyz={raw_xyz!r}> is more than "
            f"{MAX_LENGTH_M:g} m from its frame; is it in mm? Give metres"
        )
        raise NonPhysicalParameterError(msg, f"{where}.origin", xyz.tolist())
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(rpy)  # URDF's fixed-axis Rz(yaw) Ry(pitch) Rx(roll)
    T[:3, 3] = xyz
    return T


def file_inertial(link: ET.Element, path: Path | None) -> pin.Inertia | None:
    """The link's ``<inertial>`` as written (in the link frame), its numbers checked: finite,
    plausible, physical."""
    el = link.find("inertial")
    if el is None:
        return None
    name = link.get("name", "?")
    where = f"link {name!r}"
    mass = float(numbers(el.find("mass"), "value", 1, where, path)[0])
    if mass < 0 or mass > MAX_LINK_MASS_KG:
        msg = (
            f"{path or '<string>'}: link {name!r}: mass {mass} kg must be >= 0 (and at most "
            f"{MAX_LINK_MASS_KG:g} kg); fix its <mass value=...>"
        )
        raise NonPhysicalParameterError(msg, f"{name}.mass", mass)
    T = _origin(el, f"{where} <inertial>", path)
    inertia_el = el.find("inertia")
    if inertia_el is None:
        raise UrdfParseError(
            f"{where}: <inertial> has no <inertia ixx=... iyy=... izz=... ixy=... ixz=... "
            'iyz=.../>; add one (a point mass has all six "0")',
            path,
        )
    v = {a: float(numbers(inertia_el, a, 1, where, path)[0]) for a in _INERTIA_ATTRS}
    Ic = rotational_inertia([v[a] for a in ("ixx", "ixy", "iyy", "ixz", "iyz", "izz")])
    _check_rotational_inertia(Ic, name, path)
    R = T[:3, :3]
    return pin.Inertia(mass, T[:3, 3], R @ Ic @ R.T)


def _check_rotational_inertia(Ic: np.ndarray, link: str, path: Path | None) -> None:
    """Entries within MAX_INERTIA_KG_M2, principal moments >= 0 and each at most the sum of
    the other two (the triangle inequality every rigid body satisfies)."""
    if np.max(np.abs(Ic)) > MAX_INERTIA_KG_M2:
        msg = (
            f"{path or '<string>'}: link {link!r}: an <inertia> entry is "
            f"{np.max(np.abs(Ic)):.3g} kg·m², more than {MAX_INERTIA_KG_M2:g}; fix ixx..izz "
            "(in kg·m², not g·mm²)"
        )
        raise NonPhysicalParameterError(msg, f"{link}.inertia", Ic.tolist())
    eig = np.linalg.eigvalsh(Ic)
    scale = max(float(eig.max()), 0.0)
    if eig.min() < -TOL_INERTIA * max(1.0, scale):
        msg = (
            f"link {link!r}: rotational inertia about its centre of mass has eigenvalue "
            f"{eig.min():.3g} kg·m² < 0; fix ixx..izz"
        )
        raise NonPhysicalParameterError(msg, f"{link}.inertia", eig.tolist())
    if eig[0] + eig[1] < eig[2] - TOL_INERTIA * scale:
        msg = (
            f"{path or '<string>'}: link {link!r}: principal moments of inertia "
            f"{', '.join(f'{e:.6g}' for e in eig)} kg·m² break the triangle inequality "
            f"({eig[0]:.6g} + {eig[1]:.6g} < {eig[2]:.6g}): no rigid body has them; fix "
            "ixx..izz (a point mass has all six 0)"
        )
        raise NonPhysicalParameterError(msg, f"{link}.inertia", eig.tolist())


@dataclass(frozen=True)
class FileJoint:
    """A joint as written: ``origin`` (4×4, in the parent link's frame), unit ``axis``,
    ``limits`` (lower, upper, effort, velocity), ``dynamics`` (damping, friction)."""

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, ...]
    dynamics: tuple[float, ...]


def file_joint(joint: ET.Element, path: Path | None) -> FileJoint:
    """A joint's numbers, checked: finite, plausible origin, non-zero axis."""
    name, jtype = joint.get("name", "?"), joint.get("type", "")
    where = f"joint {name!r}"
    parent, child = joint.find("parent"), joint.find("child")
    axis = numbers(joint.find("axis"), "xyz", 3, where, path, (1.0, 0.0, 0.0))
    norm = float(np.linalg.norm(axis))
    if jtype != "fixed" and norm < MIN_AXIS_NORM:
        msg = (
            f'joint {name!r}: <axis xyz="{" ".join(f"{a:g}" for a in axis)}"> has no direction '
            '(zero length); give the joint\'s axis as a unit vector, e.g. xyz="0 -1 0"'
        )
        raise AxisError(msg, path, name, axis)
    lim, dyn = joint.find("limit"), joint.find("dynamics")
    # a continuous joint may omit <limit>: unbounded effort and rate (as Pinocchio reads it)
    inf = math.inf
    limits: tuple[float, ...] = (-inf, inf, inf, inf) if jtype == "continuous" else (0.0,) * 4
    if jtype in ACTUATED_TYPES and lim is not None:
        limits = tuple(
            _number(lim, a, where, path) for a in ("lower", "upper", "effort", "velocity")
        )
    return FileJoint(
        name=name,
        type=jtype,
        parent="" if parent is None else parent.get("link", ""),
        child="" if child is None else child.get("link", ""),
        origin=_origin(joint, where, path),
        axis=axis / norm if norm >= MIN_AXIS_NORM else axis,
        limits=limits,
        dynamics=tuple(_number(dyn, a, where, path) for a in ("damping", "friction")),
    )


def parser_hint(said: str) -> str:
    """What Pinocchio's parser printed, as `` (the parser said: …)`` (empty if nothing)."""
    lines = [ln.strip() for ln in said.splitlines() if ln.strip() and " at line " not in ln]
    return f" (the parser said: {'; '.join(lines[:4])})" if lines else ""


def check_model_matches_file(
    model: pin.Model,
    joints: dict[str, FileJoint],
    inertials: dict[str, pin.Inertia | None],
    path: Path | None,
    parser_said: str = "",
) -> None:
    """Refuse any number of Pinocchio's model that differs from the file's (``joints``,
    ``inertials``: :func:`check_xml_structure`'s): each joint's placement, axis, limits,
    damping and friction, each body's inertia (the sum of its links'), each fixed link's.
    ``parser_said``: what Pinocchio's parser printed (quoted)."""
    by_child = {j.child: j for j in joints.values()}
    hint = parser_hint(parser_said)
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    for jid in range(1, model.njoints):
        fj = joints.get(model.names[jid])
        if fj is not None:
            _compare_joint(model, data, jid, fj, _in_body_frame(fj.parent, by_child)[1], path, hint)
    for jid in range(1, model.njoints):
        _compare_body(model, jid, by_child, inertials, path, hint)


def _in_body_frame(link: str, by_child: dict[str, FileJoint]) -> tuple[str | None, np.ndarray]:
    """The moving joint that carries ``link`` (``None``: the root) and the link frame's
    transform in that joint's frame, through the fixed joints above it."""
    T = np.eye(4)
    while link in by_child:  # a tree: Pinocchio has built it
        j = by_child[link]
        if j.type != "fixed":
            return j.name, T
        T = j.origin @ T
        link = j.parent
    return None, T


def _close(a: Any, b: Any, scale: float = 1.0) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    tol = TOL_MATCH * max(scale, float(np.abs(a[np.isfinite(a)]).max(initial=0.0)), 1e-300)
    with np.errstate(invalid="ignore"):  # inf − inf: equal infinities compare by ==
        return bool(np.all((a == b) | (np.abs(a - b) <= tol)))


def _mismatch(
    path: Path | None, element: str, attribute: str, file_value: Any, model_value: Any, hint: str
) -> UrdfMismatchError:
    fv = np.round(np.asarray(file_value, dtype=float), 12).tolist()
    mv = np.round(np.asarray(model_value, dtype=float), 12).tolist()
    msg = (
        f"{element}: the file gives {attribute} = {fv}, but Pinocchio's URDF parser read "
        f"{mv}{hint}; write every number of {element} plainly (no spaces inside the quotes, "
        'no XML entities, e.g. value="5.0"), so that the model uses the numbers checked'
    )
    return UrdfMismatchError(msg, path, element, attribute, file_value, model_value)


def _compare_joint(
    model: pin.Model,
    data: pin.Data,
    jid: int,
    fj: FileJoint,
    parent_T: np.ndarray,
    path: Path | None,
    hint: str,
) -> None:
    """One joint against the file (``data``: Jacobians at the neutral configuration)."""
    T = parent_T @ fj.origin
    M, iq, iv = model.jointPlacements[jid], model.joints[jid].idx_q, model.joints[jid].idx_v
    J = np.asarray(pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL)).reshape(6, -1)
    axis = np.array(J[:3, iv] if fj.type == "prismatic" else J[3:, iv], dtype=float)
    got: tuple[float, ...] = (model.effortLimit[iv], model.velocityLimit[iv])
    want = fj.limits[2:]
    if fj.type != "continuous":  # a continuous joint's position limits are on (cos, sin)
        want, got = fj.limits, (model.lowerPositionLimit[iq], model.upperPositionLimit[iq], *got)
    for attribute, file_value, model_value, scale in (
        ("origin xyz", T[:3, 3], M.translation, MAX_LENGTH_M * 1e-6),
        ("origin rotation", T[:3, :3], M.rotation, 1.0),
        ("axis xyz", fj.axis, axis, 1.0),
        ("limit (lower, upper, effort, velocity)", want, got, 1.0),
        ("dynamics (damping, friction)", fj.dynamics, (model.damping[iv], model.friction[iv]), 1.0),
    ):
        if not _close(file_value, model_value, scale):
            raise _mismatch(path, f"joint {fj.name!r}", attribute, file_value, model_value, hint)


def _link_inertia(inertia: pin.Inertia | None, T: np.ndarray) -> pin.Inertia:
    """A link's inertia in its body's joint frame (``T``: the link frame in that frame)."""
    return pin.Inertia.Zero() if inertia is None else pin.SE3(T[:3, :3], T[:3, 3]).act(inertia)


def _compare_body(
    model: pin.Model,
    jid: int,
    by_child: dict[str, FileJoint],
    inertials: dict[str, pin.Inertia | None],
    path: Path | None,
    hint: str,
) -> None:
    """The body's inertia against the sum of its links'; on a difference, the link (fixed
    links are compared one by one with their frames) whose numbers Pinocchio read otherwise."""
    name = model.names[jid]
    links = [(lk, T) for lk in inertials for c, T in [_in_body_frame(lk, by_child)] if c == name]
    total = pin.Inertia.Zero()
    for link, T in links:
        total = total + _link_inertia(inertials[link], T)
    if _inertia_close(total, model.inertias[jid]):
        return
    for link, T in links:
        if by_child[link].type != "fixed":
            continue
        want = _link_inertia(inertials[link], T)
        exists = model.existFrame(link, pin.FrameType.BODY)
        if exists and not _inertia_close(want, have := fixed_link_inertia(model, link)):
            raise _inertia_mismatch(path, link, want, have, hint)
    own = next((j.child for j in by_child.values() if j.name == name), name)
    raise _inertia_mismatch(path, own, total, model.inertias[jid], hint)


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
