"""URDF variants of an arm + drum robot: other arm length, masses, drum offset, friction.

A variant is built with yourdfpy from a source URDF (the shipped ``urdf/rassor.urdf`` by
default, or your robot's), validated with :func:`rassor_pin.model.loading.load_model` and returned
as URDF text; the source file is never modified. What each setting changes, in the source's
own frames (the paper's conventions, checked by ``load_model``):

* ``arm_length`` (a1 [m]): the drum joint's origin moves along the arm's line (the line from
  the arm joint's axis to the drum joint's axis, in the arm link's frame) so that the axes are
  ``arm_length`` apart. The arm link's centre of mass, and the origins of its visuals and
  collisions, are scaled along that line by the same ratio (box sizes along the line too), so
  the shipped point-mass arm keeps its mass at the tip. The arm's rotational inertia about its
  centre of mass is kept; other links fixed to the arm keep their places.
* ``arm_mass`` (m1 [kg]): the arm link's own mass is set so that the arm body (with every link
  fixed to it) weighs ``arm_mass``; its inertia tensor scales with it, its centre of mass stays.
* ``drum_mass`` (m_ex [kg]): likewise for the empty drum (the drum body without the regolith
  link): the drum link's own mass is set so that m_ex = ``drum_mass``.
* ``regolith_mass`` (m_reg [kg]): the regolith link's mass (its inertia scales with it and its
  centre of mass stays, so in the shipped URDF a2 is kept and m2 = m_ex + m_reg). A source
  without a regolith link gets one: a point mass on a fixed joint ``regolith_joint`` at the
  drum's centre of mass (or at ``com_offset``).
* ``com_offset`` (a2 [m]): the drum link's and the regolith link's centres of mass are put
  ``com_offset`` from the drum axis, on the arm's line at the paper's q2 = 0 (pointing away
  from the arm's pivot). Other links fixed to the drum keep their places.
* ``damping`` (f_v1, f_v2 [N·m·s/rad]) and ``friction`` (f_s1, f_s2 [N·m]): the joints'
  ``<dynamics damping friction>``.

yourdfpy keeps links, joints and materials: other top-level elements (``<transmission>``,
``<gazebo>``) and comments are dropped (the variant gets its own header comment), and relative
mesh file names are made absolute so the variant loads its meshes from any folder. Each of
these is reported in :attr:`Variant.notes`.
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yourdfpy
from lxml import etree

from ..exceptions import (
    NonPhysicalParameterError,
    OutputExistsError,
    UrdfError,
    UrdfParseError,
    input_file_problem,
)
from ..params import THETA_NAMES
from .loading import LUNAR_GRAVITY, REGOLITH_LINK, RobotModel, load_model, urdf_path
from .validation import read_urdf_file

__all__ = [
    "Variant",
    "VariantSettings",
    "build_variant",
    "make_variant",
    "write_variant",
]

DIGITS = 12
"""Significant digits of the numbers a variant writes (lengths [m], masses [kg], inertias)."""


def _clean(x: float) -> float:
    """``x`` rounded to :data:`DIGITS` significant digits (0.49999999999999994 → 0.5)."""
    return float(f"{float(x):.{DIGITS}g}") + 0.0


@dataclass(frozen=True)
class VariantSettings:
    """What a variant changes; ``None`` keeps the source's value.

    Attributes:
        arm_length: a1, distance between the joint axes [m] (> 0).
        arm_mass: m1, the arm body's mass [kg] (>= 0).
        drum_mass: m_ex, the empty drum's mass [kg] (>= 0).
        regolith_mass: m_reg, the regolith link's mass [kg] (>= 0).
        com_offset: a2, distance of the drum's and the regolith's centres of mass from the
            drum axis [m] (> 0; at 0 the regolith mass is not identifiable: p2 = G2 = 0).
        damping: Viscous friction (f_v1, f_v2) [N·m·s/rad] (>= 0).
        friction: Coulomb friction (f_s1, f_s2) [N·m] (>= 0).

    Raises:
        NonPhysicalParameterError: a negative or non-finite mass, a length <= 0, negative
            friction.
    """

    arm_length: float | None = None
    arm_mass: float | None = None
    drum_mass: float | None = None
    regolith_mass: float | None = None
    com_offset: float | None = None
    damping: tuple[float, float] | None = None
    friction: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name, unit in (("arm_length", "m"), ("com_offset", "m")):
            value = getattr(self, name)
            if value is not None and not (_finite(value) and value > 0):
                hint = (
                    "; at a2 = 0 the drum's centre of mass is on its axis and the regolith mass "
                    "cannot be identified (p2 = G2 = 0); a negative a2 breaks the q2 = 0 "
                    "convention (load with q_offset[1] + π instead)"
                    if name == "com_offset"
                    else ""
                )
                raise NonPhysicalParameterError(
                    f"{name} = {value!r} {unit} must be a finite length > 0{hint}", name, value
                )
        for name in ("arm_mass", "drum_mass", "regolith_mass"):
            value = getattr(self, name)
            if value is not None and not (_finite(value) and value >= 0):
                raise NonPhysicalParameterError(
                    f"{name} = {value!r} kg must be a finite mass >= 0", name, value
                )
        for name, unit in (("damping", "N·m·s/rad"), ("friction", "N·m")):
            value = getattr(self, name)
            if value is None:
                continue
            pair = tuple(value)
            if len(pair) != 2 or not all(_finite(v) and v >= 0 for v in pair):
                raise NonPhysicalParameterError(
                    f"{name} = {value!r} must be two finite numbers >= 0 [{unit}] (arm joint, "
                    "drum joint)",
                    name,
                    value,
                )
            object.__setattr__(self, name, (float(pair[0]), float(pair[1])))

    def changes(self) -> dict[str, Any]:
        """The settings that are not ``None``."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


