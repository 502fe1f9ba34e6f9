"""Loading any fixed-base URDF into Pinocchio, checked against the file.

:func:`load_model` reads the file, checks it on the XML (joint types, every number finite,
plausible and physical, the moving links' inertials), builds Pinocchio's model, compares every
number the model uses with the file's (Pinocchio's parser silently drops what it cannot read),
loads the geometry, and names the payload links. ``<transmission>``, ``<gazebo>`` and
``<ros2_control>`` blocks carry no dynamics and are ignored (listed in ``robot.ignored``);
``mimic`` joints are refused.

Payload links, when not named: the fixed links called ``regolith`` or ``payload``, or whose
name ends in ``_regolith`` or ``_payload`` (the shipped robots' convention).
"""

from __future__ import annotations

import math
import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import MissingInertiaError, NonPhysicalParameterError, UrdfParseError
from .files import example_robot_data_dir, read_urdf_file, resolve_urdf
from .robot import JointInfo, RobotModel, payload_links_from
from .validation import (
    check_model_matches_file,
    check_xml_structure,
    ignored_elements,
    parse_xml,
    strip_ignored,
)

__all__ = [
    "EARTH_GRAVITY",
    "LUNAR_GRAVITY",
    "MARS_GRAVITY",
    "MAX_GRAVITY",
    "MIN_GRAVITY",
    "check_gravity",
    "default_payload_links",
    "load_model",
]

LUNAR_GRAVITY = 1.65
"""Magnitude of lunar surface gravity used in the paper's Table 1 [m/s²]."""
MARS_GRAVITY = 3.721
"""Magnitude of Martian surface gravity [m/s²]."""
EARTH_GRAVITY = 9.80665
"""Standard gravity [m/s²]."""
MIN_GRAVITY = 1e-6
"""Smallest accepted gravity magnitude [m/s²] (the asteroid Bennu has about 6e-5)."""
MAX_GRAVITY = 100.0
"""Largest accepted gravity magnitude [m/s²] (Jupiter's cloud tops have 24.8)."""

_PAYLOAD_NAME = re.compile(r"^(regolith|payload)$|_(regolith|payload)$")


def load_model(
    urdf: str | Path | None = None,
    gravity: float = LUNAR_GRAVITY,
    *,
    payload_links: Sequence[str] | None = None,
    q_offset: Sequence[float] | None = None,
    urdf_string: str | None = None,
    with_geometry: bool = True,
    package_dirs: Sequence[str | Path] = (),
) -> RobotModel:
    """Load and check a fixed-base URDF.

    Args:
        urdf: URDF file, or a shipped URDF's bare name; the shipped ``rassor.urdf`` (the
            paper's arm) if ``None`` and no ``urdf_string``.
        gravity: Magnitude g of gravity along the world's −z [m/s²] (default lunar, 1.65).
        payload_links: Fixed links whose mass changes or is estimated (default:
            :func:`default_payload_links`).
        q_offset: q = q_urdf + q_offset per joint [rad or m] (default zeros).
        urdf_string: URDF XML text instead of a file.
        with_geometry: Also load visual and collision geometry (for meshcat).
        package_dirs: Folders in which ``package://`` mesh paths are resolved (besides
            ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH``, the file's folder and
            example-robot-data's).

    Raises:
        UrdfParseError: missing, unreadable or malformed file.
        JointStructureError: a floating, planar or ``mimic`` joint, or no actuated joint.
        MissingInertiaError: a moving link without ``<inertial>``, or a massless chain.
        UrdfMismatchError: a number Pinocchio read otherwise than the file says.
        NonPhysicalParameterError: bad gravity, an implausible or non-physical number.
        UrdfError: an unknown payload link, or one that is not a fixed link.
    """
    check_gravity(gravity)
    path, text = _read_source(urdf, urdf_string)
    root = parse_xml(text, path)
    check_xml_structure(root, path)
    clean = strip_ignored(root)
    model, said = _build_model(clean, path)
    check_model_matches_file(model, root, path, said)
    model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity)]), np.zeros(3))
    joints = _joints(model, root)
    _check_mass_matrix(model, joints, path)
    notes: list[str] = []
    visual, collision = (
        _load_geometry(model, clean, path, package_dirs, notes) if with_geometry else (None, None)
    )
    links = default_payload_links(root) if payload_links is None else tuple(payload_links)
    offset = np.zeros(model.nv) if q_offset is None else _offset(q_offset, model.nv)
    return RobotModel(
        model=model,
        visual_model=visual,
        collision_model=collision,
        urdf_path=path,
        urdf_text=text,
        gravity=float(gravity),
        q_offset=offset,
        joints=joints,
        payloads=payload_links_from(model, links, path),
        ignored=ignored_elements(root),
        notes=tuple(notes),
    )


