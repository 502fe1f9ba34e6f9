"""Meshcat scenes and animations of a closed-loop run (Pinocchio's ``MeshcatVisualizer``).

A scene shows, from the URDF's visual geometry,

* the robot at the measured pose q(t) (the URDF's own colours),
* the desired pose q_d(t) as a translucent "ghost" (a second copy of the moving links),
* a small sphere at the **true** centre of mass of drum + regolith (from the model), with a
  ring whose radius stands for the true regolith mass m_reg,
* a small sphere at the **estimated** centre of mass, a distance â2 = g·p̂2/Ĝ2 from the drum
  axis along the drum's centre-of-mass line (θ̂ of eq. 26 through the definitions of p2 and
  G2 after eqs 2 and 4), with a translucent sphere whose volume follows m̂_reg(t) of eq. (17):
  it fills the true-mass ring exactly when m̂_reg = m_reg.
  Both are hidden while eq. (17) is not identifiable (p̂2, Ĝ2 not yet converged).

The markers sit in the plane of motion, moved along the joint axis to just outside the
robot's visual geometry on the camera's side, so that the drum cannot hide them.

Three ways to look at a run:

* :class:`Viewer` — a live viewer in a browser: :meth:`Viewer.play` streams a run in real
  time (or faster/slower), :meth:`Viewer.show` shows one instant, :meth:`Viewer.load_animation`
  hands the whole run to the browser as a meshcat animation;
* :func:`export_html` — ONE self-contained HTML file that plays offline (no server, no
  network): meshcat's :class:`meshcat.animation.Animation` + ``static_html()``, plus an
  overlay with t and m̂_reg. Opening ``file.html#t=3.5`` shows the run paused at t = 3.5 s;
* :func:`load_replay` — read back a run that ``rassor-pin simulate --out DIR`` saved.

Server processes: every :class:`Viewer` that starts its own meshcat server (the default)
terminates it in :meth:`Viewer.close` (also on ``with`` exit, on garbage collection and at
interpreter exit). The server is also told by the kernel to exit when the thread that
started it ends (Linux ``PR_SET_PDEATHSIG``), so a killed Python leaves no orphan either;
start viewers from a thread that lives as long as they do (e.g. the main thread).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import subprocess
import sys
import threading
import time
import warnings
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from ..estimation import payload
from ..model.loading import KnownConstants, RobotModel, load_model
from ..params import THETA_NAMES

with warnings.catch_warnings():
    # meshcat 0.3.2 imports zmq.eventloop.ioloop, which pyzmq deprecates.
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.animation
    import meshcat.geometry as mg
    import zmq
    from meshcat.visualizer import ViewerWindow
    from pinocchio.visualize import MeshcatVisualizer

__all__ = [
    "DEFAULT_FPS",
    "MeshcatServer",
    "Playable",
    "Replay",
    "Viewer",
    "export_html",
    "load_replay",
]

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
_SERVER_START_TIMEOUT = 20.0
_REPLY_TIMEOUT_MS = 60_000


# --- what can be shown ----------------------------------------------------------------------


class Playable(Protocol):
    """A run that can be shown: a :class:`~rassor_pin.sim.simulation.SimulationResult` or a
    :class:`Replay`.

    Attributes:
        t: Sample times [s], shape (n,).
        q: Joint angles (paper convention) [rad], shape (n, 2).
        qd: Desired joint angles [rad], shape (n, 2).
        theta_hat: θ̂(t), shape (n, 9).
        robot: The robot (with visual geometry, or its URDF to load it from).
    """

    @property
    def t(self) -> np.ndarray: ...
    @property
    def q(self) -> np.ndarray: ...
    @property
    def qd(self) -> np.ndarray: ...
    @property
    def theta_hat(self) -> np.ndarray: ...
    @property
    def robot(self) -> RobotModel: ...


@dataclass(frozen=True, eq=False)
class Replay:
    """A saved run read back by :func:`load_replay`.

    Attributes:
        t: Sample times [s], shape (n,).
        q: Joint angles [rad], shape (n, 2).
        qd: Desired joint angles [rad], shape (n, 2).
        theta_hat: θ̂(t), shape (n, 9) (NaN columns where the file has none).
        m_reg_hat: m̂_reg(t) [kg], shape (n,), NaN where not identifiable: the file's
            ``m_reg_hat_kg`` column, else the default estimator on θ̂(t).
        robot: The robot, loaded with visual geometry from the run's URDF and gravity.
        directory: The folder the run was read from.
        estimator: Name of the mass estimator behind ``m_reg_hat``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    theta_hat: np.ndarray
    m_reg_hat: np.ndarray
    robot: RobotModel
    directory: Path
    estimator: str = "saved"

    @property
    def duration(self) -> float:
        """Time span of the run [s]."""
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0