@dataclass(frozen=True, eq=False)
class Variant:
    """A validated variant.

    Attributes:
        text: The URDF's XML text.
        robot: The variant loaded (and validated) by :func:`load_model`, without geometry.
        settings: What was changed.
        source: The source URDF file (``None`` for a source given as text).
        notes: What was done beyond the settings (dropped elements, rewritten mesh paths, ...).
    """

    text: str
    robot: RobotModel
    settings: VariantSettings
    source: Path | None
    notes: tuple[str, ...] = field(default=())

    @property
    def a2(self) -> float:
        """Distance of the drum + regolith centre of mass from the drum axis,
        a2 = G2 / (g m2) [m] (any drum, not only point masses)."""
        return float(self.robot.theta[4] / (self.robot.gravity * self.robot.m2))


def _finite(x: Any) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


# --- geometry helpers ----------------------------------------------------------------------


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about the unit ``axis`` by ``angle`` [rad] (Rodrigues)."""
    a = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _origin(T: np.ndarray | None) -> np.ndarray:
    return np.eye(4) if T is None else np.array(T, dtype=float)


def _along(v: np.ndarray, d: np.ndarray, scale: float) -> np.ndarray:
    """``v`` with its component along the unit vector ``d`` multiplied by ``scale``."""
    along = float(v @ d)
    return v + (scale - 1.0) * along * d


class _Editor:
    """The source's yourdfpy robot with lookups by name."""

    def __init__(self, urdf: yourdfpy.URDF) -> None:
        self.urdf = urdf
        self.robot = urdf.robot

    def link(self, name: str) -> yourdfpy.Link:
        for lk in self.robot.links:
            if lk.name == name:
                return lk
        raise UrdfError(f"no link named {name!r}")

    def joint(self, name: str) -> yourdfpy.Joint:
        for j in self.robot.joints:
            if j.name == name:
                return j
        raise UrdfError(f"no joint named {name!r}")

    def joint_of_child(self, link: str) -> yourdfpy.Joint | None:
        return next((j for j in self.robot.joints if j.child == link), None)

    def rigid_links(self, link: str, exclude: set[str]) -> list[str]:
        """Links fixed (transitively) below ``link``, without ``link`` and ``exclude`` subtrees."""
        out: list[str] = []
        stack = [link]
        while stack:
            parent = stack.pop()
            for j in self.robot.joints:
                if j.parent == parent and j.type == "fixed" and j.child not in exclude:
                    out.append(j.child)
                    stack.append(j.child)
        return out

    def mass(self, link: str) -> float:
        inertial = self.link(link).inertial
        return 0.0 if inertial is None or inertial.mass is None else float(inertial.mass)


