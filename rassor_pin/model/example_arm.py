"""A manipulator of example-robot-data with a payload link fixed at its flange, for the general
route.

:func:`arm_with_payload` reads one of example-robot-data's URDFs (found through the installed
distribution's file list, :func:`rassor_pin.model.loading.example_robot_urdf`) and writes a
temporary copy that the general route loads:

* every ``continuous`` joint becomes ``revolute`` with limits ±π (Pinocchio gives a
  continuous joint nq = 2, nv = 1, which the base-parameter code refuses; the effort and
  velocity limits are kept, or :data:`DEFAULT_EFFORT`, :data:`DEFAULT_VELOCITY` if absent);
* ``<transmission>`` elements are removed (their ``<joint>`` children are not joints);
* joints without ``<dynamics>`` get ``damping``/``friction`` of ``friction`` (a pair; the
  shipped UR5 has zeros), so that the friction columns are exercised;
* a link ``payload`` with ``mass`` [kg], its centre of mass ``com`` [m] in the flange frame and
  a solid-sphere inertia of radius ``radius`` is fixed to the flange link.

The original file is only read.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from ..exceptions import UrdfError
from .loading import example_robot_urdf

__all__ = ["ARMS", "arm_with_payload"]

ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
}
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
    """Write the arm with its payload link (module doc); returns the new URDF's path.

    Raises:
        UrdfError: an unknown arm name.
    """
    if name not in ARMS:
        raise UrdfError(f"unknown arm {name!r}; choose one of {sorted(ARMS)}")
    rel, flange = ARMS[name]
    src = example_robot_urdf(rel)
    root = ET.parse(src).getroot()
    for tr in list(root.iter("transmission")):
        root.remove(tr)
    for joint in root.iter("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            lim = joint.find("limit")
            if lim is None:
                lim = ET.SubElement(joint, "limit")
            lim.set("lower", "-3.14159265359")
            lim.set("upper", "3.14159265359")
            lim.set("effort", lim.get("effort", str(DEFAULT_EFFORT)))
            lim.set("velocity", lim.get("velocity", str(DEFAULT_VELOCITY)))
        if joint.get("type") in ("revolute", "prismatic"):
            dyn = joint.find("dynamics")
            if dyn is None:
                dyn = ET.SubElement(joint, "dynamics")
            if float(dyn.get("damping", "0")) == 0 and float(dyn.get("friction", "0")) == 0:
                dyn.set("damping", str(friction[0]))
                dyn.set("friction", str(friction[1]))
    inertia = 0.4 * mass * radius**2
    link = ET.SubElement(root, "link", name="payload")
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=" ".join(str(float(c)) for c in com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=str(float(mass)))
    ET.SubElement(inertial, "inertia", ixx=str(inertia), iyy=str(inertia), izz=str(inertia),
                  ixy="0", ixz="0", iyz="0")  # fmt: skip
    joint = ET.SubElement(root, "joint", name="payload_joint", type="fixed")
    ET.SubElement(joint, "parent", link=flange)
    ET.SubElement(joint, "child", link="payload")
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    folder = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="rassor_arm_"))
    path = folder / f"{name}_payload.urdf"
    ET.ElementTree(root).write(path, encoding="unicode")
    return path
