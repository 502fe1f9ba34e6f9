"""The meshcat scene of a run, for any robot: robot, desired-pose ghost, payload markers.

A scene shows

* the robot at q(t), from its URDF's visual geometry in the URDF's colours (a stick model of
  joints and rods when it has none, :func:`~rassor_pin.viz.scene_geometry.scene_visuals`);
  continuous joints turn without bound (:meth:`RobotModel.config`);
* the desired pose q_d(t) as a translucent green ghost (a slightly shrunk copy of the moving
  links, so that it hides inside the robot where the tracking error is zero);
* per payload link, a translucent magenta sphere whose volume follows the link's estimated
  mass m̂(t), inside a yellow ring whose size stands for the true mass (the sphere fills the
  ring exactly when m̂ = m); hidden while m̂ is not identifiable;
* on the paper's arm in its θ, a yellow marker at the true centre of mass of drum + regolith
  and a magenta one at the estimated centre of mass, â2 = g p̂2 / Ĝ2 from the drum axis along
  the drum's centre-of-mass line (the definitions of p2 and G2 after eqs 2 and 4); the mass
  sphere then sits at the estimated centre of mass, the ring at the true one.

On a planar robot the markers sit beside the plane of motion, on the camera's side, so that
the geometry cannot hide them; on any other robot they are drawn over the geometry.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..model.robot import RobotModel
from .playback import Playback, frame_indices, reference_masses
from .scene_geometry import body_com, payload_point, scene_layout, scene_visuals, torus

with warnings.catch_warnings():
    # meshcat 0.3.2 imports zmq.eventloop.ioloop, which pyzmq deprecates.
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat.animation
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer

__all__ = ["EST_RGB", "GHOST_RGBA", "TRUE_RGB", "Frame", "Scene"]

GHOST_RGBA = (0.10, 0.80, 0.35, 0.30)
"""Colour and opacity of the desired-pose ghost (RGBA, 0–1)."""
GHOST_SHRINK = 0.985
"""The ghost's links are drawn this much smaller, so that it hides inside the robot (instead
of flickering on its surface) where the tracking error is zero."""
TRUE_RGB = (1.0, 0.85, 0.0)
"""Colour of the true centre-of-mass marker and of the true-mass rings (RGB, 0–1)."""
EST_RGB = (0.85, 0.10, 0.75)
"""Colour of the estimated centre-of-mass marker and of the m̂ spheres (RGB, 0–1)."""
BACKGROUND_RGB = (0.93, 0.93, 0.93)
"""Background colour of the scene (RGB, 0–1; neutral, so the URDF's colours stand out)."""
COM_MARKER_FRACTION = 0.3
"""Radius of the centre-of-mass markers, as a fraction of the mass spheres' (the estimated
one is 3/4 of the true one and drawn a little nearer the camera, so both show)."""
RING_TUBE_FRACTION = 0.09
"""Tube radius of a true-mass ring, as a fraction of its radius."""
HIDDEN = 1e-6
"""Scale of a marker that is not shown (three.js's animation mixer does not reliably re-apply
boolean "visible" tracks after a seek, so hidden markers are shrunk to nothing)."""

ROOT = "rassor_pin"
ROBOT = f"{ROOT}/robot"
GHOST = f"{ROOT}/ghost"
MARKERS = f"{ROOT}/markers"
COM_TRUE = f"{MARKERS}/com_true"
COM_HAT = f"{MARKERS}/com_hat"


def mass_hat_node(link: str) -> str:
    """The node of a link's m̂ sphere."""
    return f"{MARKERS}/{link}/mass_hat"


def mass_true_node(link: str) -> str:
    """The node of a link's true-mass ring."""
    return f"{MARKERS}/{link}/mass_true"


def _rgb_int(rgb: Sequence[float]) -> int:
    r, g, b = (max(0, min(255, round(255 * c))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _moving_visuals(gm: pin.GeometryModel) -> pin.GeometryModel:
    """A copy of a geometry model without the objects fixed to the world (for the ghost)."""
    out = pin.GeometryModel()
    for go in gm.geometryObjects:
        if go.parentJoint > 0:
            out.addGeometryObject(go.copy() if hasattr(go, "copy") else go)
    return out


def _mass_scale(m: float, m_ref: float) -> float:
    """Uniform scale of a sphere whose volume stands for m (1 at m_ref); HIDDEN if unknown."""
    if not math.isfinite(m):
        return HIDDEN
    return max((max(m, 0.0) / m_ref) ** (1.0 / 3.0), 1e-3)


@dataclass(frozen=True)
class Frame:
    """Everything that changes in the scene at one instant.

    Attributes:
        transforms: Node path → rigid 4×4 placement (world frame of the scene).
        scales: Node path → uniform scale of the markers (HIDDEN: not shown).
        t: Time [s]. m_hat: Each link's m̂ [kg]. m_true: Each link's true mass [kg].
        a2_hat: The paper's â2 [m] (NaN when not shown).
    """

    transforms: dict[str, np.ndarray]
    scales: dict[str, float]
    t: float
    m_hat: tuple[float, ...]
    m_true: tuple[float, ...]
    a2_hat: float = math.nan


class Scene:
    """Builds the scene in a meshcat visualizer and computes its frames (module doc).

    Args:
        vis: The ``meshcat.Visualizer``.
        robot: The robot.
        ghost: Show the desired pose as a ghost.
        markers: Show the payload markers.
    """

    def __init__(
        self, vis: Any, robot: RobotModel, *, ghost: bool = True, markers: bool = True
    ) -> None:
        self.vis = vis
        self.robot = robot
        self.visuals, self.stick_model = scene_visuals(robot)
        self.layout = scene_layout(robot, self.visuals)
        self.ghost = ghost
        self.markers = markers
        self.m_ref = np.array([p.mass if p.mass > 0 else 1.0 for p in robot.payloads])
        self.paper = robot.paper
        self.viz = MeshcatVisualizer(robot.model, None, self.visuals)
        self.viz.initViewer(viewer=vis)
        self.ghost_viz: MeshcatVisualizer | None = None
        self._scale: dict[str, np.ndarray] = {}
        self._build()

    # -- building

    def _build(self) -> None:
        vis, lay = self.vis, self.layout
        vis[ROOT].delete()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # unsupported geometry: skipped
            self.viz.loadViewerModel(rootNodeName=ROBOT)
            self._remember_scales(self.viz, 1.0)
            if self.ghost:
                ghost_model = _moving_visuals(self.visuals)
                self.ghost_viz = MeshcatVisualizer(self.robot.model, None, ghost_model)
                self.ghost_viz.initViewer(viewer=vis)
                self.ghost_viz.loadViewerModel(rootNodeName=GHOST, visual_color=list(GHOST_RGBA))
                self._remember_scales(self.ghost_viz, GHOST_SHRINK)
        if self.markers:
            self._build_markers()
        # Centre the view on the robot; the grid stays on the ground (world z = 0).
        vis[ROOT].set_transform(_translation(-lay.centre))
        vis["/Grid"].set_transform(_translation(np.array([0.0, 0.0, -lay.centre[2]])))
        vis["/Axes"].set_property("visible", False)
        vis["/Background"].set_property("top_color", list(BACKGROUND_RGB))
        vis["/Background"].set_property("bottom_color", list(BACKGROUND_RGB))
        self.set_camera()

    def _remember_scales(self, viz: MeshcatVisualizer, shrink: float) -> None:
        for go in viz.visual_model.geometryObjects:
            s = shrink * np.asarray(go.meshScale, dtype=float)
            if np.any(s != 1.0):
                self._scale[viz.getViewerNodeName(go, pin.GeometryType.VISUAL)] = s

    def _material(self, rgb: Sequence[float], opacity: float = 1.0) -> Any:
        over = {} if self.layout.axis is not None else {"depthTest": False}
        return mg.MeshLambertMaterial(
            color=_rgb_int(rgb), transparent=opacity < 1.0, opacity=opacity, **over
        )

    def _build_markers(self) -> None:
        r = self.layout.marker_radius
        for link in self.robot.payload_links:
            self.vis[mass_true_node(link)].set_object(
                torus(r, RING_TUBE_FRACTION * r, self.layout.side), self._material(TRUE_RGB)
            )
            self.vis[mass_hat_node(link)].set_object(mg.Sphere(r), self._material(EST_RGB, 0.45))
        if self._paper_markers_possible():
            c = COM_MARKER_FRACTION * r
            self.vis[COM_TRUE].set_object(mg.Sphere(c), self._material(TRUE_RGB))
            self.vis[COM_HAT].set_object(mg.Sphere(0.75 * c), self._material(EST_RGB))

    def _paper_markers_possible(self) -> bool:
        return self.paper is not None and self.paper.regolith_link is not None

    def set_camera(
        self, direction: Sequence[float] | None = None, distance: float | None = None
    ) -> None:
        """Place the camera looking at the scene's centre.

        Args:
            direction: From the centre towards the camera, world frame (z up); default: from
                the markers' side of a planar robot, a little from the front and above.
            distance: From the centre [m]; default 2.2 × the robot's reach.
        """
        lay = self.layout
        d = lay.view_direction if direction is None else np.asarray(direction, dtype=float)
        d = d / np.linalg.norm(d)
        p = d * (2.2 * lay.reach if distance is None else float(distance))
        # The camera lives in meshcat's y-up "rotated" frame: world (x, y, z) → (x, z, −y).
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(p[0]), float(p[2]), float(-p[1])]
        )

    # -- frames

    def use_run(self, play: Playback) -> None:
        """Take the reference masses of the mass spheres from a run (its largest true masses)."""
        if play.robot.payloads:
            self.m_ref = reference_masses(play)

    def frame(
        self,
        q: np.ndarray,
        qd: np.ndarray | None = None,
        m_hat: Sequence[float] | None = None,
        m_true: Sequence[float] | None = None,
        theta_hat: np.ndarray | None = None,
        t: float = 0.0,
    ) -> Frame:
        """The scene at coordinates q and desired qd [rad or m], masses m̂ and m [kg] per
        payload link (``None``: m̂ hidden, m the URDF's) and the paper's θ̂ (``None``: no
        estimated centre of mass)."""
        robot = self.robot
        P = len(robot.payloads)
        mh = tuple(float(v) for v in (m_hat if m_hat is not None else [math.nan] * P))
        mt = tuple(
            float(v) for v in (m_true if m_true is not None else [p.mass for p in robot.payloads])
        )
        data = self.viz.data
        pin.forwardKinematics(robot.model, data, robot.config(np.asarray(q, dtype=float)))
        transforms = self._geometry(self.viz, data)
        if self.ghost_viz is not None and qd is not None and np.all(np.isfinite(qd)):
            gdata = self.ghost_viz.data
            pin.forwardKinematics(robot.model, gdata, robot.config(np.asarray(qd, dtype=float)))
            transforms.update(self._geometry(self.ghost_viz, gdata))
        scales: dict[str, float] = {}
        a2 = math.nan
        if self.markers:
            a2 = self._markers(transforms, scales, data, mh, mt, theta_hat)
        return Frame(transforms, scales, float(t), mh, mt, a2)

    def _geometry(self, viz: MeshcatVisualizer, data: pin.Data) -> dict[str, np.ndarray]:
        gm, gd = viz.visual_model, viz.visual_data
        pin.updateGeometryPlacements(self.robot.model, data, gm, gd)
        return {
            viz.getViewerNodeName(go, pin.GeometryType.VISUAL): np.array(gd.oMg[i].homogeneous)
            for i, go in enumerate(gm.geometryObjects)
        }

    def _markers(
        self,
        transforms: dict[str, np.ndarray],
        scales: dict[str, float],
        data: pin.Data,
        m_hat: tuple[float, ...],
        m_true: tuple[float, ...],
        theta_hat: np.ndarray | None,
    ) -> float:
        """Place the payload markers (module doc); returns â2 [m] (NaN when not shown)."""
        lay = self.layout
        offset = lay.side * lay.side_offset
        a2 = math.nan
        for k, p in enumerate(self.robot.payloads):
            oM = data.oMi[p.body]
            ring = sphere = np.array(oM.act(payload_point(p))) + offset
            if self._paper_markers_possible() and p.name == self.paper.regolith_link:  # type: ignore[union-attr]
                ring, sphere, a2 = self._paper_com(transforms, scales, oM, p, m_true[k], theta_hat)
            transforms[mass_true_node(p.name)] = _translation(ring)
            transforms[mass_hat_node(p.name)] = _translation(sphere)
            scales[mass_true_node(p.name)] = (
                _mass_scale(m_true[k], self.m_ref[k]) if m_true[k] > 0 else HIDDEN
            )
            scales[mass_hat_node(p.name)] = _mass_scale(m_hat[k], self.m_ref[k])
        return a2

    def _paper_com(
        self,
        transforms: dict[str, np.ndarray],
        scales: dict[str, float],
        oM: pin.SE3,
        p: Any,
        m_true: float,
        theta_hat: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """The paper's true and estimated centre-of-mass markers of drum + regolith; returns
        (ring position, sphere position, â2)."""
        lay = self.layout
        offset = lay.side * lay.side_offset
        lever = body_com(self.robot, p, m_true)
        p_true = np.array(oM.act(lever)) + offset
        a2 = math.nan if theta_hat is None else self._a2_hat(theta_hat)
        shown = math.isfinite(a2)
        p_hat = np.array(oM.act(a2 * self._com_dir(lever))) + offset if shown else p_true
        c = COM_MARKER_FRACTION * lay.marker_radius
        transforms[COM_TRUE] = _translation(p_true)
        transforms[COM_HAT] = _translation(p_hat + c * lay.side)
        scales[COM_TRUE] = 1.0
        scales[COM_HAT] = 1.0 if shown else HIDDEN
        return p_true, p_hat, a2

    def _com_dir(self, lever: np.ndarray) -> np.ndarray:
        """Unit direction of the drum's centre of mass in the drum joint's frame."""
        n = float(np.linalg.norm(lever))
        if n > 1e-9:
            return lever / n
        full = np.array(self.robot.model.inertias[2].lever, dtype=float)
        return (
            full / np.linalg.norm(full)
            if np.linalg.norm(full) > 1e-9
            else np.array([1.0, 0.0, 0.0])
        )

    def _a2_hat(self, theta_hat: np.ndarray) -> float:
        """â2 = g p̂2 / Ĝ2 [m]; NaN while not physical (p̂2 or Ĝ2 <= 0, or â2 outside the
        bounds of eq. (17)'s guard)."""
        from ..estimation.paper_estimators import A2_MAX_FRACTION, A2_MIN_FRACTION

        c = self.paper.constants  # type: ignore[union-attr]
        p2, G2 = float(theta_hat[1]), float(theta_hat[4])
        if not (math.isfinite(p2) and math.isfinite(G2)) or p2 <= 0 or G2 <= 0:
            return math.nan
        a2 = c.g * p2 / G2
        return a2 if A2_MIN_FRACTION * c.a1 <= a2 <= A2_MAX_FRACTION * c.a1 else math.nan

    def run_frames(
        self, play: Playback, fps: float, progress: Callable[[int], None] | None = None
    ) -> list[Frame]:
        """One frame every 1/fps of simulated time (``progress`` is called after each)."""
        self.use_run(play)
        idx, times = frame_indices(play.t, fps)
        frames = []
        for i, ti in zip(idx, times, strict=True):
            th = None if play.theta_hat is None else play.theta_hat[i]
            qd = None if play.qd is None else play.qd[i]
            frames.append(self.frame(play.q[i], qd, play.m_hat[i], play.m_true[i], th, float(ti)))
            if progress is not None:
                progress(1)
        return frames

    # -- sending

    def send(self, frame: Frame) -> None:
        """Show one frame in the live viewer."""
        for path, T in frame.transforms.items():
            if path in self._scale or path in frame.scales:
                T = T.copy()
                T[:3, :3] = T[:3, :3] * self._scale.get(path, 1.0) * frame.scales.get(path, 1.0)
            self.vis[path].set_transform(T)

    def animation(
        self,
        frames: list[Frame],
        fps: float,
        speed: float,
        progress: Callable[[int], None] | None = None,
    ) -> Any:
        """A meshcat animation of the frames, played at ``speed`` × real time (send the first
        frame live before, for the geometry's constant scales)."""
        anim = meshcat.animation.Animation(default_framerate=fps * speed)
        for k, fr in enumerate(frames):
            with anim.at_frame(self.vis, k) as af:
                for path, T in fr.transforms.items():
                    af[path].set_transform(T)
                for path, s in fr.scales.items():
                    af[path].set_property("scale", "vector3", [s, s, s])
            if progress is not None:
                progress(1)
        return anim