def _set_own_mass(ed: _Editor, link: str, mass: float, name: str, notes: list[str]) -> None:
    """Give ``link`` its own mass [kg]; its inertia tensor scales, its centre of mass stays."""
    lk = ed.link(link)
    inertial = lk.inertial
    if inertial is None:
        inertial = yourdfpy.Inertial(origin=np.eye(4), mass=0.0, inertia=np.zeros((3, 3)))
        lk.inertial = inertial
    old = 0.0 if inertial.mass is None else float(inertial.mass)
    tensor = np.zeros((3, 3)) if inertial.inertia is None else np.array(inertial.inertia, float)
    if old > 0:
        tensor = tensor * (mass / old)
    elif np.any(tensor != 0):
        notes.append(
            f"link {link!r} had no mass but a rotational inertia; its inertia tensor is kept "
            f"as it was for the new {name} = {mass:g} kg"
        )
    inertial.mass = _clean(mass)
    inertial.inertia = np.vectorize(_clean)(tensor)


# --- building ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _ArmLine:
    """The arm's line in the source's frames.

    Attributes:
        u1: Joint 1's unit axis (arm link frame).
        u2: Joint 2's unit axis (drum link frame).
        p2: The drum joint's origin in the arm link's frame [m].
        a1: The source's arm length [m].
        d: Unit vector from joint 1's axis to joint 2's axis (arm link frame).
        d2: The same line in the drum link's frame at the paper's q2 = 0.
    """

    u1: np.ndarray
    u2: np.ndarray
    p2: np.ndarray
    a1: float
    d: np.ndarray
    d2: np.ndarray


def build_variant(
    source: str | Path | None = None,
    settings: VariantSettings | None = None,
    *,
    source_text: str | None = None,
    gravity: float = LUNAR_GRAVITY,
    q_offset: Sequence[float] = (0.0, 0.0),
    regolith_link: str = REGOLITH_LINK,
    **changes: Any,
) -> Variant:
    """Build and validate a variant of a URDF.

    The source is loaded once (validating it and naming its joints), and the variant once.

    Args:
        source: The source URDF file (default: the shipped ``urdf/rassor.urdf``).
        settings: What to change; keyword ``changes`` (the fields of :class:`VariantSettings`,
            e.g. ``arm_length=0.4``) override it.
        source_text: The source as URDF text instead of a file.
        gravity: Magnitude of gravity [m/s²], for validation and θ.
        q_offset: q_paper = q_urdf + q_offset [rad] of the source (and of the variant).
        regolith_link: Name of the regolith link (fixed to the drum).

    Returns:
        The variant, loaded by :func:`load_model`.

    Raises:
        NonPhysicalParameterError: a bad setting (negative mass, zero length, ...), or a mass
            smaller than that of the links fixed to the body.
        UrdfError: the source does not fit the paper's structure, or the variant does not.
    """
    settings = dataclasses.replace(settings or VariantSettings(), **changes)
    notes: list[str] = []
    path, text = _read_source(source, source_text)
    offset = np.asarray(q_offset, dtype=float).reshape(2)
    base = load_model(
        path,
        gravity,
        q_offset=q_offset,
        urdf_string=source_text,
        regolith_link=regolith_link,
        with_geometry=False,
    )
    _note_dropped(text, notes)
    urdf = _read_yourdfpy(text, path)
    ed = _Editor(urdf)
    _apply_settings(ed, base, settings, regolith_link, offset, path, notes)
    if source_text is None and path is not None:
        _absolute_meshes(ed, path.parent, notes)
    if not settings.changes():
        notes.append("no changes requested: the variant is a normalized copy of the source")
    robot = load_model(
        urdf_string=_to_text(urdf, ""),
        gravity=gravity,
        q_offset=tuple(offset.tolist()),
        regolith_link=regolith_link,
        with_geometry=False,
    )
    # The header is an XML comment: the model it describes is the one just validated.
    final = _to_text(urdf, _header(path, settings, robot, offset))
    robot = dataclasses.replace(robot, urdf_text=final)
    return Variant(final, robot, settings, path, tuple(notes))


def _read_source(source: str | Path | None, source_text: str | None) -> tuple[Path | None, str]:
    """The source's path (``None`` for text) and its text."""
    if source_text is not None:
        return None, source_text
    path = Path(source) if source is not None else urdf_path()
    return path, read_urdf_file(path)


def _read_yourdfpy(text: str, path: Path | None) -> yourdfpy.URDF:
    try:
        return yourdfpy.URDF.load(
            io.BytesIO(text.encode("utf-8")),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
            filename_handler=yourdfpy.filename_handler_null,
        )
    except Exception as exc:  # yourdfpy raises many kinds
        raise UrdfParseError(f"yourdfpy could not read it ({exc})", path) from exc


