"""Checks of a URDF on its XML, before Pinocchio sees it, where a message can name the link or
joint to fix: joint types, every number finite, plausible and physical. Pinocchio's parser
silently drops what it cannot read (a number with a trailing space, an XML entity), so
:func:`check_model_matches_file` then compares every number the model uses with the file's."""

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
    UrdfError,
    UrdfMismatchError,
    UrdfParseError,
)
from .inertia import rotational_inertia
from .robot import MAX_LINK_MASS_KG, fixed_link_inertia

IGNORED_TAGS = ("transmission", "gazebo", "ros2_control")
"""Top-level elements that carry no dynamics (ROS control, simulator settings): ignored."""
ACTUATED_TYPES = ("revolute", "continuous", "prismatic")
"""Joint types of an actuated joint; ``fixed`` joints merge their child into the parent."""
MAX_LENGTH_M = 100.0
"""Largest accepted |coordinate| of an ``<origin xyz>`` [m]."""
MAX_INERTIA_KG_M2 = 1e6
"""Largest accepted |entry| of a link's rotational inertia [kg·m²]."""
MIN_AXIS_NORM = 1e-9
"""Shortest accepted ``<axis xyz>`` (it is normalized; a zero axis has no direction)."""
TOL_INERTIA = 1e-9
"""Relative tolerance (to the largest principal moment) of the positivity and triangle
inequality checks of a rotational inertia; CAD exports round to about 1e-12."""
TOL_AXIS_NORM = 1e-6
"""An ``<axis xyz>`` whose length differs from 1 by more than this is normalized with a note
(CAD exports write 5–6 digits: |u| − 1 ≈ 1e-6)."""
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


def fix_joints(root: ET.Element, names: Sequence[str], path: Path | None) -> list[str]:
    """Make the named joints ``fixed`` at q = 0 (their ``<mimic>`` removed), in place; returns
    a note per joint. UrdfError for a name that is no joint."""
    joints = {j.get("name", "?"): j for j in root.findall("joint")}
    for name in names:
        if name not in joints:
            raise UrdfError(f"fixed joint {name!r}: no such joint (joints: {list(joints)})", path)
        joint = joints[name]
        for mimic in joint.findall("mimic"):
            joint.remove(mimic)
        joint.set("type", "fixed")
    return [f"joint {n!r} held fixed at q = 0 (as asked)" for n in names]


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
                f"own, or fixed (--fix-joint {name}, load_model(fixed_joints=[{name!r}]))"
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
    for joint in moving:
        child = joint.find("child")
        child_name = child.get("link") if child is not None else None
        if inertials.get(str(child_name)) is None:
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
    return float(numbers(element, attr, 1, where, path, (0.0,))[0])  # 0 if absent


def _origin(parent: ET.Element, where: str, path: Path | None) -> np.ndarray:
    """The 4×4 transform of ``parent``'s ``<origin>`` (identity if absent), plausible."""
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
    """The link's ``<inertial>`` (in the link frame), checked: finite, plausible, physical."""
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
            f"{path or '<string>'}: link {link!r}: rotational inertia about its centre of mass "
            f"has eigenvalue {eig.min():.3g} kg·m² < 0; fix ixx..izz"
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
    """A joint as written: ``origin`` (4×4, in the parent link's frame), unit ``axis`` (the
    file's length ``axis_norm``), ``limits`` (lower, upper, effort, velocity), ``dynamics``
    (damping, friction)."""

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    limits: tuple[float, ...]
    dynamics: tuple[float, ...]
    axis_norm: float = 1.0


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
        axis_norm=norm,
    )


def axis_notes(joints: dict[str, FileJoint]) -> list[str]:
    """A note per moving joint whose ``<axis>`` is not of unit length (Pinocchio, like the URDF
    specification, normalizes it)."""
    return [
        f"joint {j.name!r}: <axis> of length {j.axis_norm:.6g} normalized to "
        f"{np.round(j.axis, 6).tolist()}"
        for j in joints.values()
        if j.type != "fixed" and abs(j.axis_norm - 1.0) > TOL_AXIS_NORM
    ]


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
    damping and friction, each body's inertia (the sum of its links'), each fixed link's."""
    check = _Comparison(
        model, {j.child: j for j in joints.values()}, path, parser_hint(parser_said)
    )
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    for jid in range(1, model.njoints):
        if (fj := joints.get(model.names[jid])) is not None:
            check.joint(data, jid, fj)
    for jid in range(1, model.njoints):
        check.body(jid, inertials)


def _close(a: Any, b: Any, scale: float = 1.0) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    tol = TOL_MATCH * max(scale, float(np.abs(a[np.isfinite(a)]).max(initial=0.0)), 1e-300)
    with np.errstate(invalid="ignore"):  # inf − inf: equal infinities compare by ==
        return bool(np.all((a == b) | (np.abs(a - b) <= tol)))


