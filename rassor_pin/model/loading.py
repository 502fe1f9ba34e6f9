"""Loading any fixed-base URDF into Pinocchio, checked against the file (:mod:`.validation`).

Payload links, when not named: the fixed links called ``regolith`` or ``payload``, or whose name
ends in ``_regolith`` or ``_payload`` (the shipped robots' convention).
"""

from __future__ import annotations

import contextlib
import functools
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
from .gravity import (
    EARTH_GRAVITY,
    LUNAR_GRAVITY,
    MARS_GRAVITY,
    MAX_GRAVITY,
    MIN_GRAVITY,
    check_gravity,
)
from .robot import JointInfo, RobotModel, payload_links_from
from .validation import (
    FileJoint,
    axis_notes,
    check_model_matches_file,
    check_xml_structure,
    fix_joints,
    ignored_elements,
    parse_xml,
    parser_hint,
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

_PAYLOAD_NAME = re.compile(r"^(regolith|payload)$|_(regolith|payload)$")
SINGULAR_M_RTOL = 1e-14
"""λ_min(M) / max diag(M) at or below this is a singular mass matrix: a chain that moves no
mass (rounding in the CRBA leaves ~1e-16 relative; a real arm's ratio is above 1e-6)."""


def load_model(
    urdf: str | Path | None = None,
    gravity: float = LUNAR_GRAVITY,
    *,
    payload_links: Sequence[str] | None = None,
    q_offset: Sequence[float] | None = None,
    urdf_string: str | None = None,
    with_geometry: bool = True,
    package_dirs: Sequence[str | Path] = (),
    fixed_joints: Sequence[str] = (),
) -> RobotModel:
    """Load and check a fixed-base URDF.

    Args:
        urdf: URDF file, or a shipped URDF's bare name; the shipped ``rassor.urdf`` (the
            paper's arm) if ``None`` and no ``urdf_string`` (URDF XML text instead of a file).
        gravity: Magnitude g of gravity along the world's −z [m/s²] (default lunar, 1.65).
        payload_links: Fixed links whose mass changes or is estimated (default: the module doc).
        q_offset: q = q_urdf + q_offset per joint [rad or m] (default zeros).
        with_geometry: Also load visual and collision geometry (for meshcat), ``package://``
            and relative meshes found in ``package_dirs`` (and :func:`package_dirs_for`'s).
        fixed_joints: Joints held fixed at q = 0 (a gripper's fingers, a ``mimic`` joint).

    Raises:
        UrdfParseError: missing, unreadable or malformed file.
        JointStructureError: a floating, planar or ``mimic`` joint, or no actuated joint.
        MissingInertiaError: a moving link without ``<inertial>``, or a massless chain.
        UrdfMismatchError: a number Pinocchio read otherwise than the file says.
        NonPhysicalParameterError: bad gravity, an implausible or non-physical number.
        UrdfError: an unknown payload link, or one that is not a fixed link.
    """
    check_gravity(gravity)
    path = None if urdf_string is not None else resolve_urdf(urdf)
    hint = "give the path of a .urdf file (or omit it for the shipped model)"
    text = str(urdf_string) if path is None else read_urdf_file(path, hint)
    root = parse_xml(text, path)
    notes = fix_joints(root, fixed_joints, path)
    file_joints, inertials = check_xml_structure(root, path)
    notes += axis_notes(file_joints)
    clean = strip_ignored(root)
    model, said, exc = _capture_stderr(lambda: pin.buildModelFromXML(clean))
    if exc is not None or model is None:
        raise UrdfParseError(
            f"Pinocchio could not build a model from it: {exc}{parser_hint(said)}; write every "
            'number plainly (no spaces inside the quotes, no XML entities, e.g. effort="80")',
            path,
        ) from exc
    check_model_matches_file(model, file_joints, inertials, path, said)
    model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity)]), np.zeros(3))
    joints = _joints(model, file_joints)
    _check_mass_matrix(model, joints, path)
    visual, collision = (
        _load_geometry(model, clean, path, package_dirs, notes) if with_geometry else (None, None)
    )
    links = default_payload_links(root) if payload_links is None else tuple(payload_links)
    return RobotModel(
        model=model,
        visual_model=visual,
        collision_model=collision,
        urdf_path=path,
        urdf_text=text,
        gravity=float(gravity),
        q_offset=np.zeros(model.nv) if q_offset is None else _offset(q_offset, model.nv),
        joints=joints,
        payloads=payload_links_from(model, links, path),
        ignored=ignored_elements(root),
        notes=tuple(notes),
        fixed_joints=tuple(fixed_joints),
    )


