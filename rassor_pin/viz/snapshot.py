"""Still pictures of the meshcat scene with matplotlib: the robot, its ghost and its markers.

:func:`snapshot` draws what the viewer shows at instants of a run (or a robot at rest) from the
same visual geometry, layout and camera direction, without a browser: a picture that a notebook
or report keeps where a live viewer would be blank. Boxes, cylinders, capsules and spheres are
drawn exactly; a mesh of more than :data:`MAX_MESH_TRIANGLES` triangles as its convex hull.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .playback import playback_of, reference_masses
from .scene import EST_RGB, GHOST_RGBA, GHOST_SHRINK, TRUE_RGB
from .scene_geometry import SceneLayout, frame_of, payload_point, scene_layout, scene_visuals

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..model.robot import RobotModel

__all__ = ["MAX_MESH_TRIANGLES", "snapshot", "snapshot_pose"]

MAX_MESH_TRIANGLES = 2000
"""Meshes with more triangles are drawn as their convex hull."""
LIGHT = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
"""Direction towards the light of the flat shading (world frame)."""

Pose = tuple[np.ndarray, "np.ndarray | None", "np.ndarray | None", "np.ndarray | None", str]
"""One instant to draw: q, q_d, m̂ and true masses per payload link, title."""


def _revolved(r: np.ndarray, z: np.ndarray, n: int = 24) -> np.ndarray:
    """Quads of the surface of revolution of the profile (r, z) about the z axis, (m, 4, 3)."""
    a = np.linspace(0, 2 * math.pi, n + 1)
    P = np.stack([np.outer(np.cos(a), r), np.outer(np.sin(a), r), np.tile(z, (n + 1, 1))], -1)
    return np.stack([P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]], 2).reshape(-1, 4, 3)


def _sphere(r: float, n: int = 12) -> np.ndarray:
    v = np.linspace(0, math.pi, n + 1)
    return _revolved(r * np.sin(v), r * np.cos(v), 2 * n)


def _cylinder(r: float, half: float) -> np.ndarray:
    return _revolved(np.array([0.0, r, r, 0.0]), np.array([-half, -half, half, half]))


def _box(half: np.ndarray) -> np.ndarray:
    c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return np.array([c[list(q)] for q in quads])


def _faces(go: pin.GeometryObject) -> np.ndarray | None:
    """The object's faces in its own frame, (m, k, 3) [m], or ``None`` if not drawable."""
    import coal

    g = go.geometry
    if isinstance(g, coal.Box):
        return _box(np.asarray(g.halfSide))
    if isinstance(g, coal.Sphere):
        return _sphere(g.radius)
    if isinstance(g, coal.Cylinder):
        return _cylinder(g.radius, g.halfLength)
    if isinstance(g, coal.Capsule):
        r, h = g.radius, g.halfLength
        z = np.concatenate([h + r * np.cos(np.linspace(0, math.pi / 2, 7)),
                            -h + r * np.cos(np.linspace(math.pi / 2, math.pi, 7))])  # fmt: skip
        rad = r * np.sin(np.concatenate([np.linspace(0, math.pi / 2, 7),
                                         np.linspace(math.pi / 2, math.pi, 7)]))  # fmt: skip
        return _revolved(rad, z)
    if not (hasattr(g, "num_tris") and g.num_tris > 0):
        return None
    v = np.array(g.vertices(), dtype=float) * np.asarray(go.meshScale, dtype=float)
    if g.num_tris > MAX_MESH_TRIANGLES:
        from scipy.spatial import ConvexHull

        return v[ConvexHull(v).simplices]
    return v[np.array([[g.tri_indices(i)[j] for j in range(3)] for i in range(g.num_tris)])]


class _Drawing:
    """Faces and their shaded colours, gathered for one painter-sorted collection."""

    def __init__(self) -> None:
        self.faces: list[np.ndarray] = []
        self.colours: list[np.ndarray] = []

    def add(self, faces: np.ndarray, R: np.ndarray, p: np.ndarray, rgba: Sequence[float],
            shrink: float = 1.0) -> None:  # fmt: skip
        world = faces * shrink @ R.T + p
        n = np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        c = np.tile(np.asarray(rgba, dtype=float), (len(world), 1))
        c[:, :3] = np.clip(c[:, :3] * (0.55 + 0.45 * np.abs(n @ LIGHT))[:, None], 0, 1)
        self.faces.extend(world)
        self.colours.extend(c)


def _robot_faces(
    drawing: _Drawing, robot: RobotModel, visuals: pin.GeometryModel, q: np.ndarray, ghost: bool
) -> pin.Data:
    data, gdata = frame_of(robot, visuals, q)
    for i, go in enumerate(visuals.geometryObjects):
        faces = None if ghost and go.parentJoint == 0 else _faces(go)
        if faces is not None:
            M = gdata.oMg[i]  # type: ignore[union-attr]
            rgba = GHOST_RGBA if ghost else tuple(go.meshColor)
            drawing.add(faces, np.array(M.rotation), np.array(M.translation), rgba,
                        GHOST_SHRINK if ghost else 1.0)  # fmt: skip
    return data


