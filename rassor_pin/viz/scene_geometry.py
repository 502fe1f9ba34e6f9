"""What a meshcat scene needs to know about a robot's shape, for any URDF.

* :func:`scene_visuals` — the URDF's visual geometry, or, without one (loaded without
  geometry, or meshes not found), a stick model: a sphere at every joint and a rod to each
  child joint (or to the body's centre of mass at a leaf);
* :func:`scene_layout` — where to look and how big things are (:class:`SceneLayout`);
* :func:`body_com`, :func:`payload_point` — where a payload's markers go;
* :func:`torus` — the ring that marks a true mass.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..model.robot import PayloadLink, RobotModel

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)  # meshcat 0.3.2 imports zmq.eventloop
    import meshcat.geometry as mg

__all__ = ["SceneLayout", "body_com", "frame_of", "payload_point", "planar_axis", "scene_layout",
           "scene_visuals", "torus", "with_geometry"]  # fmt: skip

STICK_RGBA = ((0.95, 0.45, 0.1, 1.0), (0.15, 0.35, 0.85, 1.0), (0.2, 0.65, 0.3, 1.0),
              (0.6, 0.3, 0.7, 1.0), (0.85, 0.7, 0.1, 1.0), (0.4, 0.4, 0.4, 1.0))  # fmt: skip
"""Colours of the stick model's bodies, by joint (cycled)."""
STICK_RADIUS_FRACTION = 0.025
"""Radius of the stick model's rods, as a fraction of the robot's reach."""
MARKER_CLEARANCE_FRACTION = 0.04
"""Gap between a planar robot's geometry and the markers beside it, fraction of the reach."""
AXIS_TOL = 1e-6
"""|sin| between joint axes below which a robot counts as planar."""


def frame_of(
    robot: RobotModel, visuals: pin.GeometryModel | None = None, q: np.ndarray | None = None
) -> tuple[pin.Data, pin.GeometryData | None]:
    """Kinematics (and visual placements) of the robot at coordinates q (default q = 0)."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, robot.config(robot.neutral() if q is None else q))
    if visuals is None:
        return data, None
    gdata = pin.GeometryData(visuals)
    pin.updateGeometryPlacements(model, data, visuals, gdata)
    return data, gdata


def _frame_along(v: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is along v (the axis of coal's cylinders and of the torus)."""
    z = v / np.linalg.norm(v)
    x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _com_local(inertia: pin.Inertia) -> np.ndarray:
    return np.array(inertia.lever, dtype=float) if inertia.mass > 0 else np.zeros(3)


def scene_visuals(robot: RobotModel) -> tuple[pin.GeometryModel, bool]:
    """The robot's visual geometry (its URDF's, reloaded if the robot was loaded without),
    or a stick model (module doc); and whether it is the stick model."""
    visual = with_geometry(robot).visual_model
    if visual is not None and len(visual.geometryObjects) > 0:
        return visual, False
    import coal

    model = robot.model
    data, _ = frame_of(robot)
    root = np.array(data.oMi[1].translation)
    pts = [data.oMi[j].act(_com_local(model.inertias[j])) for j in range(1, model.njoints)]
    pts += [data.oMi[j].translation for j in range(1, model.njoints)]
    r = STICK_RADIUS_FRACTION * max([float(np.linalg.norm(p - root)) for p in pts] + [0.1])
    gm = pin.GeometryModel()
    for j in range(1, model.njoints):
        rgba, name = np.array(STICK_RGBA[(j - 1) % len(STICK_RGBA)]), model.names[j]
        objects = [pin.GeometryObject(f"{name}_joint", j, pin.SE3.Identity(), coal.Sphere(1.6 * r))]
        children = [c for c in range(j + 1, model.njoints) if model.parents[c] == j]
        ends = [np.array(model.jointPlacements[c].translation) for c in children]
        for k, end in enumerate(ends or [_com_local(model.inertias[j])]):
            if np.linalg.norm(end) >= 1e-6:
                M = pin.SE3(_frame_along(end), 0.5 * end)
                cyl = coal.Cylinder(r, float(np.linalg.norm(end)))
                objects.append(pin.GeometryObject(f"{name}_rod{k}", j, M, cyl))
        for go in objects:
            go.meshColor = rgba
            gm.addGeometryObject(go)
    return gm, True


