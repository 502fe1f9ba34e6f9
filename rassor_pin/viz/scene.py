"""The meshcat scene of a run, for any robot: robot, desired-pose ghost, payload markers.

* The robot at q(t) from its URDF's visual geometry and colours (a stick model without one,
  :func:`~rassor_pin.viz.scene_geometry.scene_visuals`); continuous joints turn without bound
  (:meth:`RobotModel.config`), so a drum spins in the animation;
* q_d(t) as a translucent green ghost, slightly shrunk so that it hides inside the robot where
  the tracking error is zero;
* per payload link, a translucent magenta sphere whose volume follows m̂(t), inside a yellow
  ring for the true mass (the sphere fills it when m̂ = m); hidden while m̂ is unknown;
* on the paper's arm in its θ, yellow and magenta markers at the true and the estimated centre
  of mass of drum + regolith, â2 = g p̂2 / Ĝ2 from the drum axis (after eqs 2 and 4); the
  sphere then sits at the estimated centre of mass, the ring at the true one.

On a planar robot the markers sit beside the plane of motion on the camera's side; on any
other robot they are drawn over the geometry.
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
    warnings.simplefilter("ignore", DeprecationWarning)  # meshcat 0.3.2 imports zmq.eventloop
    import meshcat.animation
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer

__all__ = ["EST_RGB", "GHOST_RGBA", "TRUE_RGB", "Frame", "Scene"]

GHOST_RGBA = (0.10, 0.80, 0.35, 0.30)
"""Colour and opacity of the desired-pose ghost (RGBA, 0–1)."""
GHOST_SHRINK = 0.985
"""Scale of the ghost's links (so it hides inside the robot instead of flickering on it)."""
TRUE_RGB = (1.0, 0.85, 0.0)
"""Colour of the true centre of mass and of the true-mass rings (RGB, 0–1)."""
EST_RGB = (0.85, 0.10, 0.75)
"""Colour of the estimated centre of mass and of the m̂ spheres (RGB, 0–1)."""
BACKGROUND_RGB = (0.93, 0.93, 0.93)
"""Neutral background, so that the URDF's colours stand out."""
COM_MARKER_FRACTION = 0.3
"""Radius of the centre-of-mass markers as a fraction of the mass spheres' (the estimated one
3/4 of that, a little nearer the camera, so both show)."""
RING_TUBE_FRACTION = 0.09
"""Tube radius of a true-mass ring, as a fraction of its radius."""
HIDDEN = 1e-6
"""Scale of a marker not shown (three.js's mixer does not reliably re-apply "visible" tracks
after a seek, so hidden markers shrink to nothing)."""

ROOT = "rassor_pin"
ROBOT, GHOST, MARKERS = f"{ROOT}/robot", f"{ROOT}/ghost", f"{ROOT}/markers"
COM_TRUE, COM_HAT = f"{MARKERS}/com_true", f"{MARKERS}/com_hat"


def mass_hat_node(link: str) -> str:
    """The node of a link's m̂ sphere."""
    return f"{MARKERS}/{link}/mass_hat"


def mass_true_node(link: str) -> str:
    """The node of a link's true-mass ring."""
    return f"{MARKERS}/{link}/mass_true"


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _mass_scale(m: float, m_ref: float) -> float:
    """Scale of a sphere whose volume stands for m (1 at m_ref); HIDDEN if unknown."""
    return max((max(m, 0.0) / m_ref) ** (1.0 / 3.0), 1e-3) if math.isfinite(m) else HIDDEN


@dataclass(frozen=True)
class Frame:
    """What changes in the scene at one instant: node → 4×4 placement (``transforms``) and
    marker scale (``scales``, HIDDEN: not shown), time t [s], each link's m̂ and true mass [kg]
    and the paper's â2 [m] (NaN when not shown)."""

    transforms: dict[str, np.ndarray]
    scales: dict[str, float]
    t: float
    m_hat: tuple[float, ...]
    m_true: tuple[float, ...]
    a2_hat: float = math.nan