def load_replay(directory: str | Path) -> Replay:
    """Read a run saved by ``rassor-pin simulate --out DIR``.

    Reads ``DIR/summary.json`` (keys ``"urdf"``: path or null, ``"gravity_m_s2"``,
    ``"q_offset_rad"``) and ``DIR/timeseries.csv`` (columns ``t_s``, ``q1_rad``, ``q2_rad``,
    ``qd1_rad``, ``qd2_rad``, ``theta_hat_<name>`` or ``theta_hat_<name>_<unit>`` for each θ
    name, and ``m_reg_hat_kg``; other columns are ignored; empty cells or ``nan`` are NaN).
    A relative URDF path is looked up relative to DIR first, then to the working folder;
    ``"urdf": null`` means ``DIR/robot.urdf`` if it exists, else the shipped RASSOR URDF.

    Args:
        directory: The run's folder.

    Returns:
        The run, with its robot loaded with visual geometry.

    Raises:
        FileNotFoundError: DIR, its summary.json or its timeseries.csv is missing.
        ValueError: a required column is missing or the file has no rows.
    """
    folder = Path(directory)
    summary_path = folder / "summary.json"
    series_path = folder / "timeseries.csv"
    for path in (summary_path, series_path):
        if not path.is_file():
            raise FileNotFoundError(
                f"{path} not found: give the folder written by `rassor-pin simulate --out DIR`"
            )
    summary = json.loads(summary_path.read_text(encoding="utf-8"))
    urdf = summary.get("urdf")
    urdf_file: Path | None = None
    if urdf:
        candidate = Path(urdf)
        if not candidate.is_absolute() and (folder / candidate).is_file():
            candidate = folder / candidate
        urdf_file = candidate
    elif (folder / "robot.urdf").is_file():
        urdf_file = folder / "robot.urdf"
    gravity = summary.get("gravity_m_s2")
    q_offset = summary.get("q_offset_rad") or (0.0, 0.0)
    robot = load_model(
        urdf_file,
        1.65 if gravity is None else float(gravity),
        q_offset=tuple(float(v) for v in q_offset),
        with_geometry=True,
    )
    columns = _read_csv_columns(series_path)
    required = ["t_s", "q1_rad", "q2_rad", "qd1_rad", "qd2_rad"]
    missing = [c for c in required if c not in columns]
    if missing:
        raise ValueError(f"{series_path}: missing column(s) {missing}; found {list(columns)}")
    t = columns["t_s"]
    if t.size == 0:
        raise ValueError(f"{series_path} has no rows")
    nan = np.full(t.size, np.nan)

    def theta_column(name: str) -> np.ndarray:
        exact = f"theta_hat_{name}"
        for col, values in columns.items():
            if col == exact or col.startswith(exact + "_"):
                return values
        return nan

    theta_hat = np.column_stack([theta_column(n) for n in THETA_NAMES])
    if "m_reg_hat_kg" in columns:
        m_hat = columns["m_reg_hat_kg"]
        estimator = str(summary.get("default_estimator") or "saved")
    else:
        m_hat, estimator = mass_series(theta_hat, robot.constants)
    return Replay(
        t=t,
        q=np.column_stack([columns["q1_rad"], columns["q2_rad"]]),
        qd=np.column_stack([columns["qd1_rad"], columns["qd2_rad"]]),
        theta_hat=theta_hat,
        m_reg_hat=m_hat,
        robot=robot,
        directory=folder,
        estimator=estimator,
    )