def planar_axis(robot: RobotModel) -> np.ndarray | None:
    """The common axis (world frame, unit) of a robot whose revolute joints all turn about
    parallel axes and whose prismatic joints all slide across them, at q = 0; else ``None``."""
    model = robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, robot.config(robot.neutral()))
    axis, slides = None, []
    for j in robot.joints:
        col = np.array(pin.getJointJacobian(model, data, j.index, pin.ReferenceFrame.WORLD))
        col = col[:, j.idx_v]
        if j.type == "prismatic":
            slides.append(col[:3] / max(np.linalg.norm(col[:3]), 1e-300))
            continue
        u = col[3:] / max(np.linalg.norm(col[3:]), 1e-300)
        if axis is None:
            axis = u
        elif np.linalg.norm(np.cross(axis, u)) > AXIS_TOL:
            return None
    if axis is None or any(abs(float(s @ axis)) > AXIS_TOL for s in slides):
        return None
    return axis


@dataclass(frozen=True)
class SceneLayout:
    """Sizes and directions of a scene (world frame, at q = 0).

    Attributes:
        centre: Where the camera looks: the middle of the root joints' origins [m].
        reach: The largest distance of the moving geometry from it [m].
        axis: The common joint axis of a planar robot (unit), else ``None``.
        side: Unit vector from the plane of motion towards the camera (planar robots, the
            markers' side), else the camera's direction.
        side_offset: How far beside the plane of motion the markers sit [m] (0 if not planar).
        marker_radius: Radius of a mass sphere at its reference mass [m].
    """

    centre: np.ndarray
    reach: float
    axis: np.ndarray | None
    side: np.ndarray
    side_offset: float
    marker_radius: float

    @property
    def view_direction(self) -> np.ndarray:
        """From the centre towards the camera (unit): a planar robot from the markers' side,
        a little from the front and above; another robot from ``side``."""
        if self.axis is None:
            return self.side
        up = np.array([0.0, 0.0, 1.0])
        d = self.side + 0.35 * np.cross(up, self.side) + 0.30 * up
        return d / np.linalg.norm(d)


def _corners(go: pin.GeometryObject) -> np.ndarray:
    """Corners of a geometry object's local bounding box, (8, 3) [m] (its origin if unknown)."""
    try:
        go.geometry.computeLocalAABB()
        box = go.geometry.aabb_local
        lo, hi = (np.array(v, dtype=float) * np.asarray(go.meshScale) for v in (box.min_, box.max_))
    except Exception:
        return np.zeros((1, 3))
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return np.zeros((1, 3))
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def scene_layout(robot: RobotModel, visuals: pin.GeometryModel) -> SceneLayout:
    """The layout of a robot's scene (:class:`SceneLayout`). A planar robot's camera side is
    where the root body's geometry lies beside the rest of the moving geometry (so that the
    outer links do not hide it), else the world's −y side."""
    model = robot.model
    data, gdata = frame_of(robot, visuals)
    moving = [np.array(data.oMi[j].translation) for j in range(1, model.njoints)]
    fixed: list[np.ndarray] = []
    root: list[np.ndarray] = []
    for i, go in enumerate(visuals.geometryObjects):
        M = gdata.oMg[i]  # type: ignore[union-attr]
        (moving if go.parentJoint > 0 else fixed).extend(
            _corners(go) @ np.array(M.rotation).T + M.translation
        )
        if go.parentJoint == 1:
            root.append(np.array(M.translation))
    pts, mov = np.array(moving + fixed), np.array(moving)
    roots = [j for j in range(1, model.njoints) if model.parents[j] == 0]
    centre = np.mean([np.array(data.oMi[j].translation) for j in roots], axis=0)
    reach = max(float(np.linalg.norm(mov - centre, axis=1).max()), 0.05)
    marker, offset, axis = 0.08 * reach, 0.0, planar_axis(robot)
    if axis is None:
        side = np.array([1.0, -1.2, 0.7]) / np.linalg.norm([1.0, -1.2, 0.7])
    else:
        side = axis if axis[1] <= 0 else -axis
        lean = float((np.mean(root, axis=0) - mov.mean(axis=0)) @ axis) if root else 0.0
        if abs(lean) >= 1e-3 * float(np.ptp(mov @ axis) + 1e-9):
            side = axis if lean > 0 else -axis
        offset = float(np.max((pts - centre) @ side)) + MARKER_CLEARANCE_FRACTION * reach + marker
    return SceneLayout(centre, reach, axis, side, offset, marker)