class Scene:
    """Builds the scene (module doc) in the ``meshcat.Visualizer`` ``vis`` and computes its
    frames; ``ghost``/``markers``: show the desired pose / the payload markers."""

    def __init__(
        self, vis: Any, robot: RobotModel, *, ghost: bool = True, markers: bool = True
    ) -> None:
        self.vis, self.robot, self.ghost, self.markers = vis, robot, ghost, markers
        self.visuals, self.stick_model = scene_visuals(robot)
        self.layout = scene_layout(robot, self.visuals)
        self.m_ref = np.array([p.mass if p.mass > 0 else 1.0 for p in robot.payloads])
        self.paper = robot.paper if robot.paper and robot.paper.regolith_link else None
        self._scale: dict[str, np.ndarray] = {}
        lay = self.layout
        vis[ROOT].delete()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # unsupported geometry: skipped
            self.viz = self._load(self.visuals, ROBOT, 1.0)
            self.ghost_viz = None
            if ghost:
                moving = pin.GeometryModel()
                for go in self.visuals.geometryObjects:
                    if go.parentJoint > 0:
                        moving.addGeometryObject(go.copy() if hasattr(go, "copy") else go)
                self.ghost_viz = self._load(moving, GHOST, GHOST_SHRINK, list(GHOST_RGBA))
        if markers:
            self._build_markers()
        vis[ROOT].set_transform(_translation(-lay.centre))  # the grid stays on the ground
        vis["/Grid"].set_transform(_translation(np.array([0.0, 0.0, -lay.centre[2]])))
        vis["/Axes"].set_property("visible", False)
        for side in ("top_color", "bottom_color"):
            vis["/Background"].set_property(side, list(BACKGROUND_RGB))
        self.set_camera()

    def _load(
        self, gm: pin.GeometryModel, root: str, shrink: float, color: Any = None
    ) -> MeshcatVisualizer:
        viz = MeshcatVisualizer(self.robot.model, None, gm)
        viz.initViewer(viewer=self.vis)
        viz.loadViewerModel(rootNodeName=root, visual_color=color)
        for go in gm.geometryObjects:
            s = shrink * np.asarray(go.meshScale, dtype=float)
            if np.any(s != 1.0):
                self._scale[viz.getViewerNodeName(go, pin.GeometryType.VISUAL)] = s
        return viz

    def _material(self, rgb: Sequence[float], opacity: float = 1.0) -> Any:
        colour = sum(
            max(0, min(255, round(255 * c))) << s for c, s in zip(rgb[:3], (16, 8, 0), strict=True)
        )
        over = {} if self.layout.axis is not None else {"depthTest": False}
        return mg.MeshLambertMaterial(
            color=colour, transparent=opacity < 1.0, opacity=opacity, **over
        )

    def _build_markers(self) -> None:
        r = self.layout.marker_radius
        for link in self.robot.payload_links:
            ring = torus(r, RING_TUBE_FRACTION * r, self.layout.side)
            self.vis[mass_true_node(link)].set_object(ring, self._material(TRUE_RGB))
            self.vis[mass_hat_node(link)].set_object(mg.Sphere(r), self._material(EST_RGB, 0.45))
        if self.paper is not None:
            c = COM_MARKER_FRACTION * r
            self.vis[COM_TRUE].set_object(mg.Sphere(c), self._material(TRUE_RGB))
            self.vis[COM_HAT].set_object(mg.Sphere(0.75 * c), self._material(EST_RGB))

    def set_camera(
        self, direction: Sequence[float] | None = None, distance: float | None = None
    ) -> None:
        """Point the camera at the scene's centre from ``direction`` (world frame, z up;
        default :attr:`SceneLayout.view_direction`) at ``distance`` [m] (default 2.2 × the
        robot's reach)."""
        lay = self.layout
        d = lay.view_direction if direction is None else np.asarray(direction, dtype=float)
        p = d / np.linalg.norm(d) * (2.2 * lay.reach if distance is None else float(distance))
        # meshcat's camera lives in a y-up frame: world (x, y, z) → (x, z, −y).
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(p[0]), float(p[2]), float(-p[1])]
        )

    def use_run(self, play: Playback) -> None:
        """Take the mass spheres' reference masses from a run (its largest true masses)."""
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
        payloads = self.robot.payloads
        mh = tuple(float(v) for v in (m_hat if m_hat is not None else [math.nan] * len(payloads)))
        mt = tuple(float(v) for v in (m_true if m_true is not None else [p.mass for p in payloads]))
        transforms = self._geometry(self.viz, q)
        if self.ghost_viz is not None and qd is not None and np.all(np.isfinite(qd)):
            transforms.update(self._geometry(self.ghost_viz, qd))
        scales: dict[str, float] = {}
        a2 = self._markers(transforms, scales, mh, mt, theta_hat) if self.markers else math.nan
        return Frame(transforms, scales, float(t), mh, mt, a2)

    def frame_at(self, play: Playback, i: int, t: float | None = None) -> Frame:
        """The frame of sample i of a playback."""
        th = None if play.theta_hat is None else play.theta_hat[i]
        qd = None if play.qd is None else play.qd[i]
        ti = float(play.t[i]) if t is None else t
        return self.frame(play.q[i], qd, play.m_hat[i], play.m_true[i], th, ti)

    def _geometry(self, viz: MeshcatVisualizer, q: np.ndarray) -> dict[str, np.ndarray]:
        model, gm, gd = self.robot.model, viz.visual_model, viz.visual_data
        pin.forwardKinematics(model, viz.data, self.robot.config(np.asarray(q, dtype=float)))
        pin.updateGeometryPlacements(model, viz.data, gm, gd)
        return {
            viz.getViewerNodeName(go, pin.GeometryType.VISUAL): np.array(gd.oMg[i].homogeneous)
            for i, go in enumerate(gm.geometryObjects)
        }

    def _markers(
        self,
        transforms: dict[str, np.ndarray],
        scales: dict[str, float],
        m_hat: tuple[float, ...],
        m_true: tuple[float, ...],
        theta_hat: np.ndarray | None,
    ) -> float:
        """Place the payload markers (module doc); returns â2 [m] (NaN when not shown)."""
        lay, a2 = self.layout, math.nan
        offset = lay.side * lay.side_offset
        for k, p in enumerate(self.robot.payloads):
            oM = self.viz.data.oMi[p.body]
            ring = sphere = np.array(oM.act(payload_point(p))) + offset
            if self.paper is not None and p.name == self.paper.regolith_link:
                lever = body_com(self.robot, p, m_true[k])
                ring = sphere = np.array(oM.act(lever)) + offset
                a2 = math.nan if theta_hat is None else self._a2_hat(theta_hat)
                if math.isfinite(a2):
                    sphere = np.array(oM.act(a2 * self._com_dir(lever))) + offset
                c = COM_MARKER_FRACTION * lay.marker_radius
                transforms[COM_TRUE] = _translation(ring)
                transforms[COM_HAT] = _translation(sphere + c * lay.side)
                scales[COM_TRUE], scales[COM_HAT] = 1.0, 1.0 if math.isfinite(a2) else HIDDEN
            transforms[mass_true_node(p.name)] = _translation(ring)
            transforms[mass_hat_node(p.name)] = _translation(sphere)
            scale = _mass_scale(m_true[k], self.m_ref[k]) if m_true[k] > 0 else HIDDEN
            scales[mass_true_node(p.name)] = scale
            scales[mass_hat_node(p.name)] = _mass_scale(m_hat[k], self.m_ref[k])
        return a2

    def _com_dir(self, lever: np.ndarray) -> np.ndarray:
        """Unit direction of the drum's centre of mass in the drum joint's frame."""
        for v in (lever, np.array(self.robot.model.inertias[2].lever, dtype=float)):
            if np.linalg.norm(v) > 1e-9:
                return v / np.linalg.norm(v)
        return np.array([1.0, 0.0, 0.0])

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
        """One frame every 1/fps of simulated time (``progress(1)`` after each)."""
        self.use_run(play)
        frames = []
        for i, ti in zip(*frame_indices(play.t, fps), strict=True):
            frames.append(self.frame_at(play, int(i), float(ti)))
            if progress is not None:
                progress(1)
        return frames

    def send(self, frame: Frame) -> None:
        """Show one frame in the live viewer."""
        for path, T in frame.transforms.items():
            if path in self._scale or path in frame.scales:
                T = T.copy()
                T[:3, :3] *= self._scale.get(path, 1.0) * frame.scales.get(path, 1.0)
            self.vis[path].set_transform(T)

    def animation(
        self, frames: list[Frame], fps: float, speed: float,
        progress: Callable[[int], None] | None = None,
    ) -> Any:  # fmt: skip
        """A meshcat animation of the frames at ``speed`` × real time (send the first frame
        live before, for the geometry's constant scales)."""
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
