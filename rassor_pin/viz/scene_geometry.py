"""What a meshcat scene needs to know about a robot's shape, for any URDF.

* :func:`scene_visuals` — the URDF's visual geometry, or, when the robot has none (loaded
  without geometry, or its meshes were not found), a stick model: a sphere at every joint and
  a rod to each child joint (or to the body's centre of mass at a leaf), so that something
  is always visible;
* :func:`scene_layout` — where to look and how big things are: the centre of the robot at
  q = 0, its reach, the common joint axis of a planar robot (markers then sit beside the
  plane of motion, on the camera's side, so that the geometry cannot hide them);
* :func:`body_com` — the centre of mass of a payload's body with the payload at a given mass;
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
    # meshcat 0.3.2 imports zmq.eventloop.ioloop, which pyzmq deprecates.
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat.geometry as mg

__all__ = [
    "SceneLayout",
    "body_com",
    "payload_point",
    "planar_axis",
    "scene_layout",
    "scene_visuals",
    "torus",
    "with_geometry",
]

STICK_RGBA = (
    (0.95, 0.45, 0.10, 1.0),
    (0.15, 0.35, 0.85, 1.0),
    (0.20, 0.65, 0.30, 1.0),
    (0.60, 0.30, 0.70, 1.0),
    (0.85, 0.70, 0.10, 1.0),
    (0.40, 0.40, 0.40, 1.0),
)
"""Colours of the stick model's bodies, by joint (cycled)."""
STICK_RADIUS_FRACTION = 0.025
"""Radius of the stick model's rods, as a fraction of the robot's reach."""
MARKER_CLEARANCE_FRACTION = 0.04
"""Gap between a planar robot's geometry and the markers beside it, fraction of the reach."""
AXIS_TOL = 1e-6
"""|sin| between joint axes below which a robot counts as planar."""


