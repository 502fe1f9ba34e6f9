"""Editing a URDF of the paper's structure with yourdfpy (for :mod:`rassor_pin.model.variant`):
link masses, arm length, the regolith link and centre-of-mass offsets."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

from ..exceptions import NonPhysicalParameterError, UrdfError

DIGITS = 12
"""Significant digits of the numbers written into a variant (clean text, no 0.49999999999999994)."""


def _clean(x: float) -> float:
    return float(f"{float(x):.{DIGITS}g}") + 0.0  # 0.49999999999999994 → 0.5


def _cleaned(v: np.ndarray) -> list[float]:
    return [_clean(x) for x in v]


def _origin(T: np.ndarray | None) -> np.ndarray:
    return np.eye(4) if T is None else np.array(T, dtype=float)


class Editor:
    """The source's yourdfpy robot with lookups by name; its file ``path`` (``None`` for text),
    the ``notes`` on what the edits did."""

    def __init__(self, urdf: yourdfpy.URDF, path: Path | None, notes: list[str]) -> None:
        self.robot, self.path, self.notes = urdf.robot, path, notes

    def link(self, name: str) -> yourdfpy.Link:
        return next(lk for lk in self.robot.links if lk.name == name)

    def joint(self, name: str) -> yourdfpy.Joint:
        return next(j for j in self.robot.joints if j.name == name)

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


def set_own_mass(ed: Editor, link: str, mass: float, name: str) -> None:
    """Give ``link`` its own mass [kg]; its inertia tensor scales, its centre of mass stays."""
    lk = ed.link(link)
    lk.inertial = lk.inertial or yourdfpy.Inertial(np.eye(4), 0.0, np.zeros((3, 3)))
    inertial = lk.inertial
    old = 0.0 if inertial.mass is None else float(inertial.mass)
    tensor = np.zeros((3, 3)) if inertial.inertia is None else np.array(inertial.inertia, float)
    if old > 0:
        tensor = tensor * (mass / old)
    elif np.any(tensor != 0):
        ed.notes.append(
            f"link {link!r} had no mass but a rotational inertia; its inertia tensor is kept "
            f"as it was for the new {name} = {mass:g} kg"
        )
    inertial.mass = _clean(mass)
    inertial.inertia = np.vectorize(_clean)(tensor)


@dataclass(frozen=True)
class ArmLine:
    """The arm's line: the joints' unit axes ``u1``, ``u2`` and the unit vector ``d`` from axis 1
    to axis 2 (arm link frame; ``u2`` in the drum link's), the drum joint's origin ``p2`` [m],
    the arm length ``a1`` [m], and ``d2``: ``d`` in the drum link's frame at the paper's q2 = 0."""

    u1: np.ndarray
    u2: np.ndarray
    p2: np.ndarray
    a1: float
    d: np.ndarray
    d2: np.ndarray


def arm_line(arm_joint: yourdfpy.Joint, drum_joint: yourdfpy.Joint, offset: np.ndarray) -> ArmLine:
    """The arm's line from joint 1's axis to joint 2's, in the arm's and the drum's frames."""
    u1, u2 = (np.asarray(j.axis, float) / np.linalg.norm(j.axis) for j in (arm_joint, drum_joint))
    T2 = _origin(drum_joint.origin)
    p2 = T2[:3, 3].copy()
    p_perp = p2 - float(p2 @ u1) * u1
    a1 = float(np.linalg.norm(p_perp))
    d = p_perp / a1
    # in the drum link's frame at the paper's q2 = 0 (URDF angle −offset[1])
    d2 = (T2[:3, :3] @ pin.exp3(-float(offset[1]) * u2)).T @ d
    d2 = d2 - float(d2 @ u2) * u2
    return ArmLine(u1, u2, p2, a1, d, d2 / np.linalg.norm(d2))


def set_arm_length(
    ed: Editor, arm: str, drum_joint: yourdfpy.Joint, line: ArmLine, length: float
) -> None:
    """Move the drum joint along the arm's line; scale the arm link's inertial origin, its
    visuals' and collisions' origins (and box sizes) along the line by the same ratio."""
    ratio = length / line.a1
    T2 = _origin(drum_joint.origin)
    T2[:3, 3] = _cleaned(float(line.p2 @ line.u1) * line.u1 + length * line.d)
    drum_joint.origin = T2
    lk = ed.link(arm)
    for item in [*([lk.inertial] if lk.inertial is not None else []), *lk.visuals, *lk.collisions]:
        T = _origin(item.origin)
        T[:3, 3] = _cleaned(T[:3, 3] + (ratio - 1.0) * float(T[:3, 3] @ line.d) * line.d)
        item.origin = T
        geometry = getattr(item, "geometry", None)  # an inertial has none
        box = geometry.box if geometry is not None else None
        if box is not None:
            local = T[:3, :3].T @ line.d  # the arm's line in the box's frame
            size = np.array(box.size, dtype=float)
            for i in range(3):
                if abs(abs(local[i]) - 1.0) < 1e-9:
                    size[i] = _clean(size[i] * ratio)
            box.size = size
    if others := ed.rigid_links(arm, exclude=set()):
        ed.notes.append(
            f"links fixed to the arm ({', '.join(others)}) keep their places; only the "
            f"arm link's centre of mass moved with the drum axis"
        )


def set_body_mass(ed: Editor, link: str, body: str, mass: float, exclude: set[str]) -> None:
    """Set ``link``'s own mass so that its body (with the links fixed to it, but not
    ``exclude``) weighs ``mass`` [kg]."""
    name = f"{body}_mass"
    others = ed.rigid_links(link, exclude=exclude)
    rest = sum(ed.mass(n) for n in others)
    if mass - rest < -1e-12:
        msg = (
            f"{name} = {mass:g} kg is less than the {rest:g} kg of the links fixed to the "
            f"{body} ({', '.join(others)}); give at least {rest:g} kg"
        )
        raise NonPhysicalParameterError(msg, name, mass)
    set_own_mass(ed, link, max(mass - rest, 0.0), name)


def add_regolith_link(
    ed: Editor, drum: str, regolith_link: str, line: ArmLine, com_offset: float | None
) -> yourdfpy.Joint:
    """A massless point link on a fixed joint at the drum's centre of mass (or com_offset)."""
    a2 = com_offset
    if a2 is None:
        inertial = ed.link(drum).inertial
        a2 = float(_origin(None if inertial is None else inertial.origin)[:3, 3] @ line.d2)
        if not a2 > 1e-9:
            msg = (
                f"the source has no {regolith_link!r} link and its drum's centre of mass is "
                "on the drum axis, so a new regolith link has no place; give com_offset "
                "(--com-offset) too"
            )
            raise NonPhysicalParameterError(msg, "com_offset", a2)
    T = np.eye(4)
    T[:3, 3] = _cleaned(a2 * line.d2)
    inertial = yourdfpy.Inertial(np.eye(4), 0.0, np.zeros((3, 3)))
    ed.robot.links.append(yourdfpy.Link(name=regolith_link, inertial=inertial))
    joint = yourdfpy.Joint(
        name=f"{regolith_link}_joint", type="fixed", parent=drum, child=regolith_link, origin=T
    )
    ed.robot.joints.append(joint)
    ed.notes.append(
        f"the source had no {regolith_link!r} link: added a point mass on a fixed joint "
        f"{joint.name!r}, {a2:g} m from the drum axis"
    )
    return joint


def set_com_offset(
    ed: Editor,
    drum: str,
    reg_joint: yourdfpy.Joint | None,
    regolith_link: str,
    line: ArmLine,
    a2: float,
) -> None:
    """Put the drum link's and the regolith link's centres of mass a2 from the drum axis."""
    lk = ed.link(drum)
    if lk.inertial is not None:
        T = _origin(lk.inertial.origin)
        T[:3, 3] = _cleaned(float(T[:3, 3] @ line.u2) * line.u2 + a2 * line.d2)
        lk.inertial.origin = T
    if reg_joint is None:
        return
    if reg_joint.parent != drum:
        raise UrdfError(
            f"the {regolith_link!r} link hangs from {reg_joint.parent!r}, not from the "
            f"drum link {drum!r}; com_offset can only move a regolith link fixed "
            "directly to the drum",
            ed.path,
        )
    Tj = _origin(reg_joint.origin)
    reg = ed.link(regolith_link)
    cur = (
        Tj[:3, 3]
        + Tj[:3, :3] @ _origin(None if reg.inertial is None else reg.inertial.origin)[:3, 3]
    )
    target = float(cur @ line.u2) * line.u2 + a2 * line.d2
    Tj[:3, 3] = _cleaned(Tj[:3, 3] + (target - cur))
    reg_joint.origin = Tj