def _read_csv_columns(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path} is empty") from None
        rows = [row for row in reader if row]

    def num(cell: str) -> float:
        cell = cell.strip()
        if not cell:
            return math.nan
        try:
            return float(cell)
        except ValueError:
            return math.nan

    data = np.array([[num(c) for c in row] for row in rows], dtype=float).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def mass_series(
    theta_hat: np.ndarray, constants: KnownConstants, estimator: str | None = None
) -> tuple[np.ndarray, str]:
    """m̂_reg(t) [kg] along θ̂(t) (shape (n, 9)) and the estimator's name.

    The estimator is ``rassor_pin.estimation.payload.DEFAULT_ESTIMATOR`` (what ``simulate`` reports) by
    default; eq. (17) where the payload module offers no series of it.
    """
    th = np.asarray(theta_hat, dtype=float)
    name = estimator or str(getattr(payload, "DEFAULT_ESTIMATOR", "eq17"))
    series = getattr(payload, "series", None)
    if series is not None:
        try:
            return np.asarray(series(name, th, constants), dtype=float), name
        except (KeyError, ValueError):
            if estimator is not None:
                raise
    return payload.eq17_series(th, constants), "eq17"


def _run_mass(run: Playable) -> tuple[np.ndarray, str]:
    m = getattr(run, "m_reg_hat", None)
    if m is not None:
        return np.asarray(m, dtype=float), str(getattr(run, "estimator", "saved"))
    return mass_series(np.asarray(run.theta_hat, dtype=float), run.robot.constants)


def _a2_hat(theta_hat: np.ndarray, robot: RobotModel) -> float:
    """â2 = g p̂2 / Ĝ2 [m] (definitions of p2 and G2 in §II); NaN while not physical
    (p̂2, Ĝ2 <= 0, or â2 outside the bounds of eq. 17's identifiability check)."""
    p2, G2 = float(theta_hat[1]), float(theta_hat[4])
    if not (math.isfinite(p2) and math.isfinite(G2)) or p2 <= 0 or G2 <= 0:
        return math.nan
    a2 = robot.constants.g * p2 / G2
    a1 = robot.constants.a1
    lo = getattr(payload, "A2_MIN_FRACTION", 1e-3) * a1
    hi = getattr(payload, "A2_MAX_FRACTION", 10.0) * a1
    return a2 if lo <= a2 <= hi else math.nan