def _direction_frame(v: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is along v (the axis of coal's cylinders)."""
    z = v / np.linalg.norm(v)
    x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _com_local(inertia: pin.Inertia) -> np.ndarray:
    return np.array(inertia.lever, dtype=float) if inertia.mass > 0 else np.zeros(3)


def _stick_reach(robot: RobotModel) -> float:
    """The largest distance of a joint or centre of mass from the root at q = 0 [m]."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, robot.config(robot.neutral()))
    root = np.array(data.oMi[1].translation)
    pts = [
        np.array(data.oMi[j].act(_com_local(model.inertias[j]))) for j in range(1, model.njoints)
    ]
    pts += [np.array(data.oMi[j].translation) for j in range(1, model.njoints)]
    return max([float(np.linalg.norm(p - root)) for p in pts] + [0.1])


def scene_visuals(robot: RobotModel) -> tuple[pin.GeometryModel, bool]:
    """The robot's visual geometry (its URDF's, reloaded if the robot was loaded without),
    or a stick model when it has none (module doc); and whether it is the stick model."""
    visual = with_geometry(robot).visual_model
    if visual is not None and len(visual.geometryObjects) > 0:
        return visual, False
    import coal

    model = robot.model
    r = STICK_RADIUS_FRACTION * _stick_reach(robot)
    gm = pin.GeometryModel()
    for j in range(1, model.njoints):
        rgba = np.array(STICK_RGBA[(j - 1) % len(STICK_RGBA)])
        name = model.names[j]
        joint = pin.GeometryObject(f"{name}_joint", j, pin.SE3.Identity(), coal.Sphere(1.6 * r))
        joint.meshColor = rgba
        gm.addGeometryObject(joint)
        children = [c for c in range(j + 1, model.njoints) if model.parents[c] == j]
        ends = [np.array(model.jointPlacements[c].translation) for c in children]
        if not ends:
            ends = [_com_local(model.inertias[j])]
        for k, end in enumerate(ends):
            length = float(np.linalg.norm(end))
            if length < 1e-6:
                continue
            M = pin.SE3(_direction_frame(end), 0.5 * end)
            rod = pin.GeometryObject(f"{name}_rod{k}", j, M, coal.Cylinder(r, length))
            rod.meshColor = rgba
            gm.addGeometryObject(rod)
    return gm, True


def planar_axis(robot: RobotModel) -> np.ndarray | None:
    """The common axis (world frame, unit) of a robot whose revolute joints all turn about
    parallel axes and whose prismatic joints all slide across them, at q = 0; else ``None``."""
    model = robot.model
    data = model.createData()
    c = robot.config(robot.neutral())
    pin.computeJointJacobians(model, data, c)
    axis = None
    slides = []
    for j in robot.joints:
        J = np.array(pin.getJointJacobian(model, data, j.index, pin.ReferenceFrame.WORLD))
        col = J[:, j.idx_v]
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
        centre: The point the camera looks at: the middle of the root joints' origins (the
            joints on the fixed base) [m].
        reach: The largest distance of the moving links' geometry from it [m] (a sphere
            that holds an arm in every pose of its revolute root joint).
        axis: The common joint axis of a planar robot (unit), else ``None``.
        side: Unit vector from the plane of motion towards the camera (planar robots), else
            the camera's direction.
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
        """The default direction from the centre towards the camera (unit): a planar robot
        from the markers' side, a little from the front and above; another robot from
        ``side``."""
        if self.axis is None:
            return self.side
        up = np.array([0.0, 0.0, 1.0])
        d = self.side + 0.35 * np.cross(up, self.side) + 0.30 * up
        return d / np.linalg.norm(d)


def _geometry_points(
    robot: RobotModel, visuals: pin.GeometryModel
) -> tuple[np.ndarray, np.ndarray]:
    """Corners of every visual object's bounding box and every joint origin at q = 0 [m]:
    (all of them, those that move)."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, robot.config(robot.neutral()))
    gdata = pin.GeometryData(visuals)
    pin.updateGeometryPlacements(model, data, visuals, gdata)
    moving = [np.array(data.oMi[j].translation) for j in range(1, model.njoints)]
    fixed: list[np.ndarray] = []
    for i, go in enumerate(visuals.geometryObjects):
        M = gdata.oMg[i]
        corners = _corners(go) @ np.array(M.rotation).T + np.array(M.translation)
        (moving if go.parentJoint > 0 else fixed).extend(corners)
    return np.array(moving + fixed), np.array(moving)


def _corners(go: pin.GeometryObject) -> np.ndarray:
    """Corners of a geometry object's local bounding box, (8, 3) [m] (its origin if unknown)."""
    geom = go.geometry
    try:
        geom.computeLocalAABB()
        lo = np.array(geom.aabb_local.min_, dtype=float) * np.asarray(go.meshScale)
        hi = np.array(geom.aabb_local.max_, dtype=float) * np.asarray(go.meshScale)
    except Exception:
        return np.zeros((1, 3))
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return np.zeros((1, 3))
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def _camera_side(
    robot: RobotModel, visuals: pin.GeometryModel, axis: np.ndarray, moving: np.ndarray
) -> np.ndarray:
    """The camera's side of a planar robot's plane of motion: where the root body's geometry
    lies beside the rest of the moving geometry (so that the outer links do not hide it),
    else the world's −y side."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, robot.config(robot.neutral()))
    gdata = pin.GeometryData(visuals)
    pin.updateGeometryPlacements(model, data, visuals, gdata)
    root = [
        np.array(gdata.oMg[i].translation)
        for i, go in enumerate(visuals.geometryObjects)
        if go.parentJoint == 1
    ]
    default = axis if axis[1] <= 0 else -axis
    if not root:
        return default
    lean = float((np.mean(root, axis=0) - moving.mean(axis=0)) @ axis)
    if abs(lean) < 1e-3 * float(np.ptp(moving @ axis) + 1e-9):
        return default
    return axis if lean > 0 else -axis


def scene_layout(robot: RobotModel, visuals: pin.GeometryModel) -> SceneLayout:
    """The layout of a robot's scene (see :class:`SceneLayout`)."""
    pts, moving = _geometry_points(robot, visuals)
    axis = planar_axis(robot)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.config(robot.neutral()))
    roots = [j for j in range(1, robot.model.njoints) if robot.model.parents[j] == 0]
    centre = np.mean([np.array(data.oMi[j].translation) for j in roots], axis=0)  # in the plane
    reach = max(float(np.linalg.norm(moving - centre, axis=1).max()), 0.05)
    marker = 0.08 * reach
    offset = 0.0
    if axis is not None:
        side = _camera_side(robot, visuals, axis, moving)
        offset = float(np.max((pts - centre) @ side)) + MARKER_CLEARANCE_FRACTION * reach + marker
    else:
        side = np.array([1.0, -1.2, 0.7]) / np.linalg.norm([1.0, -1.2, 0.7])
    return SceneLayout(centre, reach, axis, side, offset, marker)


def body_com(robot: RobotModel, payload: PayloadLink, mass: float) -> np.ndarray:
    """The centre of mass [m], in the body's joint frame, of the body that carries
    ``payload`` with that payload at ``mass`` kg (the rest of the body as in the URDF)."""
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
    z = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    U, V = np.meshgrid(
        np.linspace(0, 2 * math.pi, n, endpoint=False),
        np.linspace(0, 2 * math.pi, m, endpoint=False),
        indexing="ij",
    )
    rad = radius + tube * np.cos(V)
    pts = (
        (rad * np.cos(U))[..., None] * x
        + (rad * np.sin(U))[..., None] * y
        + (tube * np.sin(V))[..., None] * z
    ).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a, b = i * m + j, ((i + 1) % n) * m + j
    c, d = ((i + 1) % n) * m + (j + 1) % m, i * m + (j + 1) % m
    faces = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    return mg.TriangularMeshGeometry(pts, faces)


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
    if robot.urdf_path is not None:
        reloaded = load_model(robot.urdf_path, robot.gravity, **kwargs)
    else:
        reloaded = load_model(None, robot.gravity, urdf_string=robot.urdf_text, **kwargs)
    if reloaded.visual_model is None:
        return robot
    masses = robot.payload_masses()
    if any(abs(m - reloaded.payload_masses()[k]) > 1e-12 for k, m in masses.items()):
        reloaded = reloaded.with_payload_masses(masses)
    return reloaded
