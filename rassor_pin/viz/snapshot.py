"""A still picture of the meshcat scene with matplotlib: the robot, its ghost and its markers.

:func:`snapshot` draws what the viewer shows at given instants of a run (or a robot at
rest) as a :class:`matplotlib.figure.Figure`, from the same visual geometry, layout and
camera direction, without a browser: a picture that a notebook or report keeps where a live
viewer would be blank. Boxes, cylinders, capsules and spheres are drawn exactly; a mesh of
more than :data:`MAX_MESH_TRIANGLES` triangles is drawn as its convex hull.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .playback import playback_of, reference_masses
from .scene import EST_RGB, GHOST_RGBA, TRUE_RGB
from .scene_geometry import SceneLayout, payload_point, scene_layout, scene_visuals

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..model.robot import RobotModel

__all__ = ["MAX_MESH_TRIANGLES", "snapshot", "snapshot_pose"]

MAX_MESH_TRIANGLES = 2000
"""Meshes with more triangles are drawn as their convex hull."""
LIGHT = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
"""Direction towards the light of the flat shading (world frame)."""


def _sphere(r: float, n: int = 12) -> np.ndarray:
    u, v = np.linspace(0, 2 * math.pi, 2 * n + 1), np.linspace(0, math.pi, n + 1)
    P = (
        np.stack(
            [
                np.outer(np.cos(u), np.sin(v)),
                np.outer(np.sin(u), np.sin(v)),
                np.outer(np.ones_like(u), np.cos(v)),
            ],
            -1,
        )
        * r
    )
    return np.array(
        [
            [P[i, j], P[i + 1, j], P[i + 1, j + 1], P[i, j + 1]]
            for i in range(2 * n)
            for j in range(n)
        ]
    )


def _cylinder(r: float, half: float, n: int = 24) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n + 1)
    ring = np.stack([r * np.cos(a), r * np.sin(a)], -1)
    side = [
        [(*ring[i], -half), (*ring[i + 1], -half), (*ring[i + 1], half), (*ring[i], half)]
        for i in range(n)
    ]
    faces = [np.array(f) for f in side]
    for z in (-half, half):
        faces += [
            np.array([(0.0, 0.0, z), (*ring[i], z), (*ring[i + 1], z), (0.0, 0.0, z)])
            for i in range(n)
        ]
    return np.array(faces)


def _box(half: np.ndarray) -> np.ndarray:
    c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return np.array([c[list(q)] for q in quads])


def _mesh(geom: Any) -> np.ndarray:
    """A mesh's triangles (its convex hull's when it has many), (m, 3, 3) [m]."""
    v = np.array(geom.vertices(), dtype=float)
    if geom.num_tris > MAX_MESH_TRIANGLES:
        from scipy.spatial import ConvexHull

        return v[ConvexHull(v).simplices]
    tris = np.array([[geom.tri_indices(i)[j] for j in range(3)] for i in range(geom.num_tris)])
    return v[tris]


def _faces(go: pin.GeometryObject) -> np.ndarray | None:
    """The object's faces in its own frame, (m, k, 3) [m], or ``None`` if not drawable."""
    import coal

    g = go.geometry
    scale = np.asarray(go.meshScale, dtype=float)
    if isinstance(g, coal.Box):
        return _box(np.asarray(g.halfSide))
    if isinstance(g, coal.Sphere):
        return _sphere(g.radius)
    if isinstance(g, coal.Cylinder):
        return _cylinder(g.radius, g.halfLength)
    if isinstance(g, coal.Capsule):
        caps = [_sphere(g.radius) + np.array([0.0, 0.0, s * g.halfLength]) for s in (-1, 1)]
        return np.concatenate([_cylinder(g.radius, g.halfLength)[:24], *caps])
    if hasattr(g, "num_tris") and g.num_tris > 0:
        return _mesh(g) * scale
    return None


class _Drawing:
    """Faces and their colours, gathered for one painter-sorted collection."""

    def __init__(self) -> None:
        self.faces: list[np.ndarray] = []
        self.colours: list[np.ndarray] = []

    def add(
        self, faces: np.ndarray, M: pin.SE3 | np.ndarray, rgba: Sequence[float], shrink: float = 1.0
    ) -> None:
        R, p = (
            (np.array(M.rotation), np.array(M.translation))
            if isinstance(M, pin.SE3)
            else (np.eye(3), M)
        )
        world = faces * shrink @ R.T + p
        n = np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        shade = 0.55 + 0.45 * np.abs(n @ LIGHT)
        c = np.tile(np.asarray(rgba, dtype=float), (len(world), 1))
        c[:, :3] = np.clip(c[:, :3] * shade[:, None], 0, 1)
        self.faces.extend(world)
        self.colours.extend(c)


def _robot_faces(
    drawing: _Drawing, robot: RobotModel, visuals: pin.GeometryModel, q: np.ndarray, ghost: bool
) -> pin.Data:
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, robot.config(q))
    gdata = pin.GeometryData(visuals)
    pin.updateGeometryPlacements(model, data, visuals, gdata)
    for i, go in enumerate(visuals.geometryObjects):
        if ghost and go.parentJoint == 0:
            continue
        faces = _faces(go)
        if faces is not None:
            rgba = GHOST_RGBA if ghost else tuple(go.meshColor)
            drawing.add(faces, gdata.oMg[i], rgba, 0.985 if ghost else 1.0)
    return data


@dataclass(frozen=True)
class _Pose:
    """One instant to draw: coordinates, desired coordinates, m̂ and reference masses."""

    q: np.ndarray
    qd: np.ndarray | None = None
    m_hat: np.ndarray | None = None
    m_ref: np.ndarray | None = None
    title: str = ""
    m_true: np.ndarray | None = None