def _frame_indices(t: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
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


def _check_speed(speed: float) -> float:
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed = {speed!r} must be a positive factor (1 = real time)")
    return float(speed)


# --- the meshcat server ---------------------------------------------------------------------

_LAUNCHER = """
import ctypes, os, runpy, signal, sys
parent = int(sys.argv[1])
try:
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
except Exception:
    pass
if os.getppid() != parent:
    sys.exit(0)
sys.argv = ["meshcat-server"]
runpy.run_module("meshcat.servers.zmqserver", run_name="__main__")
"""


def _stop_process(proc: subprocess.Popen[bytes] | None, timeout: float = 5.0) -> None:
    if proc is None or proc.poll() is not None:
        if proc is not None:
            with contextlib.suppress(Exception):
                proc.wait(timeout=0)
        return
    with contextlib.suppress(ProcessLookupError):
        proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
        proc.wait(timeout=timeout)


class MeshcatServer:
    """A meshcat zmq + web server in a child process, stopped by :meth:`close`.

    The server (meshcat's ``meshcat.servers.zmqserver``) listens on 127.0.0.1 only: zmq on
    the first free port from 6000, the browser page on the first free port from 7000.

    Attributes:
        process: The server's process.
        zmq_url: Where clients send commands, e.g. ``tcp://127.0.0.1:6000``.
        web_url: The page to open in a browser, e.g. ``http://127.0.0.1:7000/static/``.

    Raises:
        RuntimeError: the server did not start within 20 s.
    """

    def __init__(self) -> None:
        env = dict(os.environ)
        site = os.path.dirname(os.path.dirname(os.path.abspath(meshcat.__file__)))
        env["PYTHONPATH"] = os.pathsep.join(p for p in (site, env.get("PYTHONPATH")) if p)
        env["PYTHONWARNINGS"] = "ignore::DeprecationWarning"
        self.process: subprocess.Popen[bytes] = subprocess.Popen(
            [sys.executable, "-u", "-c", _LAUNCHER, str(os.getpid())],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,  # Ctrl-C in a terminal reaches us, not the server
        )
        self._finalizer = weakref.finalize(self, _stop_process, self.process)
        try:
            self.zmq_url, self.web_url = self._read_urls()
        except BaseException:
            self.close()
            raise
        # Keep reading the server's stdout so that it can never block on a full pipe.
        self._drain = threading.Thread(target=self._drain_stdout, daemon=True)
        self._drain.start()

    def _read_urls(self) -> tuple[str, str]:
        assert self.process.stdout is not None
        found: dict[str, str] = {}
        deadline = time.monotonic() + _SERVER_START_TIMEOUT
        result: list[bytes] = []

        def read_lines() -> None:
            assert self.process.stdout is not None
            while len(found) < 2:
                line = self.process.stdout.readline()
                if not line:
                    return
                result.append(line)
                text = line.decode("utf-8", "replace").strip()
                for key in ("zmq_url", "web_url"):
                    if text.startswith(key + "="):
                        found[key] = text.split("=", 1)[1]

        reader = threading.Thread(target=read_lines, daemon=True)
        reader.start()
        reader.join(max(0.0, deadline - time.monotonic()))
        if len(found) < 2:
            code = self.process.poll()
            raise RuntimeError(
                "the meshcat server did not start "
                + (f"(exit status {code})" if code is not None else "within 20 s")
                + "; check that `python -m meshcat.servers.zmqserver` runs"
            )
        return found["zmq_url"], found["web_url"]

    def _drain_stdout(self) -> None:
        stream = self.process.stdout
        if stream is None:
            return
        with contextlib.suppress(Exception):
            while stream.readline():
                pass

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self.process.poll() is None

    def close(self) -> None:
        """Terminate the server process and wait for it (idempotent)."""
        self._finalizer()
        if self.process.stdout is not None:
            with contextlib.suppress(Exception):
                self.process.stdout.close()

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "running" if self.running else "stopped"
        return f"<MeshcatServer pid={self.process.pid} {self.web_url} ({state})>"


# --- scene geometry -------------------------------------------------------------------------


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
    # Extent of the visual geometry along the side direction and around joint 1's axis.
    side_extent = 0.0
    reach = a1
    vm = robot.visual_model
    if vm is not None:
        vdata = pin.GeometryData(vm)
        pin.updateGeometryPlacements(model, data, vm, vdata)
        for i, go in enumerate(vm.geometryObjects):
            M = vdata.oMg[i]
            corners = _geometry_corners(go) @ np.array(M.rotation).T + np.array(M.translation)
            rel = corners - pivot
            side_extent = max(side_extent, float(np.max(rel @ side)))
            if go.parentJoint > 0:
                radial = rel - np.outer(rel @ axis, axis)
                reach = max(reach, float(np.max(np.linalg.norm(radial, axis=1))))
    return _SceneGeometry(
        pivot=pivot,
        axis=axis,
        arm=arm,
        side=side,
        side_offset=side_extent + MARKER_CLEARANCE + MASS_SPHERE_RADIUS,
        reach=max(reach, 0.05),
        com_dir=com_dir,
        com_lever=lever,
    )


def _moving_visuals(gm: pin.GeometryModel) -> pin.GeometryModel:
    """A copy of a geometry model without the objects fixed to the world (for the ghost)."""
    out = pin.GeometryModel()
    for go in gm.geometryObjects:
        if go.parentJoint > 0:
            out.addGeometryObject(go.copy() if hasattr(go, "copy") else go)
    return out


@dataclass(frozen=True)
class _Frame:
    """Everything that changes in the scene at one instant."""

    transforms: dict[str, np.ndarray]  # node path → 4×4 (without scale)
    scales: dict[str, float]  # node path → uniform scale (_HIDDEN: not shown)
    mass_hat_scale: float  # scale of the m̂_reg sphere (1 = reference mass)
    estimate_visible: bool  # the estimated markers are shown
    t: float
    m_reg_hat: float
    a2_hat: float


class _Scene:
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
              m_reg_hat: float, t: float = 0.0) -> _Frame:  # fmt: skip
        """The scene at joint angles q, desired qd [rad], estimate θ̂ and m̂_reg [kg]."""
        robot, geo = self.robot, self.geo
        model = robot.model
        transforms: dict[str, np.ndarray] = {}
        data = self.viz.data
        pin.forwardKinematics(model, data, robot.to_pinocchio(q))
        transforms.update(self._geometry_transforms(self.viz, data))
        oM2 = data.oMi[2]
        if self.ghost_viz is not None and qd is not None and np.all(np.isfinite(qd)):
            gdata = self.ghost_viz.data
            pin.forwardKinematics(model, gdata, robot.to_pinocchio(qd))
            transforms.update(self._geometry_transforms(self.ghost_viz, gdata, GHOST_SHRINK))
        a2_hat = math.nan
        com_visible = mass_visible = False
        scale = _HIDDEN
        scales: dict[str, float] = {}
        if self.markers:
            offset = geo.side * geo.side_offset
            p_true = np.array(oM2.act(geo.com_lever)) + offset
            transforms[_COM_TRUE] = _translation(p_true)
            transforms[_MASS_TRUE] = _translation(p_true)
            if theta_hat is not None:
                a2_hat = _a2_hat(theta_hat, robot)
            com_visible = math.isfinite(a2_hat)
            p_hat = np.array(oM2.act(a2_hat * geo.com_dir)) + offset if com_visible else p_true
            mass_visible = math.isfinite(m_reg_hat)
            if mass_visible:
                scale = max(max(m_reg_hat, 0.0) / self.m_ref, 0.0) ** (1.0 / 3.0)
                scale = max(scale, 1e-3)
            # the estimated marker a little nearer the camera, so both show when they coincide
            transforms[_COM_HAT] = _translation(p_hat + MARKER_RADIUS * geo.side)
            transforms[_MASS_HAT] = _translation(p_hat)
            scales[_COM_HAT] = 1.0 if com_visible else _HIDDEN
            scales[_MASS_HAT] = scale if mass_visible else _HIDDEN
        visible = com_visible
        return _Frame(transforms, scales, scale, visible, float(t), float(m_reg_hat), a2_hat)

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

    def run_frames(self, run: Playable, fps: float) -> tuple[list[_Frame], str]:
        """One frame every 1/fps of simulated time, and the mass estimator's name."""
        idx, times = _frame_indices(run.t, fps)
        m_hat, estimator = _run_mass(run)
        q = np.asarray(run.q, dtype=float)
        qd = np.asarray(run.qd, dtype=float)
        th = np.asarray(run.theta_hat, dtype=float)
        frames = [self.frame(q[i], qd[i], th[i], float(m_hat[i]), float(ti))
                  for i, ti in zip(idx, times, strict=True)]  # fmt: skip
        return frames, estimator

    # -- sending

    def send(self, frame: _Frame) -> None:
        """Show one frame in the live viewer."""
        vis = self.vis
        for path, T in frame.transforms.items():
            if path in frame.scales:
                T = T.copy()
                T[:3, :3] *= frame.scales[path]
            vis[path].set_transform(T)

    def animation(self, frames: list[_Frame], fps: float, speed: float) -> Any:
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