def default_payload_links(root: ET.Element) -> tuple[str, ...]:
    """The fixed links named as payloads (see the module doc), in file order."""
    fixed_children = {
        (j.find("child").get("link", "") if j.find("child") is not None else "")  # type: ignore[union-attr]
        for j in root.findall("joint")
        if j.get("type") == "fixed"
    }
    return tuple(
        name
        for link in root.findall("link")
        if (name := link.get("name", "")) in fixed_children and _PAYLOAD_NAME.search(name)
    )


def check_gravity(gravity: float) -> None:
    """A finite g within [MIN_GRAVITY, MAX_GRAVITY] [m/s²].

    Raises:
        NonPhysicalParameterError: otherwise, with the plausible range.
    """
    if (
        isinstance(gravity, bool)
        or not isinstance(gravity, int | float | np.floating)
        or not math.isfinite(gravity)
        or gravity <= 0
    ):
        raise NonPhysicalParameterError(
            f"gravity = {_plain(gravity)} m/s² must be a positive number (lunar 1.65, Mars "
            "3.721, Earth 9.81)",
            "gravity",
            gravity,
        )
    if not MIN_GRAVITY <= gravity <= MAX_GRAVITY:
        raise NonPhysicalParameterError(
            f"gravity = {gravity:g} m/s² is outside the plausible range [{MIN_GRAVITY:g}, "
            f"{MAX_GRAVITY:g}] m/s² (lunar 1.65, Mars 3.721, Earth 9.81); give the magnitude "
            "in m/s²",
            "gravity",
            gravity,
        )


def _plain(x: object) -> str:
    """A number as plain text (no numpy repr)."""
    return repr(float(x)) if isinstance(x, int | float | np.floating) else repr(x)


def _offset(q_offset: Sequence[float], n: int) -> np.ndarray:
    off = np.asarray(q_offset, dtype=float).reshape(-1)
    if off.size != n or not np.all(np.isfinite(off)):
        raise NonPhysicalParameterError(
            f"q_offset must be {n} finite numbers (one per joint), got {list(q_offset)!r}",
            "q_offset",
            q_offset,
        )
    return off


def _read_source(urdf: str | Path | None, urdf_string: str | None) -> tuple[Path | None, str]:
    """The URDF's path (``None`` for text) and its XML text."""
    if urdf_string is not None:
        return None, urdf_string
    path = resolve_urdf(urdf)
    text = read_urdf_file(path, "give the path of a .urdf file (or omit it for the shipped model)")
    return path, text


def _joints(model: pin.Model, root: ET.Element) -> tuple[JointInfo, ...]:
    """The actuated joints in Pinocchio's order, typed from the file."""
    types = {j.get("name", ""): j.get("type", "") for j in root.findall("joint")}
    children = {
        j.get("name", ""): (c.get("link", "") if (c := j.find("child")) is not None else "")
        for j in root.findall("joint")
    }
    out = []
    for jid in range(1, model.njoints):
        name = str(model.names[jid])
        jm = model.joints[jid]
        out.append(
            JointInfo(name, types.get(name, "revolute"), jid, int(jm.idx_q), int(jm.idx_v),
                      children.get(name, name))  # fmt: skip
        )
    return tuple(out)