def _apply_settings(
    ed: _Editor,
    base: RobotModel,
    settings: VariantSettings,
    regolith_link: str,
    offset: np.ndarray,
    path: Path | None,
    notes: list[str],
) -> None:
    """Edit the source's yourdfpy robot in place, one setting after the other."""
    arm_joint, drum_joint = (ed.joint(n) for n in base.joint_names)
    arm, drum = arm_joint.child, drum_joint.child
    reg_joint = ed.joint_of_child(regolith_link) if base.regolith_link is not None else None
    line = _arm_line(arm_joint, drum_joint, offset)
    if settings.arm_length is not None:
        _set_arm_length(ed, arm, drum_joint, line, settings.arm_length, notes)
    if settings.arm_mass is not None:
        _set_body_mass(ed, arm, "arm", settings.arm_mass, set(), notes)
    exclude = {regolith_link} if reg_joint is not None else set()
    if settings.drum_mass is not None:
        _set_body_mass(ed, drum, "drum", settings.drum_mass, exclude, notes)
    if settings.regolith_mass is not None:
        if reg_joint is None:
            reg_joint = _add_regolith_link(ed, drum, regolith_link, line, settings, notes)
        _set_own_mass(ed, regolith_link, settings.regolith_mass, "regolith_mass", notes)
    if settings.com_offset is not None:
        _set_com_offset(ed, drum, reg_joint, regolith_link, line, settings.com_offset, path)
        others = ed.rigid_links(drum, exclude=exclude)
        if others:
            notes.append(
                f"links fixed to the drum ({', '.join(others)}) keep their places, so the "
                "combined a2 differs from com_offset"
            )
    for attr in ("damping", "friction"):
        values = getattr(settings, attr)
        if values is None:
            continue
        for j, v in zip((arm_joint, drum_joint), values, strict=True):
            dyn = j.dynamics or yourdfpy.Dynamics()
            setattr(dyn, attr, float(v))
            j.dynamics = dyn


def _arm_line(
    arm_joint: yourdfpy.Joint, drum_joint: yourdfpy.Joint, offset: np.ndarray
) -> _ArmLine:
    """The arm's line from joint 1's axis to joint 2's, in the arm's and the drum's frames."""
    u1 = np.asarray(arm_joint.axis if arm_joint.axis is not None else (1.0, 0.0, 0.0), float)
    u1 = u1 / np.linalg.norm(u1)
    T2 = _origin(drum_joint.origin)
    p2 = T2[:3, 3].copy()
    p_perp = p2 - float(p2 @ u1) * u1
    a1 = float(np.linalg.norm(p_perp))
    d = p_perp / a1
    # In the drum link's frame at the paper's q2 = 0 (URDF angle −offset[1]).
    u2 = np.asarray(drum_joint.axis if drum_joint.axis is not None else (1.0, 0.0, 0.0), float)
    u2 = u2 / np.linalg.norm(u2)
    R_drum = T2[:3, :3] @ _rotation(u2, -float(offset[1]))
    d2 = R_drum.T @ d
    d2 = d2 - float(d2 @ u2) * u2
    return _ArmLine(u1=u1, u2=u2, p2=p2, a1=a1, d=d, d2=d2 / np.linalg.norm(d2))


def _set_arm_length(
    ed: _Editor,
    arm: str,
    drum_joint: yourdfpy.Joint,
    line: _ArmLine,
    length: float,
    notes: list[str],
) -> None:
    """Move the drum joint along the arm's line; scale the arm link's inertial origin, its
    visuals' and collisions' origins (and box sizes) along the line by the same ratio."""
    ratio = length / line.a1
    T2 = _origin(drum_joint.origin)
    T2[:3, 3] = [_clean(x) for x in float(line.p2 @ line.u1) * line.u1 + length * line.d]
    drum_joint.origin = T2
    lk = ed.link(arm)
    if lk.inertial is not None:
        T = _origin(lk.inertial.origin)
        T[:3, 3] = [_clean(x) for x in _along(T[:3, 3], line.d, ratio)]
        lk.inertial.origin = T
    for item in [*lk.visuals, *lk.collisions]:
        T = _origin(item.origin)
        T[:3, 3] = [_clean(x) for x in _along(T[:3, 3], line.d, ratio)]
        item.origin = T
        box = item.geometry.box if item.geometry is not None else None
        if box is not None:
            local = T[:3, :3].T @ line.d  # the arm's line in the box's frame
            size = np.array(box.size, dtype=float)
            for i in range(3):
                if abs(abs(local[i]) - 1.0) < 1e-9:
                    size[i] = _clean(size[i] * ratio)
            box.size = size
    others = ed.rigid_links(arm, exclude=set())
    if others:
        notes.append(
            f"links fixed to the arm ({', '.join(others)}) keep their places; only the "
            f"arm link's centre of mass moved with the drum axis"
        )