# --- the live viewer ------------------------------------------------------------------------


class Viewer:
    """A live meshcat viewer of the robot (headless: it opens no browser itself).

    Use it as a context manager, or call :meth:`close`::

        with Viewer(result.robot) as viewer:
            print(viewer.url)          # open it in a browser
            viewer.play(result, speed=2.0)

    Args:
        robot: The robot, loaded with visual geometry (``load_model(with_geometry=True)``).
        server: A running :class:`MeshcatServer` to use (it is not stopped by :meth:`close`);
            by default the viewer starts its own and stops it in :meth:`close`.
        zmq_url: Or the zmq URL of a server started elsewhere (``meshcat-server``).
        ghost: Show the desired pose q_d as a translucent ghost.
        markers: Show the true and estimated centres of mass and the mass spheres.

    Attributes:
        vis: The ``meshcat.Visualizer``; ``vis.window.server_proc`` is the server process
            (``None`` for a server that the viewer does not own).
        robot: The robot shown.
    """

    def __init__(
        self,
        robot: RobotModel,
        *,
        server: MeshcatServer | None = None,
        zmq_url: str | None = None,
        ghost: bool = True,
        markers: bool = True,
    ) -> None:
        self.robot = robot
        self._own_server: MeshcatServer | None = None
        if server is None and zmq_url is None:
            server = self._own_server = MeshcatServer()
        try:
            url = zmq_url if zmq_url is not None else server.zmq_url  # type: ignore[union-attr]
            with contextlib.redirect_stdout(_NullWriter()):  # meshcat prints the URL
                window = ViewerWindow(zmq_url=url, start_server=False, server_args=[])
            # Fail instead of hanging for ever if the server goes away.
            window.zmq_socket.setsockopt(zmq.RCVTIMEO, _REPLY_TIMEOUT_MS)
            window.server_proc = self._own_server.process if self._own_server else None
            self.vis = meshcat.Visualizer(window=window)
            self._scene = _Scene(self.vis, robot, ghost=ghost, markers=markers)
            self.show(np.zeros(2))
        except BaseException:
            self.close()
            raise
        self._closed = False

    # -- properties

    @property
    def url(self) -> str:
        """The page to open in a browser, e.g. ``http://127.0.0.1:7000/static/``."""
        return str(self.vis.window.web_url)

    @property
    def server_process(self) -> subprocess.Popen[bytes] | None:
        """The meshcat server process this viewer owns, or ``None``."""
        return self._own_server.process if self._own_server is not None else None

    # -- showing

    def show(
        self,
        q: Sequence[float] | np.ndarray,
        qd: Sequence[float] | np.ndarray | None = None,
        theta_hat: Sequence[float] | np.ndarray | None = None,
        m_reg_hat: float | None = None,
    ) -> None:
        """Show one instant.

        Args:
            q: Joint angles (paper convention) [rad].
            qd: Desired joint angles [rad] (the ghost; hidden behind the robot if ``None``).
            theta_hat: θ̂, shape (9,), for the estimated centre of mass; ``None`` hides it.
            m_reg_hat: m̂_reg [kg]; by default the default estimator on ``theta_hat``.
        """
        q = np.asarray(q, dtype=float)
        qd_arr = q if qd is None else np.asarray(qd, dtype=float)
        th = None if theta_hat is None else np.asarray(theta_hat, dtype=float)
        if m_reg_hat is None:
            m = (
                math.nan
                if th is None
                else float(mass_series(th[None, :], self.robot.constants)[0][0])
            )
        else:
            m = float(m_reg_hat)
        frame = self._scene.frame(q, qd_arr, th, m)
        self._scene.send(frame)

    def show_at(self, run: Playable, t: float) -> None:
        """Show a run at time t [s] (the last sample at or before t)."""
        ts = np.asarray(run.t, dtype=float)
        i = int(np.clip(np.searchsorted(ts, t + 1e-12, side="right") - 1, 0, ts.size - 1))
        m, _ = _run_mass(run)
        self.show(run.q[i], run.qd[i], run.theta_hat[i], float(m[i]))

    def play(
        self,
        run: Playable,
        speed: float = 1.0,
        *,
        fps: float = DEFAULT_FPS,
        t_start: float | None = None,
        t_end: float | None = None,
        progress: Callable[[float, float], None] | None = None,
    ) -> int:
        """Stream a run to the viewer in real time × ``speed`` (blocks until done).

        Frames that would be late are skipped, so the playback keeps to the clock.

        Args:
            run: A simulation result or replay.
            speed: Playback speed: 1 = real time, 2 = twice as fast, 0.5 = half speed.
            fps: Frames per second of simulated time [1/s].
            t_start: First instant [s] (default: the run's start).
            t_end: Last instant [s] (default: the run's end).
            progress: Called with (t [s], m̂_reg [kg]) after each frame sent.

        Returns:
            The number of frames sent.
        """
        speed = _check_speed(speed)
        idx, times = _frame_indices(run.t, fps)
        lo = -math.inf if t_start is None else t_start
        hi = math.inf if t_end is None else t_end
        keep = (times >= lo - 1e-12) & (times <= hi + 1e-12)
        idx, times = idx[keep], times[keep]
        if idx.size == 0:
            return 0
        m, _ = _run_mass(run)
        q, qd, th = (np.asarray(a, dtype=float) for a in (run.q, run.qd, run.theta_hat))
        start = time.perf_counter()
        t0 = float(times[0])
        sent = 0
        for k, (i, ti) in enumerate(zip(idx, times, strict=True)):
            due = start + (ti - t0) / speed
            now = time.perf_counter()
            if k + 1 < idx.size and now > start + (times[k + 1] - t0) / speed:
                continue  # late: skip to keep real time
            if due > now:
                time.sleep(due - now)
            frame = self._scene.frame(q[i], qd[i], th[i], float(m[i]), float(ti))
            self._scene.send(frame)
            sent += 1
            if progress is not None:
                progress(float(ti), float(m[i]))
        return sent

    def load_animation(
        self, run: Playable, speed: float = 1.0, *, fps: float = DEFAULT_FPS, play: bool = True
    ) -> None:
        """Hand the whole run to the browser as a meshcat animation.

        The browser plays it (meshcat's "Animations" controls: play, pause, reset, time
        scrubber, time scale); a browser that connects later gets it too.

        Args:
            run: A simulation result or replay.
            speed: Playback speed (1 = real time).
            fps: Frames per second of simulated time [1/s].
            play: Start playing at once.
        """
        speed = _check_speed(speed)
        frames, _ = self._scene.run_frames(run, fps)
        self._scene.send(frames[0])
        self.vis.set_animation(self._scene.animation(frames, fps, speed), play=play)

    def set_camera(
        self, direction: Sequence[float] | None = None, distance: float | None = None
    ) -> None:
        """Place the camera looking at the arm's pivot.

        Args:
            direction: From the pivot towards the camera, world frame (z up).
            distance: From the pivot [m] (default 2.2 × the robot's reach).
        """
        self._scene.set_camera(direction, distance)

    def static_html(self, run: Playable | None = None, speed: float = 1.0,
                    fps: float = DEFAULT_FPS) -> str:  # fmt: skip
        """The scene as one self-contained HTML page (with the run's animation, if given).

        Args:
            run: Also animate this run (see :meth:`load_animation`), with the overlay of
                t and m̂_reg and ``#t=SECONDS`` seeking.
            speed: Playback speed (1 = real time).
            fps: Frames per second of simulated time [1/s].
        """
        if run is None:
            return str(self.vis.static_html())
        speed = _check_speed(speed)
        frames, estimator = self._scene.run_frames(run, fps)
        self._scene.send(frames[0])
        self.vis.set_animation(self._scene.animation(frames, fps, speed), play=True)
        html = str(self.vis.static_html())
        return _inject_overlay(html, frames, fps, speed, self.robot, estimator)

    def jupyter_cell(self, height: int = 400) -> Any:
        """An IPython ``HTML`` object with the live viewer in an iframe (last line of a cell)."""
        return self.vis.jupyter_cell(height=height)

    # -- closing

    def close(self) -> None:
        """Disconnect and stop the server this viewer started (idempotent)."""
        self._closed = True
        vis = getattr(self, "vis", None)
        if vis is not None:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        if self._own_server is not None:
            self._own_server.close()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return getattr(self, "_closed", True)

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else self.url
        return f"<Viewer of {self.robot.name} ({state})>"