def _panel(
    ax: Any,
    robot: RobotModel,
    pose: _Pose,
    ghost: bool,
    markers: bool,
    visuals: pin.GeometryModel,
    lay: SceneLayout,
) -> None:
    """One picture of the robot at ``pose``."""
    drawing = _Drawing()
    data = _robot_faces(drawing, robot, visuals, pose.q, ghost=False)
    if ghost and pose.qd is not None and np.all(np.isfinite(pose.qd)):
        _robot_faces(drawing, robot, visuals, pose.qd, ghost=True)
    if markers and pose.m_hat is not None:
        _markers(ax, drawing, robot, pose, data, lay)
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    coll = Poly3DCollection(drawing.faces, facecolors=drawing.colours, edgecolors="none")
    ax.add_collection3d(coll)
    c, r = lay.centre, 0.8 * lay.reach
    ax.set(xlim=(c[0] - r, c[0] + r), ylim=(c[1] - r, c[1] + r), zlim=(c[2] - r, c[2] + r))
    ax.set_box_aspect((1, 1, 1), zoom=1.2)
    d = lay.view_direction
    ax.view_init(elev=math.degrees(math.asin(d[2])), azim=math.degrees(math.atan2(d[1], d[0])))
    ax.set_axis_off()
    if pose.title:
        ax.set_title(pose.title, fontsize=10)


def _markers(
    ax: Any, drawing: _Drawing, robot: RobotModel, pose: _Pose, data: pin.Data, lay: SceneLayout
) -> None:
    """Each payload link's m̂ sphere (volume ∝ m̂) and true-mass ring (yellow)."""
    assert pose.m_hat is not None
    m_ref = pose.m_ref if pose.m_ref is not None else np.ones(len(robot.payloads))
    m_true = pose.m_true if pose.m_true is not None else [p.mass for p in robot.payloads]
    z = lay.side
    x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    a = np.linspace(0, 2 * math.pi, 49)
    for k, p in enumerate(robot.payloads):
        where = np.array(data.oMi[p.body].act(payload_point(p))) + lay.side * lay.side_offset
        m = float(pose.m_hat[k])
        if math.isfinite(m) and m > 0:
            r = lay.marker_radius * (m / m_ref[k]) ** (1 / 3)
            drawing.add(_sphere(r, 8), where, (*EST_RGB, 0.6))
        if m_true[k] > 0:
            r = lay.marker_radius * (float(m_true[k]) / m_ref[k]) ** (1 / 3)
            ring = where + r * (np.outer(np.cos(a), x) + np.outer(np.sin(a), y))
            ax.plot(*ring.T, color=TRUE_RGB, lw=2.0, zorder=10)


def _figure(
    robot: RobotModel, poses: list[_Pose], ghost: bool, markers: bool, size: float
) -> Figure:
    from matplotlib.figure import Figure

    visuals, _ = scene_visuals(robot)
    lay = scene_layout(robot, visuals)
    fig = Figure(figsize=(size * len(poses), 0.8 * size), layout="constrained")
    for k, pose in enumerate(poses):
        ax = fig.add_subplot(1, len(poses), k + 1, projection="3d")
        _panel(ax, robot, pose, ghost, markers, visuals, lay)
    return fig


def snapshot(
    run: Any,
    t: float | Sequence[float] | None = None,
    *,
    ghost: bool = True,
    markers: bool = True,
    size: float = 4.0,
) -> Figure:
    """Still pictures of the scene at times ``t`` [s] of a run, side by side.

    Args:
        run: A simulation result, replay or playback; or a robot (shown at q = 0).
        t: One time or several [s] (default: the run's start and end).
        ghost: Draw the desired pose as a translucent green ghost.
        markers: Draw each payload link's m̂ sphere (volume ∝ m̂) and true-mass ring.
        size: Width of one picture [inch].
    """
    from ..model.robot import RobotModel

    if isinstance(run, RobotModel):
        return _figure(run, [_Pose(run.neutral())], ghost, markers, size)
    play = playback_of(run)
    times = (
        [float(play.t[0]), float(play.t[-1])] if t is None else [float(v) for v in np.atleast_1d(t)]
    )
    m_ref = reference_masses(play)
    poses = []
    for ti in times:
        i = play.index_at(ti)
        qd = None if play.qd is None else play.qd[i]
        title = f"t = {play.t[i]:.2f} s"
        poses.append(_Pose(play.q[i], qd, play.m_hat[i], m_ref, title, play.m_true[i]))
    return _figure(play.robot, poses, ghost, markers, size)


def snapshot_pose(
    robot: RobotModel,
    q: np.ndarray,
    qd: np.ndarray | None = None,
    m_hat: Sequence[float] | np.ndarray | None = None,
    m_ref: Sequence[float] | np.ndarray | None = None,
    *,
    title: str = "",
    ghost: bool = True,
    markers: bool = True,
    size: float = 5.0,
) -> Figure:
    """A still picture of the robot at coordinates q (desired qd, masses m̂ per payload link
    with reference masses ``m_ref`` [kg] for the spheres' volume)."""
    ref = None if m_ref is None else np.asarray(m_ref, dtype=float)
    mh = None if m_hat is None else np.asarray(m_hat, dtype=float)
    pose = _Pose(
        np.asarray(q, dtype=float),
        None if qd is None else np.asarray(qd, dtype=float),
        mh,
        ref,
        title,
    )
    return _figure(robot, [pose], ghost, markers, size)