def default_payload_links(root: ET.Element) -> tuple[str, ...]:
    """The fixed links named as payloads (see the module doc), in file order."""
    fixed = {c.get("link") for c in root.findall("joint[@type='fixed']/child")}
    names = (link.get("name", "") for link in root.findall("link"))
    return tuple(n for n in names if n in fixed and _PAYLOAD_NAME.search(n))


def _offset(q_offset: Sequence[float], n: int) -> np.ndarray:
    off = np.asarray(q_offset, dtype=float).reshape(-1)
    if off.size != n or not np.all(np.isfinite(off)):
        msg = f"q_offset must be {n} finite numbers (one per joint), got {list(q_offset)!r}"
        raise NonPhysicalParameterError(msg, "q_offset", q_offset)
    return off


def _joints(model: pin.Model, file: dict[str, FileJoint]) -> tuple[JointInfo, ...]:
    """The actuated joints in Pinocchio's order, typed from the file."""
    out = []
    for jid in range(1, model.njoints):
        name, jm = str(model.names[jid]), model.joints[jid]
        fj = file[name]
        out.append(JointInfo(name, fj.type, jid, int(jm.idx_q), int(jm.idx_v), fj.child))
    return tuple(out)


def _check_mass_matrix(model: pin.Model, joints: tuple[JointInfo, ...], path: Path | None) -> None:
    """M(q) positive definite at the neutral configuration (a chain that moves no mass has a
    singular M and no dynamics to identify)."""
    M = pin.crba(model, model.createData(), pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    d = np.diag(M)
    bad = [j for j in joints if not d[j.idx_v] > 0]
    if bad or np.linalg.eigvalsh(M)[0] <= SINGULAR_M_RTOL * max(d.max(), 1e-300):
        bad = bad or list(joints)
        msg = (
            f"joints {[j.name for j in bad]} move no mass or inertia (the mass matrix M(q) is "
            f"singular); give the moving links their <inertial> ({[j.child_link for j in bad]})"
        )
        raise MissingInertiaError(msg, path, bad[0].child_link)


def _capture_stderr(build: Callable[[], Any]) -> tuple[Any, str, Exception | None]:
    """(result or ``None``, what was printed, exception or ``None``) of ``build`` run with the
    process's stderr (file descriptor 2, where urdfdom complains) captured."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable stderr: run as it is
        saved = -1
    result, error = None, None
    with tempfile.TemporaryFile() as tmp:
        if saved >= 0:
            os.dup2(tmp.fileno(), 2)
        try:
            result = build()
        except Exception as exc:  # pinocchio raises bare RuntimeError/ValueError
            error = exc
        finally:
            if saved >= 0:
                os.dup2(saved, 2)
                os.close(saved)
        tmp.seek(0)
        said = tmp.read().decode("utf-8", "replace")
    return result, said, error


def package_dirs_for(path: Path | None, extra: Sequence[str | Path] = ()) -> list[str]:
    """Folders searched for ``package://`` and relative meshes: ``extra``, ``ROS_PACKAGE_PATH``,
    ``AMENT_PREFIX_PATH``'s ``share`` folders, the URDF's folder and two parents (a package
    root), example-robot-data's."""
    env = os.environ.get
    dirs = [str(d) for d in extra]
    dirs += [d for d in env("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    dirs += [str(Path(d) / "share") for d in env("AMENT_PREFIX_PATH", "").split(os.pathsep) if d]
    if path is not None:
        dirs += [str(p) for p in list(path.parents)[:3]]
    with contextlib.suppress(UrdfParseError):
        dirs.append(str(example_robot_data_dir()))
    return dirs


def _load_geometry(
    model: pin.Model, text: str, path: Path | None, extra: Sequence[str | Path], notes: list[str]
) -> tuple[Any, Any]:
    """Visual and collision geometry, or ``(None, None)`` with a note when a mesh cannot be
    found (the dynamics do not need it)."""
    dirs = package_dirs_for(path, extra)
    out = []
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        build = functools.partial(pin.buildGeomFromUrdfString, model, text, kind, None, dirs)
        geom, _, exc = _capture_stderr(build)
        if exc is not None or geom is None:
            first = str(exc).splitlines()[0][:200] if exc is not None else "no geometry"
            notes.append(
                f"geometry skipped: {first} (give the meshes' folder with package_dirs=... or "
                "ROS_PACKAGE_PATH; the dynamics do not need them)"
            )
            return None, None
        out.append(geom)
    return out[0], out[1]