class _NullWriter:
    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


# --- static HTML ----------------------------------------------------------------------------

_OVERLAY = """
<div id="rassor-overlay" style="position:absolute;left:8px;bottom:8px;z-index:10;
 font:13px/1.35 monospace;color:#222;background:rgba(255,255,255,0.82);padding:6px 9px;
 border-radius:4px;pointer-events:none;white-space:pre"></div>
<script>
(function () {
  var D = __DATA__;
  var box = document.getElementById("rassor-overlay");
  function fmt(v, d) { return (v === null || !isFinite(v)) ? "  n/a" : v.toFixed(d); }
  function simTime() {
    var a = viewer.animator;
    return a ? a.time * D.speed : 0;
  }
  function draw() {
    var t = simTime();
    var k = Math.max(0, Math.min(D.t.length - 1, Math.round((t - D.t[0]) * D.fps)));
    box.textContent =
      "RASSOR ICL run  (" + D.speed + "x real time)\\n" +
      "t        = " + fmt(D.t[k], 2) + " s\\n" +
      "m_reg^   = " + fmt(D.m[k], 3) + " kg   (" + D.estimator + "; true " +
        fmt(D.m_true, 3) + " kg)\\n" +
      "a2^      = " + fmt(D.a2[k], 4) + " m    (true " + fmt(D.a2_true, 4) + " m)\\n" +
      "\\u25cf yellow: true CoM, ring: true m_reg\\n" +
      "\\u25cf magenta: estimated CoM, sphere: m_reg^\\n" +
      "\\u25a0 green ghost: desired pose q_d";
    requestAnimationFrame(draw);
  }
  function requested() {
    var s = (location.hash || "").replace(/^#/, "") + "&" +
      (location.search || "").replace(/^\\?/, "");
    var m = /(?:^|&)t=([0-9.eE+-]+)/.exec(s);
    return m ? parseFloat(m[1]) : null;
  }
  // The page's drawing commands resolve asynchronously, the animation first (meshcat emits
  // the scene root first), and the animation may run meanwhile. Once every command has
  // been handled, restart the animation from frame 0 (or seek): three.js's mixer writes a
  // property only when its value changes between two updates, so each seek goes through
  // frame 0 (which the scene's own commands also show) to put every property in place.
  var pending = D.commands;
  var ready = false;
  var queued = null;
  function seek(t) {
    if (!ready) { queued = t; return; }
    var a = viewer.animator;
    var tau = Math.max(0, (t - D.t[0]) / D.speed);
    a.pause();
    a.reset();
    a.seek(tau);
    a.display_progress(tau);
  }
  function loaded() {
    if (ready) return;
    ready = true;
    if (queued !== null) {
      seek(queued);
    } else if (viewer.animator.actions.length > 0) {
      viewer.animator.reset();
      viewer.animator.play();
    }
  }
  var handle = viewer.handle_command_bytearray.bind(viewer);
  viewer.handle_command_bytearray = function (bytes) {
    try { return handle(bytes); } finally { if (--pending <= 0) loaded(); }
  };
  setTimeout(loaded, 5000);  // never wait for ever
  var t0 = requested();
  if (t0 !== null) { seek(t0); }
  window.addEventListener("hashchange", function () {
    var t = requested();
    if (t !== null) seek(t);
  });
  window.rassorSeek = seek;
  draw();
})();
</script>
"""


