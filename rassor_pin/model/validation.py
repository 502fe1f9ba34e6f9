"""Checks of a URDF's XML before Pinocchio reads it: well-formedness, joints, masses, inertials.

These checks run on the XML, where the link and joint names are still known, so that their
messages can name the element to fix. The geometric checks of the paper's structure (axes,
gravity plane, centres of mass on the arm's line) run on the Pinocchio model in
:mod:`rassor_pin.model.loading`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from ..exceptions import (
    JointStructureError,
    MissingInertiaError,
    NonPhysicalParameterError,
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
    return any(link.get("name") == name for link in root.iter("link"))


def check_xml_structure(root: ET.Element, path: Path | None) -> None:
    """Joint types, link masses and the moving links' inertials, checked on the XML."""
    moving = _moving_joints(root, path)
    _check_link_masses(root, path)
    _check_moving_inertials(root, moving, path)


def _moving_joints(root: ET.Element, path: Path | None) -> list[ET.Element]:
    """The two revolute joints; refuses continuous, prismatic and any other count."""
    moving = []
    for joint in root.iter("joint"):
        jtype = joint.get("type", "")
        name = joint.get("name", "?")
        if jtype == "fixed":
            continue
        if jtype == "continuous":
            raise JointStructureError(
                f"joint {name!r} is `continuous` (Pinocchio gives it nq = 2, cos and sin); "
                'make it type="revolute" with a <limit lower=... upper=... effort=... '
                "velocity=...>",
                path,
                (name,),
            )
        if jtype != "revolute":
            raise JointStructureError(
                f"joint {name!r} is {jtype!r}; the paper's model has exactly two revolute "
                "joints (arm, drum): make the others fixed",
                path,
                (name,),
            )
        moving.append(joint)
    names = tuple(j.get("name", "?") for j in moving)
    if len(moving) != 2:
        raise JointStructureError(
            f"found {len(moving)} actuated revolute joints {list(names)}; the paper's model "
            "needs exactly two in one chain (arm joint, then drum joint): make the others fixed",
            path,
            names,
        )
    return moving


def _check_link_masses(root: ET.Element, path: Path | None) -> None:
    """Every ``<mass value>`` a finite number >= 0."""
    for link in root.iter("link"):
        mass_el = link.find("inertial/mass")
        if mass_el is None:
            continue
        raw = mass_el.get("value", "")
        try:
            mass = float(raw)
        except ValueError:
            raise NonPhysicalParameterError(
                f"{path or '<string>'}: link {link.get('name')!r}: <mass value={raw!r}> is not a "
                "number",
                f"{link.get('name')}.mass",
                raw,
            ) from None
        if not math.isfinite(mass) or mass < 0:
            raise NonPhysicalParameterError(
                f"{path or '<string>'}: link {link.get('name')!r}: mass {mass} kg must be >= 0 "
                "(and finite); fix its <mass value=...>",
                f"{link.get('name')}.mass",
                mass,
            )


def _check_moving_inertials(root: ET.Element, moving: list[ET.Element], path: Path | None) -> None:
    """The child link of each moving joint has an ``<inertial>``."""
    inertial_links = {
        link.get("name") for link in root.iter("link") if link.find("inertial") is not None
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
