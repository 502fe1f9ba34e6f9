"""The meshcat scene of a run: robot, desired-pose ghost, centre-of-mass markers, frames.

A scene shows, from the URDF's visual geometry,

* the robot at the measured pose q(t) (the URDF's own colours),
* the desired pose q_d(t) as a translucent "ghost" (a second copy of the moving links),
* a small sphere at the **true** centre of mass of drum + regolith (from the model), with a
  ring whose radius stands for the true regolith mass m_reg,
* a small sphere at the **estimated** centre of mass, a distance â2 = g·p̂2/Ĝ2 from the drum
  axis along the drum's centre-of-mass line (θ̂ through the definitions of p2 and G2 after
  eqs 2 and 4), with a translucent sphere whose volume follows m̂_reg(t) of the default mass
  estimator (:data:`rassor_pin.estimation.payload.DEFAULT_ESTIMATOR`, ``physical``, as
  ``simulate`` reports it): it fills the true-mass ring exactly when m̂_reg = m_reg.
  The marker is hidden while â2 is not physical (p̂2, Ĝ2 not yet positive, or â2 out of
  bounds), the sphere while m̂_reg is not identifiable.

The markers sit in the plane of motion, moved along the joint axis to just outside the
robot's visual geometry on the camera's side, so that the drum cannot hide them.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..estimation import payload
from ..model.loading import RobotModel
from .replay import Playable, run_mass

with warnings.catch_warnings():
    # meshcat 0.3.2 imports zmq.eventloop.ioloop, which pyzmq deprecates.
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat.animation
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer

__all__ = ["DEFAULT_FPS", "Frame", "Scene", "check_speed", "frame_indices"]

DEFAULT_FPS = 30.0
"""Frames per second of simulated time in animations and live playback [1/s]."""

GHOST_RGBA = (0.10, 0.80, 0.35, 0.30)
"""Colour and opacity of the desired-pose ghost (RGBA, 0–1)."""
GHOST_SHRINK = 0.985
"""The ghost's links are drawn this much smaller, so that it hides inside the robot (instead
of flickering on its surface) where the tracking error is zero."""
TRUE_COM_RGB = (1.0, 0.85, 0.0)
"""Colour of the true centre-of-mass marker and of the true-mass wire sphere (RGB, 0–1)."""
EST_COM_RGB = (0.85, 0.10, 0.75)
"""Colour of the estimated centre-of-mass marker and of the m̂_reg sphere (RGB, 0–1)."""
BACKGROUND_RGB = (0.93, 0.93, 0.93)
"""Background colour of the scene (RGB, 0–1; neutral, so the URDF's colours stand out)."""

MARKER_RADIUS = 0.012
"""Radius of the true centre-of-mass marker sphere [m] (the estimated one is 3/4 of it, and
drawn a little nearer the camera, so both show when they coincide)."""
RING_TUBE_RADIUS = 0.0035
"""Tube radius of the ring that marks the true regolith mass [m]."""
MASS_SPHERE_RADIUS = 0.04
"""Radius of the mass spheres at the reference mass (the true m_reg, or 1 kg) [m]."""
MARKER_CLEARANCE = 0.02
"""Gap between the robot's visual geometry and the markers along the joint axis [m]."""

_ROOT = "rassor_pin"
_ROBOT = f"{_ROOT}/robot"
_GHOST = f"{_ROOT}/ghost"
_MARKERS = f"{_ROOT}/markers"
_COM_TRUE = f"{_MARKERS}/com_true"
_COM_HAT = f"{_MARKERS}/com_hat"
_MASS_TRUE = f"{_MARKERS}/mass_true"
_MASS_HAT = f"{_MARKERS}/mass_hat"
_HIDDEN = 1e-6
"""Scale of a marker that is not shown."""


def _a2_hat(theta_hat: np.ndarray, robot: RobotModel) -> float:
    """â2 = g p̂2 / Ĝ2 [m] (definitions of p2 and G2 in §II); NaN while not physical
    (p̂2, Ĝ2 <= 0, or â2 outside payload's A2_MIN_FRACTION–A2_MAX_FRACTION × a1)."""
    p2, G2 = float(theta_hat[1]), float(theta_hat[4])
    if not (math.isfinite(p2) and math.isfinite(G2)) or p2 <= 0 or G2 <= 0:
        return math.nan
    a2 = robot.constants.g * p2 / G2
    a1 = robot.constants.a1
    lo = payload.A2_MIN_FRACTION * a1
    hi = payload.A2_MAX_FRACTION * a1
    return a2 if lo <= a2 <= hi else math.nan


def frame_indices(t: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample indices and times [s] of animation frames every 1/fps of simulated time."""
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps = {fps!r} must be a positive number of frames per second")
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        raise ValueError("the run has no samples")
    span = float(t[-1] - t[0])
    n = math.floor(span * fps + 1e-9) + 1
    times = t[0] + np.arange(n) / fps
    idx = np.clip(np.searchsorted(t, times - 1e-9), 0, t.size - 1)
    return idx, t[idx]


def check_speed(speed: float) -> float:
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed = {speed!r} must be a positive factor (1 = real time)")
    return float(speed)


def _rgb_int(rgb: Sequence[float]) -> int:
    r, g, b = (max(0, min(255, round(255 * c))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _torus(radius: float, tube: float, normal: np.ndarray, n: int = 48, m: int = 8) -> Any:
    """A torus mesh of major radius ``radius`` and tube radius ``tube`` [m] about ``normal``."""
    z = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    u = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    v = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
    U, V = np.meshgrid(u, v, indexing="ij")
    rad = radius + tube * np.cos(V)
    pts = (
        (rad * np.cos(U))[..., None] * x
        + (rad * np.sin(U))[..., None] * y
        + (tube * np.sin(V))[..., None] * z
    ).reshape(-1, 3)
    faces = []
    for i in range(n):
        for j in range(m):
            a, b = i * m + j, ((i + 1) % n) * m + j
            c, d = ((i + 1) % n) * m + (j + 1) % m, i * m + (j + 1) % m
            faces += [(a, b, c), (a, c, d)]
    return mg.TriangularMeshGeometry(pts, np.array(faces))


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _geometry_corners(go: pin.GeometryObject) -> np.ndarray:
    """Corners of a geometry object's local bounding box, shape (8, 3) [m] (or its origin)."""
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


@dataclass(frozen=True)
class _SceneGeometry:
    """What the scene needs to know about a robot, in world coordinates at paper q = 0."""

    pivot: np.ndarray  # joint 1's position [m]
    axis: np.ndarray  # joint 1's axis (unit)
    arm: np.ndarray  # the arm's direction at q1 = 0 (unit, horizontal)
    side: np.ndarray  # unit vector along ∓axis towards the camera
    side_offset: float  # distance of the markers from the plane of motion through the pivot [m]
    reach: float  # largest distance of visual geometry from joint 1's axis [m]
    com_dir: np.ndarray  # the drum's centre-of-mass direction in the drum joint frame (unit)
    com_lever: np.ndarray  # true drum + regolith centre of mass in the drum joint frame [m]


def _scene_geometry(robot: RobotModel) -> _SceneGeometry:
    model = robot.model
    data = model.createData()
    q0 = robot.to_pinocchio(np.zeros(2))
    pin.forwardKinematics(model, data, q0)
    pin.computeJointJacobians(model, data, q0)
    J = pin.getJointJacobian(model, data, 1, pin.ReferenceFrame.WORLD)
    axis = np.array(J[3:, 0], dtype=float)
    axis /= np.linalg.norm(axis)
    pivot = np.array(data.oMi[1].translation, dtype=float)
    arm = np.array(data.oMi[2].translation, dtype=float) - pivot
    arm -= (arm @ axis) * axis
    a1 = float(np.linalg.norm(arm))
    arm = arm / a1 if a1 > 0 else np.array([1.0, 0.0, 0.0])
    side = -axis  # the shipped URDF: axis −y, camera and markers on +y
    lever = np.array(model.inertias[2].lever, dtype=float)
    R2 = np.array(data.oMi[2].rotation)
    if np.linalg.norm(lever) > 1e-9:
        com_dir = lever / np.linalg.norm(lever)
    else:  # centre of mass on the drum axis: the arm's line at q2 = 0, in the drum frame
        com_dir = R2.T @ arm
    side_extent, reach = _visual_extent(robot, data, pivot, axis, side)
    return _SceneGeometry(
        pivot=pivot,
        axis=axis,
        arm=arm,
        side=side,
        side_offset=side_extent + MARKER_CLEARANCE + MASS_SPHERE_RADIUS,
        reach=max(reach, a1, 0.05),
        com_dir=com_dir,
        com_lever=lever,
    )


def _visual_extent(
    robot: RobotModel, data: pin.Data, pivot: np.ndarray, axis: np.ndarray, side: np.ndarray
) -> tuple[float, float]:
    """Extent of the visual geometry along ``side`` from the pivot, and largest distance of
    the moving links' geometry from joint 1's axis [m] (0 without visual geometry)."""
    side_extent = reach = 0.0
    vm = robot.visual_model
    if vm is None:
        return side_extent, reach
    vdata = pin.GeometryData(vm)
    pin.updateGeometryPlacements(robot.model, data, vm, vdata)
    for i, go in enumerate(vm.geometryObjects):
        M = vdata.oMg[i]
        corners = _geometry_corners(go) @ np.array(M.rotation).T + np.array(M.translation)
        rel = corners - pivot
        side_extent = max(side_extent, float(np.max(rel @ side)))
        if go.parentJoint > 0:
            radial = rel - np.outer(rel @ axis, axis)
            reach = max(reach, float(np.max(np.linalg.norm(radial, axis=1))))
    return side_extent, reach


def _moving_visuals(gm: pin.GeometryModel) -> pin.GeometryModel:
    """A copy of a geometry model without the objects fixed to the world (for the ghost)."""
    out = pin.GeometryModel()
    for go in gm.geometryObjects:
        if go.parentJoint > 0:
            out.addGeometryObject(go.copy() if hasattr(go, "copy") else go)
    return out


@dataclass(frozen=True)
class Frame:
    """Everything that changes in the scene at one instant."""

    transforms: dict[str, np.ndarray]  # node path → 4×4 (without scale)
    scales: dict[str, float]  # node path → uniform scale (_HIDDEN: not shown)
    mass_hat_scale: float  # scale of the m̂_reg sphere (1 = reference mass)
    estimate_visible: bool  # the estimated markers are shown
    t: float
    m_reg_hat: float
    a2_hat: float


class Scene:
    """Builds the scene in a meshcat visualizer and computes its frames."""

    def __init__(self, vis: Any, robot: RobotModel, *, ghost: bool, markers: bool) -> None:
        if robot.visual_model is None:
            raise ValueError(
                "the robot has no visual geometry; load it with load_model(..., with_geometry=True)"
            )
        self.vis = vis
        self.robot = robot
        self.geo = _scene_geometry(robot)
        self.ghost = ghost
        self.markers = markers
        self.m_ref = robot.m_reg if robot.m_reg > 0 else 1.0
        self.viz = MeshcatVisualizer(robot.model, None, robot.visual_model)
        self.viz.initViewer(viewer=vis)
        self.ghost_viz: MeshcatVisualizer | None = None
        self._build()

    # -- building

    def _build(self) -> None:
        vis, geo = self.vis, self.geo
        vis[_ROOT].delete()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # unsupported geometry: skipped
            self.viz.loadViewerModel(rootNodeName=_ROBOT)
            if self.ghost:
                ghost_model = _moving_visuals(self.robot.visual_model)
                self.ghost_viz = MeshcatVisualizer(self.robot.model, None, ghost_model)
                self.ghost_viz.initViewer(viewer=vis)
                self.ghost_viz.loadViewerModel(rootNodeName=_GHOST, visual_color=list(GHOST_RGBA))
        if self.markers:
            vis[_COM_TRUE].set_object(
                mg.Sphere(MARKER_RADIUS), mg.MeshLambertMaterial(color=_rgb_int(TRUE_COM_RGB))
            )
            vis[_MASS_TRUE].set_object(
                _torus(MASS_SPHERE_RADIUS, RING_TUBE_RADIUS, self.geo.side),
                mg.MeshLambertMaterial(color=_rgb_int(TRUE_COM_RGB)),
            )
            vis[_COM_HAT].set_object(
                mg.Sphere(0.75 * MARKER_RADIUS),
                mg.MeshLambertMaterial(color=_rgb_int(EST_COM_RGB)),
            )
            vis[_MASS_HAT].set_object(
                mg.Sphere(MASS_SPHERE_RADIUS),
                mg.MeshLambertMaterial(color=_rgb_int(EST_COM_RGB), transparent=True, opacity=0.45),
            )
        # Centre the view on the arm's pivot; the grid stays on the ground (world z = 0).
        vis[_ROOT].set_transform(_translation(-geo.pivot))
        vis["/Grid"].set_transform(_translation(np.array([0.0, 0.0, -geo.pivot[2]])))
        vis["/Axes"].set_property("visible", False)
        vis["/Background"].set_property("top_color", list(BACKGROUND_RGB))
        vis["/Background"].set_property("bottom_color", list(BACKGROUND_RGB))
        self.set_camera()

    def set_camera(
        self, direction: Sequence[float] | None = None, distance: float | None = None
    ) -> None:
        """Place the camera looking at the arm's pivot.

        Args:
            direction: From the pivot towards the camera, world frame (z up); default: from
                the markers' side, a little from the front and above.
            distance: From the pivot [m]; default 2.2 × the robot's reach.
        """
        geo = self.geo
        if direction is None:
            d = 1.0 * geo.side + 0.35 * geo.arm + 0.30 * np.array([0.0, 0.0, 1.0])
        else:
            d = np.asarray(direction, dtype=float)
        d = d / np.linalg.norm(d)
        dist = 2.2 * geo.reach if distance is None else float(distance)
        p = d * dist
        # The camera lives in meshcat's y-up "rotated" frame: world (x, y, z) → (x, z, −y).
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(p[0]), float(p[2]), float(-p[1])]
        )

    # -- frames

    def frame(self, q: np.ndarray, qd: np.ndarray | None, theta_hat: np.ndarray | None,
              m_reg_hat: float, t: float = 0.0) -> Frame:  # fmt: skip
        """The scene at joint angles q, desired qd [rad], estimate θ̂ and m̂_reg [kg]."""
        robot = self.robot
        model = robot.model
        transforms: dict[str, np.ndarray] = {}
        data = self.viz.data
        pin.forwardKinematics(model, data, robot.to_pinocchio(q))
        transforms.update(self._geometry_transforms(self.viz, data))
        if self.ghost_viz is not None and qd is not None and np.all(np.isfinite(qd)):
            gdata = self.ghost_viz.data
            pin.forwardKinematics(model, gdata, robot.to_pinocchio(qd))
            transforms.update(self._geometry_transforms(self.ghost_viz, gdata, GHOST_SHRINK))
        if not self.markers:
            return Frame(transforms, {}, _HIDDEN, False, float(t), float(m_reg_hat), math.nan)
        a2_hat = math.nan if theta_hat is None else _a2_hat(theta_hat, robot)
        scales, scale = self._markers(transforms, data.oMi[2], a2_hat, m_reg_hat)
        visible = math.isfinite(a2_hat)
        return Frame(transforms, scales, scale, visible, float(t), float(m_reg_hat), a2_hat)

    def _markers(
        self, transforms: dict[str, np.ndarray], oM2: pin.SE3, a2_hat: float, m_reg_hat: float
    ) -> tuple[dict[str, float], float]:
        """Add the markers' placements to ``transforms``; return their scales and the m̂_reg
        sphere's scale (1 = the reference mass)."""
        geo = self.geo
        offset = geo.side * geo.side_offset
        p_true = np.array(oM2.act(geo.com_lever)) + offset
        transforms[_COM_TRUE] = _translation(p_true)
        transforms[_MASS_TRUE] = _translation(p_true)
        com_visible = math.isfinite(a2_hat)
        p_hat = np.array(oM2.act(a2_hat * geo.com_dir)) + offset if com_visible else p_true
        mass_visible = math.isfinite(m_reg_hat)
        scale = _HIDDEN
        if mass_visible:
            scale = max(max(m_reg_hat, 0.0) / self.m_ref, 0.0) ** (1.0 / 3.0)
            scale = max(scale, 1e-3)
        # the estimated marker a little nearer the camera, so both show when they coincide
        transforms[_COM_HAT] = _translation(p_hat + MARKER_RADIUS * geo.side)
        transforms[_MASS_HAT] = _translation(p_hat)
        scales = {
            _COM_HAT: 1.0 if com_visible else _HIDDEN,
            _MASS_HAT: scale if mass_visible else _HIDDEN,
        }
        return scales, scale

    def _geometry_transforms(
        self, viz: MeshcatVisualizer, data: pin.Data, shrink: float = 1.0
    ) -> dict[str, np.ndarray]:
        gm, gd = viz.visual_model, viz.visual_data
        pin.updateGeometryPlacements(self.robot.model, data, gm, gd)
        out = {}
        for i, go in enumerate(gm.geometryObjects):
            T = np.array(gd.oMg[i].homogeneous)
            T[:3, :3] = T[:3, :3] * (shrink * np.asarray(go.meshScale))
            out[viz.getViewerNodeName(go, pin.GeometryType.VISUAL)] = T
        return out

    def run_frames(self, run: Playable, fps: float) -> tuple[list[Frame], str]:
        """One frame every 1/fps of simulated time, and the mass estimator's name."""
        idx, times = frame_indices(run.t, fps)
        m_hat, estimator = run_mass(run)
        q = np.asarray(run.q, dtype=float)
        qd = np.asarray(run.qd, dtype=float)
        th = np.asarray(run.theta_hat, dtype=float)
        frames = [self.frame(q[i], qd[i], th[i], float(m_hat[i]), float(ti))
                  for i, ti in zip(idx, times, strict=True)]  # fmt: skip
        return frames, estimator

    # -- sending

    def send(self, frame: Frame) -> None:
        """Show one frame in the live viewer."""
        vis = self.vis
        for path, T in frame.transforms.items():
            if path in frame.scales:
                T = T.copy()
                T[:3, :3] *= frame.scales[path]
            vis[path].set_transform(T)

    def animation(self, frames: list[Frame], fps: float, speed: float) -> Any:
        """A meshcat animation of the frames, played at ``speed`` × real time."""
        anim = meshcat.animation.Animation(default_framerate=fps * speed)
        for k, fr in enumerate(frames):
            with anim.at_frame(self.vis, k) as af:
                for path, T in fr.transforms.items():
                    af[path].set_transform(T)
                # Hidden markers are shrunk to nothing: three.js's mixer does not reliably
                # re-apply boolean "visible" tracks after a seek.
                for path, scale in fr.scales.items():
                    af[path].set_property("scale", "vector3", [scale, scale, scale])
        return anim