def _inject_overlay(html: str, frames: list[_Frame], fps: float, speed: float,
                    robot: RobotModel, estimator: str) -> str:  # fmt: skip
    def num(v: float) -> float | None:
        return round(float(v), 6) if math.isfinite(v) else None

    a2_true = float(np.linalg.norm(robot.model.inertias[2].lever))
    data = {
        "fps": fps,
        "speed": speed,
        "t": [num(f.t) for f in frames],
        "m": [num(f.m_reg_hat) for f in frames],
        "a2": [num(f.a2_hat) for f in frames],
        "m_true": robot.m_reg,
        "estimator": estimator,
        "a2_true": a2_true,
        "commands": html.count('fetch("data:'),
    }
    overlay = _OVERLAY.replace("__DATA__", json.dumps(data, allow_nan=False))
    marker = '<script id="embedded-json"></script>'
    if marker in html:
        return html.replace(marker, overlay + marker, 1)
    return html.replace("</body>", overlay + "</body>", 1)


def export_html(
    result: Playable,
    path: str | Path,
    *,
    speed: float = 1.0,
    fps: float = DEFAULT_FPS,
    ghost: bool = True,
    markers: bool = True,
) -> Path:
    """Write a run as ONE self-contained HTML file that plays offline (no server, no network).

    The file holds meshcat's viewer, the robot's geometry and the run as a meshcat animation
    (robot at q, ghost at q_d, true and estimated centres of mass, m̂_reg sphere), with an
    overlay of t [s], m̂_reg [kg] and â2 [m]. It plays once on opening; meshcat's "Open
    Controls" → Animations has play/pause/reset and a time scrubber. ``file.html#t=3.5``
    (or ``?t=3.5``) opens it paused at t = 3.5 s of simulated time.

    A meshcat server is started for the export and stopped before returning.

    Args:
        result: A simulation result or :class:`Replay` (its robot needs visual geometry;
            a robot loaded without it is reloaded from its URDF).
        path: The HTML file to write (folders are created).
        speed: Playback speed: 1 = real time, 2 = twice as fast.
        fps: Frames per second of simulated time [1/s].
        ghost: Show the desired pose q_d as a translucent ghost.
        markers: Show the centre-of-mass markers and the mass spheres.

    Returns:
        The path written.
    """
    speed = _check_speed(speed)
    robot = _with_geometry(result.robot)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with Viewer(robot, ghost=ghost, markers=markers) as viewer:
        html = viewer.static_html(result, speed=speed, fps=fps)
    out.write_text(html, encoding="utf-8")
    return out


def _with_geometry(robot: RobotModel) -> RobotModel:
    """The robot itself if it has visual geometry, else reloaded from its URDF with it."""
    if robot.visual_model is not None:
        return robot
    kwargs: dict[str, Any] = {"q_offset": tuple(robot.q_offset), "with_geometry": True}
    if robot.urdf_path is not None:
        reloaded = load_model(robot.urdf_path, robot.gravity, **kwargs)
    else:
        reloaded = load_model(None, robot.gravity, urdf_string=robot.urdf_text, **kwargs)
    if robot.regolith_link is not None and abs(reloaded.m_reg - robot.m_reg) > 1e-12:
        reloaded = reloaded.with_regolith_mass(robot.m_reg)
    return reloaded