def _set_body_mass(
    ed: _Editor, link: str, body: str, mass: float, exclude: set[str], notes: list[str]
) -> None:
    """Set ``link``'s own mass so that its body (with the links fixed to it, but not
    ``exclude``) weighs ``mass`` [kg]."""
    name = f"{body}_mass"
    others = ed.rigid_links(link, exclude=exclude)
    rest = sum(ed.mass(n) for n in others)
    own = mass - rest
    if own < -1e-12:
        raise NonPhysicalParameterError(
            f"{name} = {mass:g} kg is less than the {rest:g} kg of the links fixed to the "
            f"{body} ({', '.join(others)}); give at least {rest:g} kg",
            name,
            mass,
        )
    _set_own_mass(ed, link, max(own, 0.0), name, notes)


def _add_regolith_link(
    ed: _Editor,
    drum: str,
    regolith_link: str,
    line: _ArmLine,
    settings: VariantSettings,
    notes: list[str],
) -> yourdfpy.Joint:
    """A massless point link on a fixed joint at the drum's centre of mass (or com_offset)."""
    a2 = settings.com_offset
    if a2 is None:
        inertial = ed.link(drum).inertial
        c = _origin(None if inertial is None else inertial.origin)[:3, 3]
        a2 = float(c @ line.d2)
        if not a2 > 1e-9:
            raise NonPhysicalParameterError(
                f"the source has no {regolith_link!r} link and its drum's centre of mass is "
                "on the drum axis, so a new regolith link has no place; give com_offset "
                "(--com-offset) too",
                "com_offset",
                a2,
            )
    T = np.eye(4)
    T[:3, 3] = [_clean(x) for x in a2 * line.d2]
    ed.robot.links.append(
        yourdfpy.Link(
            name=regolith_link,
            inertial=yourdfpy.Inertial(origin=np.eye(4), mass=0.0, inertia=np.zeros((3, 3))),
        )
    )
    joint = yourdfpy.Joint(
        name=f"{regolith_link}_joint", type="fixed", parent=drum, child=regolith_link, origin=T
    )
    ed.robot.joints.append(joint)
    notes.append(
        f"the source had no {regolith_link!r} link: added a point mass on a fixed joint "
        f"{joint.name!r}, {a2:g} m from the drum axis"
    )
    return joint


def _set_com_offset(
    ed: _Editor,
    drum: str,
    reg_joint: yourdfpy.Joint | None,
    regolith_link: str,
    line: _ArmLine,
    a2: float,
    path: Path | None,
) -> None:
    """Put the drum link's and the regolith link's centres of mass a2 from the drum axis."""
    lk = ed.link(drum)
    if lk.inertial is not None:
        T = _origin(lk.inertial.origin)
        c = T[:3, 3]
        T[:3, 3] = [_clean(x) for x in float(c @ line.u2) * line.u2 + a2 * line.d2]
        lk.inertial.origin = T
    if reg_joint is None:
        return
    if reg_joint.parent != drum:
        raise UrdfError(
            f"the {regolith_link!r} link hangs from {reg_joint.parent!r}, not from the "
            f"drum link {drum!r}; com_offset can only move a regolith link fixed "
            "directly to the drum",
            path,
        )
    Tj = _origin(reg_joint.origin)
    reg = ed.link(regolith_link)
    c_local = _origin(None if reg.inertial is None else reg.inertial.origin)[:3, 3]
    cur = Tj[:3, 3] + Tj[:3, :3] @ c_local
    target = float(cur @ line.u2) * line.u2 + a2 * line.d2
    Tj[:3, 3] = [_clean(x) for x in Tj[:3, 3] + (target - cur)]
    reg_joint.origin = Tj


def make_variant(
    source: str | Path | None = None,
    settings: VariantSettings | None = None,
    **kwargs: Any,
) -> str:
    """URDF text of a validated variant; the arguments are those of :func:`build_variant`."""
    return build_variant(source, settings, **kwargs).text


