"""A manipulator of example-robot-data with a payload link fixed at its flange.

:func:`arm_with_payload` writes a copy of one of example-robot-data's URDFs with every
``continuous`` joint made ``revolute`` within ±π (effort and velocity limits kept, or
:data:`DEFAULT_EFFORT`, :data:`DEFAULT_VELOCITY`), no ``<transmission>``, ``damping`` and
``friction`` of ``friction`` on the joints that have neither (so that the friction columns are
exercised), and a link ``payload`` (``mass`` [kg], centre of mass ``com`` [m] in the flange
frame, a solid sphere's inertia of ``radius`` [m]) fixed to the flange link.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from ..exceptions import UrdfError
from .files import example_robot_urdf

ARMS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0")}
"""Name → (example-robot-data path, flange link)."""
DEFAULT_EFFORT = 100.0
"""Effort limit given to a converted joint without one [N·m]."""
DEFAULT_VELOCITY = 2.0
"""Velocity limit given to a converted joint without one [rad/s]."""


def arm_with_payload(
    name: str = "ur5",
    mass: float = 2.0,
    com: Sequence[float] = (0.0, 0.0, 0.05),
    radius: float = 0.05,
    friction: tuple[float, float] = (0.5, 0.3),
    out_dir: str | Path | None = None,
) -> Path:
    """Write the arm with its payload link (module doc) into ``out_dir`` (default: a new
    temporary folder); returns the new URDF's path. UrdfError for an unknown arm name."""
    if name not in ARMS:
        raise UrdfError(f"unknown arm {name!r}; choose one of {sorted(ARMS)}")
    rel, flange = ARMS[name]
    root = ET.parse(example_robot_urdf(rel)).getroot()
    for tr in list(root.iter("transmission")):
        root.remove(tr)
    for joint in root.iter("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            lim = joint.find("limit")
            lim = ET.SubElement(joint, "limit") if lim is None else lim
            lim.attrib.update(lower="-3.14159265359", upper="3.14159265359")
            lim.set("effort", lim.get("effort", str(DEFAULT_EFFORT)))
            lim.set("velocity", lim.get("velocity", str(DEFAULT_VELOCITY)))
        if joint.get("type") in ("revolute", "prismatic"):
            dyn = joint.find("dynamics")
            dyn = ET.SubElement(joint, "dynamics") if dyn is None else dyn
            if float(dyn.get("damping", "0")) == 0 and float(dyn.get("friction", "0")) == 0:
                dyn.attrib.update(damping=str(friction[0]), friction=str(friction[1]))
    inertial = ET.SubElement(ET.SubElement(root, "link", name="payload"), "inertial")
    ET.SubElement(inertial, "origin", xyz=" ".join(str(float(c)) for c in com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=str(float(mass)))
    i = str(0.4 * mass * radius**2)
    ET.SubElement(inertial, "inertia", ixx=i, iyy=i, izz=i, ixy="0", ixz="0", iyz="0")
    joint = ET.SubElement(root, "joint", name="payload_joint", type="fixed")
    ET.SubElement(joint, "parent", link=flange)
    ET.SubElement(joint, "child", link="payload")
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    folder = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="rassor_arm_"))
    path = folder / f"{name}_payload.urdf"
    ET.ElementTree(root).write(path, encoding="unicode")
    return path