def _panel(ax: Any, robot: RobotModel, pose: Pose, m_ref: np.ndarray, ghost: bool,
           markers: bool, visuals: pin.GeometryModel, lay: SceneLayout) -> None:  # fmt: skip
    """One picture of the robot at ``pose``: each payload link's m̂ sphere (volume ∝ m̂) and
    true-mass ring (yellow) beside it as in the scene."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    q, qd, m_hat, m_true, title = pose
    drawing = _Drawing()
    data = _robot_faces(drawing, robot, visuals, q, ghost=False)
    if ghost and qd is not None and np.all(np.isfinite(qd)):
        _robot_faces(drawing, robot, visuals, qd, ghost=True)
    if markers and m_hat is not None:
        mt = m_true if m_true is not None else [p.mass for p in robot.payloads]
        z = lay.side
        x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        a = np.linspace(0, 2 * math.pi, 49)
        circle = np.outer(np.cos(a), x) + np.outer(np.sin(a), np.cross(z, x))
        for k, p in enumerate(robot.payloads):
            where = np.array(data.oMi[p.body].act(payload_point(p))) + z * lay.side_offset
            if math.isfinite(m_hat[k]) and m_hat[k] > 0:
                r = lay.marker_radius * (m_hat[k] / m_ref[k]) ** (1 / 3)
                drawing.add(_sphere(r, 8), np.eye(3), where, (*EST_RGB, 0.6))
            if mt[k] > 0:
                r = lay.marker_radius * (float(mt[k]) / m_ref[k]) ** (1 / 3)
                ax.plot(*(where + r * circle).T, color=TRUE_RGB, lw=2.0, zorder=10)
    ax.add_collection3d(
        Poly3DCollection(drawing.faces, facecolors=drawing.colours, edgecolors="none")
    )
    c, r = lay.centre, 0.8 * lay.reach
    ax.set(xlim=(c[0] - r, c[0] + r), ylim=(c[1] - r, c[1] + r), zlim=(c[2] - r, c[2] + r))
    ax.set_box_aspect((1, 1, 1), zoom=1.2)
    d = lay.view_direction
    ax.view_init(elev=math.degrees(math.asin(d[2])), azim=math.degrees(math.atan2(d[1], d[0])))
    ax.set_axis_off()
    if title:
        ax.set_title(title, fontsize=10)


def _figure(robot: RobotModel, poses: list[Pose], m_ref: np.ndarray | None, ghost: bool,
            markers: bool, size: float) -> Figure:  # fmt: skip
    from matplotlib.figure import Figure

    visuals, _ = scene_visuals(robot)
    lay = scene_layout(robot, visuals)
    ref = np.ones(len(robot.payloads)) if m_ref is None else np.asarray(m_ref, dtype=float)
    fig = Figure(figsize=(size * len(poses), 0.8 * size), layout="constrained")
    for k, pose in enumerate(poses):
        ax = fig.add_subplot(1, len(poses), k + 1, projection="3d")
        _panel(ax, robot, pose, ref, ghost, markers, visuals, lay)
    return fig


def snapshot(
    run: Any,
    t: float | Sequence[float] | None = None,
    *,
    ghost: bool = True,
    markers: bool = True,
    size: float = 4.0,
) -> Figure:
    """Still pictures of the scene at times ``t`` [s] (default: the start and the end) of a
    run (result, replay or playback; or a robot, shown at q = 0), side by side, ``size``
    inches wide each; ``ghost``: the desired pose, ``markers``: the mass spheres and rings."""
    from ..model.robot import RobotModel

    if isinstance(run, RobotModel):
        return _figure(run, [(run.neutral(), None, None, None, "")], None, ghost, markers, size)
    play = playback_of(run)
    times = [play.t[0], play.t[-1]] if t is None else np.atleast_1d(t)
    poses: list[Pose] = []
    for ti in times:
        i = play.index_at(float(ti))
        qd = None if play.qd is None else play.qd[i]
        poses.append((play.q[i], qd, play.m_hat[i], play.m_true[i], f"t = {play.t[i]:.2f} s"))
    return _figure(play.robot, poses, reference_masses(play), ghost, markers, size)


def snapshot_pose(
    robot: RobotModel,
    q: np.ndarray,
    qd: np.ndarray | None = None,
    m_hat: Sequence[float] | np.ndarray | None = None,
    m_ref: Sequence[float] | np.ndarray | None = None,
    m_true: Sequence[float] | np.ndarray | None = None,
    *,
    title: str = "",
    ghost: bool = True,
    markers: bool = True,
    size: float = 5.0,
) -> Figure:
    """A still picture of the robot at coordinates q (desired qd, m̂ and true masses per
    payload link, reference masses ``m_ref`` [kg] for the spheres' volume)."""
    arr = [None if v is None else np.asarray(v, dtype=float) for v in (qd, m_hat, m_true)]
    pose: Pose = (np.asarray(q, dtype=float), arr[0], arr[1], arr[2], title)
    return _figure(robot, [pose], None if m_ref is None else np.asarray(m_ref), ghost, markers,
                   size)  # fmt: skip