def _inertia_close(a: pin.Inertia, b: pin.Inertia) -> bool:
    scale = max(abs(a.mass), abs(b.mass), 1e-300)
    return (
        _close(a.mass, b.mass, scale)
        and _close(a.mass * np.array(a.lever), b.mass * np.array(b.lever), scale * 1e-3)
        and _close(a.inertia, b.inertia, scale * 1e-6)
    )


@dataclass(frozen=True)
class _Comparison:
    """Pinocchio's ``model`` against the file's joints (``by_child``: by child link)."""

    model: pin.Model
    by_child: dict[str, FileJoint]
    path: Path | None
    hint: str

    def in_body_frame(self, link: str) -> tuple[str | None, np.ndarray]:
        """The moving joint carrying ``link`` (``None``: the root), and the link frame in it."""
        T = np.eye(4)
        while link in self.by_child:  # a tree: Pinocchio has built it
            j = self.by_child[link]
            if j.type != "fixed":
                return j.name, T
            T = j.origin @ T
            link = j.parent
        return None, T

    def mismatch(self, element: str, attribute: str, want: Any, got: Any) -> UrdfMismatchError:
        fv = np.round(np.asarray(want, dtype=float), 12).tolist()
        mv = np.round(np.asarray(got, dtype=float), 12).tolist()
        msg = (
            f"{element}: the file gives {attribute} = {fv}, but Pinocchio's URDF parser read "
            f"{mv}{self.hint}; write every number of {element} plainly (no spaces inside the "
            'quotes, no XML entities, e.g. value="5.0"), so that the model uses the numbers '
            "checked"
        )
        return UrdfMismatchError(msg, self.path, element, attribute, want, got)

    def joint(self, data: pin.Data, jid: int, fj: FileJoint) -> None:
        """One joint (``data``: the Jacobians at the neutral configuration)."""
        model = self.model
        T = self.in_body_frame(fj.parent)[1] @ fj.origin
        M, iq, iv = model.jointPlacements[jid], model.joints[jid].idx_q, model.joints[jid].idx_v
        J = np.asarray(pin.getJointJacobian(model, data, jid, pin.LOCAL)).reshape(6, -1)
        axis = np.array(J[:3, iv] if fj.type == "prismatic" else J[3:, iv], dtype=float)
        got: tuple[float, ...] = (model.effortLimit[iv], model.velocityLimit[iv])
        want = fj.limits[2:]
        if fj.type != "continuous":  # a continuous joint's position limits are on (cos, sin)
            want = fj.limits
            got = (model.lowerPositionLimit[iq], model.upperPositionLimit[iq], *got)
        friction = (model.damping[iv], model.friction[iv])
        for attribute, file_value, model_value, scale in (
            ("origin xyz", T[:3, 3], M.translation, MAX_LENGTH_M * 1e-6),
            ("origin rotation", T[:3, :3], M.rotation, 1.0),
            ("axis xyz", fj.axis, axis, 1.0),
            ("limit (lower, upper, effort, velocity)", want, got, 1.0),
            ("dynamics (damping, friction)", fj.dynamics, friction, 1.0),
        ):
            if not _close(file_value, model_value, scale):
                raise self.mismatch(f"joint {fj.name!r}", attribute, file_value, model_value)

    def body(self, jid: int, inertials: dict[str, pin.Inertia | None]) -> None:
        """The body's inertia against the sum of its links'; on a difference, the link (fixed
        links compared one by one) whose numbers Pinocchio read otherwise."""
        name = self.model.names[jid]
        links = [(lk, T) for lk in inertials for c, T in [self.in_body_frame(lk)] if c == name]
        total = pin.Inertia.Zero()
        for link, T in links:
            total = total + _link_inertia(inertials[link], T)
        if _inertia_close(total, self.model.inertias[jid]):
            return
        for link, T in links:
            if self.by_child[link].type != "fixed":
                continue
            want = _link_inertia(inertials[link], T)
            exists = self.model.existFrame(link, pin.FrameType.BODY)
            if exists and not _inertia_close(want, have := fixed_link_inertia(self.model, link)):
                raise self.inertia_mismatch(link, want, have)
        own = next((j.child for j in self.by_child.values() if j.name == name), name)
        raise self.inertia_mismatch(own, total, self.model.inertias[jid])

    def inertia_mismatch(self, link: str, want: pin.Inertia, have: pin.Inertia) -> Exception:
        where = f"link {link!r} <inertial>"
        if not _close(want.mass, have.mass, max(want.mass, have.mass, 1e-300)):
            return self.mismatch(where, "mass [kg]", want.mass, have.mass)
        if not _close(want.lever, have.lever, 1e-3):
            return self.mismatch(where, "centre of mass [m]", want.lever, have.lever)
        return self.mismatch(where, "rotational inertia [kg·m²]", want.inertia, have.inertia)


def _link_inertia(inertia: pin.Inertia | None, T: np.ndarray) -> pin.Inertia:
    return pin.Inertia.Zero() if inertia is None else pin.SE3(T[:3, :3], T[:3, 3]).act(inertia)