def _check_mass_matrix(model: pin.Model, joints: tuple[JointInfo, ...], path: Path | None) -> None:
    """M(q) positive definite at the neutral configuration (a chain that moves no mass has a
    singular M and no dynamics to identify)."""
    data = model.createData()
    M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    d = np.diag(M)
    bad = [j.name for j in joints if not d[j.idx_v] > 0]
    if bad or np.linalg.eigvalsh(M)[0] <= 1e-14 * max(float(d.max()), 1e-300):
        raise MissingInertiaError(
            f"joints {bad or list(j.name for j in joints)} move no mass or inertia (the mass "
            "matrix M(q) is singular); give the moving links their <inertial>",
            path,
            bad[0] if bad else joints[0].child_link,
        )


def _build_model(text: str, path: Path | None) -> tuple[pin.Model, str]:
    """Pinocchio's model of the URDF text, and what its parser (urdfdom) printed on stderr:
    it prints its complaints there and carries on, or fails with a generic message."""
    model, said, exc = _capture_stderr(lambda: pin.buildModelFromXML(text))
    if exc is not None or model is None:
        lines = [ln.strip() for ln in said.splitlines() if ln.strip() and " at line " not in ln]
        detail = f" (the parser said: {'; '.join(lines[:4])})" if lines else ""
        raise UrdfParseError(
            f"Pinocchio could not build a model from it: {exc}{detail}; write every number "
            'plainly (no spaces inside the quotes, no XML entities, e.g. effort="80")',
            path,
        ) from exc
    return model, said


def _capture_stderr(build: Callable[[], Any]) -> tuple[Any, str, Exception | None]:
    """Run ``build`` with the process's stderr (file descriptor 2) captured; returns its
    result (or ``None``), what was printed and the exception raised (or ``None``)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable stderr: run as it is
        saved = -1
    model = None
    error: Exception | None = None
    with tempfile.TemporaryFile() as tmp:
        if saved >= 0:
            os.dup2(tmp.fileno(), 2)
        try:
            model = build()
        except Exception as exc:  # pinocchio raises bare RuntimeError/ValueError
            error = exc
        finally:
            if saved >= 0:
                os.dup2(saved, 2)
                os.close(saved)
        tmp.seek(0)
        said = tmp.read().decode("utf-8", "replace")
    return model, said, error


def package_dirs_for(path: Path | None, extra: Sequence[str | Path] = ()) -> list[str]:
    """Folders searched for ``package://`` meshes: ``extra``, ``ROS_PACKAGE_PATH``, the
    ``share`` folders of ``AMENT_PREFIX_PATH``, the URDF's folder and its parents up to the
    package root, and example-robot-data's."""
    dirs = [str(d) for d in extra]
    dirs += [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    dirs += [
        str(Path(d) / "share") for d in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if d
    ]
    if path is not None:
        dirs += [str(p) for p in list(path.parents)[:3]]
    try:
        dirs.append(str(example_robot_data_dir()))
    except UrdfParseError:
        pass
    return dirs


def _load_geometry(
    model: pin.Model,
    text: str,
    path: Path | None,
    package_dirs: Sequence[str | Path],
    notes: list[str],
) -> tuple[pin.GeometryModel | None, pin.GeometryModel | None]:
    """Visual and collision geometry, or ``None`` with a note when a mesh cannot be found
    (the dynamics do not need it)."""
    dirs = package_dirs_for(path, package_dirs)
    out = []
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        geom, _, exc = _capture_stderr(
            lambda kind=kind: pin.buildGeomFromUrdfString(model, text, kind, None, dirs)
        )
        if exc is not None or geom is None:
            first = str(exc).splitlines()[0][:200] if exc is not None else "no geometry"
            notes.append(
                f"geometry skipped: {first} (give the meshes' folder with package_dirs=... or "
                "ROS_PACKAGE_PATH; the dynamics do not need them)"
            )
            return None, None
        out.append(geom)
    visual, collision = out
    return visual, collision