def write_variant(
    out: str | Path,
    source: str | Path | None = None,
    settings: VariantSettings | None = None,
    *,
    force: bool = False,
    **kwargs: Any,
) -> Variant:
    """Build a variant and write it to ``out``.

    Args:
        out: The new URDF file (its folder is created).
        source, settings, kwargs: As for :func:`build_variant`.
        force: Replace ``out`` if it exists (never the source file itself).

    Returns:
        The variant.

    Raises:
        UrdfError: ``out`` exists (without ``force``), or is the source file.
        NonPhysicalParameterError, UrdfError: as :func:`build_variant`.
    """
    out = Path(out)
    src = Path(source) if source is not None else (None if "source_text" in kwargs else urdf_path())
    problem = None if src is None else input_file_problem(src)
    if problem is not None:
        raise UrdfParseError(f"{problem}; give the path of a .urdf file", src)
    if src is not None and out.exists() and os.path.samefile(out, src):
        raise OutputExistsError(
            "is the source URDF; a variant never overwrites its source: choose another --out",
            out,
        )
    if out.exists() and not force:
        raise OutputExistsError(
            "already exists; choose another --out, or pass --force to replace it",
            out,
        )
    if out.exists() and out.is_dir():
        raise UrdfError("is a folder; give the path of the .urdf file to write", out)
    variant = build_variant(source, settings, **kwargs)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    try:
        tmp.write_text(variant.text, encoding="utf-8")
        if force:
            os.replace(tmp, out)
        else:
            try:
                os.link(tmp, out)  # atomic "create if absent"
            except FileExistsError as exc:
                raise UrdfError("appeared while the variant was being written", out) from exc
            except OSError:  # no hard links (some file systems): fall back
                if out.exists():
                    raise UrdfError("already exists; pass --force to replace it", out) from None
                os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return variant


# --- text ----------------------------------------------------------------------------------


def _note_dropped(text: str, notes: list[str]) -> None:
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return
    dropped = sorted({c.tag for c in root if c.tag not in ("link", "joint", "material")})
    if dropped:
        notes.append(
            "yourdfpy keeps links, joints and materials only: dropped "
            + ", ".join(f"<{t}>" for t in dropped)
            + " elements of the source"
        )


def _absolute_meshes(ed: _Editor, folder: Path, notes: list[str]) -> None:
    changed = 0
    for lk in ed.robot.links:
        for item in [*lk.visuals, *lk.collisions]:
            mesh = item.geometry.mesh if item.geometry is not None else None
            if mesh is None or mesh.filename is None:
                continue
            name = str(mesh.filename)
            if "://" in name or os.path.isabs(name):
                continue
            mesh.filename = str((folder / name).resolve())
            changed += 1
    if changed:
        notes.append(f"{changed} relative mesh file name(s) made absolute (relative to {folder})")


def _to_text(urdf: yourdfpy.URDF, header: str) -> str:
    tree = urdf.write_xml()
    root = tree.getroot()
    if header:
        root.insert(0, etree.Comment(header))
    data = etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="utf-8")
    return data.decode("utf-8")


def _header(
    path: Path | None, settings: VariantSettings, robot: RobotModel, offset: np.ndarray
) -> str:
    from .. import __version__

    c = robot.constants
    th = robot.theta
    a2 = th[4] / (robot.gravity * robot.m2)
    changes = settings.changes() or {"(none)": ""}
    lines = [
        "",
        f"  A variant written by rassor-pin {__version__} (`rassor-pin variant`) from",
        f"  {path if path is not None else '<URDF text>'}, with:",
        *(f"    {k} = {v}" for k, v in changes.items()),
        "  Conventions: those of the source (arm horizontal at q1 = 0 and lifted by a positive",
        "  q1; drum's centre of mass on the arm's line at q2 = 0; friction in <dynamics damping",
        f"  friction>); `rassor-pin theta` checks them. q_offset used: {offset.tolist()} rad.",
        f"  Known: m1 = {c.m1:.9g} kg, a1 = {c.a1:.9g} m, m_ex = {c.m_ex:.9g} kg; "
        f"m_reg = {robot.m_reg:.9g} kg, m2 = {robot.m2:.9g} kg, a2 = {a2:.9g} m.",
        f"  theta at g = {robot.gravity:g} m/s^2: ["
        + ", ".join(f"{n}={v:.9g}" for n, v in zip(THETA_NAMES, th, strict=True))
        + "]",
        "",
    ]
    return "\n".join(lines).replace("--", "- -")