def body_com(robot: RobotModel, payload: PayloadLink, mass: float) -> np.ndarray:
    """The centre of mass [m], in its joint frame, of the body that carries ``payload`` with
    that payload at ``mass`` kg (the rest of the body as in the URDF)."""
    body = np.array(robot.model.inertias[payload.body].toDynamicParameters(), dtype=float)
    body = body - payload.body_parameters(payload.mass) + payload.body_parameters(max(mass, 0.0))
    return body[1:4] / body[0] if body[0] > 0 else np.zeros(3)


def payload_point(payload: PayloadLink) -> np.ndarray:
    """The payload link's own centre of mass in its body's joint frame [m] (its frame's
    origin when massless)."""
    m = float(payload.nominal[0])
    local = payload.nominal[1:4] / m if m > 0 else np.zeros(3)
    return np.array(payload.placement.act(local), dtype=float)


def torus(radius: float, tube: float, normal: np.ndarray, n: int = 48, m: int = 8) -> Any:
    """A torus mesh of major radius ``radius`` and tube radius ``tube`` [m] about ``normal``."""
    U, V = np.meshgrid(np.linspace(0, 2 * math.pi, n, endpoint=False),
                       np.linspace(0, 2 * math.pi, m, endpoint=False), indexing="ij")  # fmt: skip
    rad = radius + tube * np.cos(V)
    local = np.stack([rad * np.cos(U), rad * np.sin(U), tube * np.sin(V)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a, b = i * m + j, ((i + 1) % n) * m + j
    c, d = ((i + 1) % n) * m + (j + 1) % m, i * m + (j + 1) % m
    faces = np.concatenate([np.stack(f, -1).reshape(-1, 3) for f in ((a, b, c), (a, c, d))])
    return mg.TriangularMeshGeometry(local @ _frame_along(np.asarray(normal, dtype=float)).T, faces)


def with_geometry(robot: RobotModel) -> RobotModel:
    """The robot itself if it has visual geometry (or was loaded with geometry and found
    none), else reloaded from its URDF with it (payload masses, gravity, q offset and payload
    links kept)."""
    if robot.visual_model is not None or any(n.startswith("geometry skipped") for n in robot.notes):
        return robot
    from ..model.loading import load_model

    kwargs: dict[str, Any] = {
        "q_offset": tuple(float(v) for v in robot.q_offset),
        "payload_links": robot.payload_links,
        "with_geometry": True,
    }
    if robot.urdf_path is None:
        kwargs["urdf_string"] = robot.urdf_text
    reloaded = load_model(robot.urdf_path, robot.gravity, **kwargs)
    if reloaded.visual_model is None:
        return robot
    masses = robot.payload_masses()
    if any(abs(m - reloaded.payload_masses()[k]) > 1e-12 for k, m in masses.items()):
        reloaded = reloaded.with_payload_masses(masses)
    return reloaded
