"""A live meshcat viewer of a run in a browser (headless: it opens no browser itself).

:meth:`Viewer.play` streams a run in real time (or faster/slower), :meth:`Viewer.show` shows
one instant, :meth:`Viewer.load_animation` hands the whole run to the browser as a meshcat
animation. Every :class:`Viewer` that starts its own :class:`~rassor_pin.viz.server.MeshcatServer`
(the default) stops it in :meth:`Viewer.close`.
"""

from __future__ import annotations

import contextlib
import math
import subprocess
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..model.robot import RobotModel
from .playback import Playback, frame_indices, playback_of
from .scene import Scene
from .server import MeshcatServer
from .timing import DEFAULT_FPS, check_speed

with warnings.catch_warnings():
    # meshcat 0.3.2 imports zmq.eventloop.ioloop, which pyzmq deprecates.
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import zmq
    from meshcat.visualizer import ViewerWindow

__all__ = ["REPLY_TIMEOUT_MS", "Viewer"]

REPLY_TIMEOUT_MS = 60_000
"""How long a command may wait for the server's reply before failing [ms]."""


class Viewer:
    """A live meshcat viewer of a robot (headless: it opens no browser itself).

    Use it as a context manager, or call :meth:`close`::

        with Viewer(result.robot) as viewer:
            print(viewer.url)          # open it in a browser
            viewer.play(result, speed=2.0)

    Args:
        robot: The robot (its URDF's visual geometry, or a stick model when it has none).
        server: A running :class:`MeshcatServer` to use (it is not stopped by :meth:`close`);
            by default the viewer starts its own and stops it in :meth:`close`.
        zmq_url: Or the zmq URL of a server started elsewhere (``meshcat-server``).
        ghost: Show the desired pose q_d as a translucent ghost.
        markers: Show the payload markers (mass spheres, true-mass rings, centres of mass).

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
            window.zmq_socket.setsockopt(zmq.RCVTIMEO, REPLY_TIMEOUT_MS)
            window.server_proc = self._own_server.process if self._own_server else None
            self.vis = meshcat.Visualizer(window=window)
            self._scene = Scene(self.vis, robot, ghost=ghost, markers=markers)
            self.show(robot.neutral())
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

    @property
    def scene(self) -> Scene:
        """The scene (its frames and layout)."""
        return self._scene

    # -- showing

    def show(
        self,
        q: Sequence[float] | np.ndarray,
        qd: Sequence[float] | np.ndarray | None = None,
        m_hat: Sequence[float] | None = None,
        m_true: Sequence[float] | None = None,
        theta_hat: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        """Show one instant.

        Args:
            q: Joint coordinates [rad or m], one per joint.
            qd: Desired coordinates (the ghost; hidden inside the robot if ``None``).
            m_hat: Each payload link's estimated mass [kg] (``None``: spheres hidden).
            m_true: Each payload link's true mass [kg] (``None``: the URDF's).
            theta_hat: The paper's θ̂ (9,) for the estimated centre of mass (its arm only).
        """
        q = np.asarray(q, dtype=float)
        qd_arr = q if qd is None else np.asarray(qd, dtype=float)
        th = None if theta_hat is None else np.asarray(theta_hat, dtype=float)
        self._scene.send(self._scene.frame(q, qd_arr, m_hat, m_true, th))
        self._shown: tuple[np.ndarray, np.ndarray | None, np.ndarray | None] = (
            q,
            qd_arr,
            None if m_hat is None else np.asarray(m_hat, dtype=float),
        )

    def show_at(self, run: Any, t: float) -> None:
        """Show a run (result, replay or playback) at time t [s] (the last sample at or
        before t)."""
        play = playback_of(run)
        self._scene.use_run(play)
        i = play.index_at(t)
        th = None if play.theta_hat is None else play.theta_hat[i]
        qd = None if play.qd is None else play.qd[i]
        self.show(play.q[i], qd, play.m_hat[i], play.m_true[i], th)

    def play(
        self,
        run: Any,
        speed: float = 1.0,
        *,
        fps: float = DEFAULT_FPS,
        t_start: float | None = None,
        t_end: float | None = None,
        progress: Callable[[float, np.ndarray], None] | None = None,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> int:
        """Stream a run to the viewer in real time × ``speed`` (blocks until done).

        Frames that would be late are skipped, so the playback keeps to the clock.

        Args:
            run: A simulation result, replay or playback.
            speed: Playback speed: 1 = real time, 2 = twice as fast, 0.5 = half speed.
            fps: Frames per second of simulated time [1/s].
            t_start: First instant [s] (default: the run's start).
            t_end: Last instant [s] (default: the run's end).
            progress: Called with (t [s], m̂ per payload link [kg]) after each frame sent.
            clock: Wall-clock time [s] (monotonic).
            sleep: Waits this many seconds of ``clock``.

        Returns:
            The number of frames sent.
        """
        speed = check_speed(speed)
        play = playback_of(run)
        idx, times = frame_indices(play.t, fps)
        lo = -math.inf if t_start is None else t_start
        hi = math.inf if t_end is None else t_end
        keep = (times >= lo - 1e-12) & (times <= hi + 1e-12)
        idx, times = idx[keep], times[keep]
        if idx.size == 0:
            return 0
        self._scene.use_run(play)
        start, t0, sent = clock(), float(times[0]), 0
        for k, (i, ti) in enumerate(zip(idx, times, strict=True)):
            due = start + (ti - t0) / speed
            now = clock()
            if k + 1 < idx.size and now > start + (times[k + 1] - t0) / speed:
                continue  # late: skip to keep real time
            if due > now:
                sleep(due - now)
            self._send_sample(play, int(i), float(ti))
            sent += 1
            if progress is not None:
                progress(float(ti), play.m_hat[i])
        return sent

    def _send_sample(self, play: Playback, i: int, t: float) -> None:
        th = None if play.theta_hat is None else play.theta_hat[i]
        qd = None if play.qd is None else play.qd[i]
        self._scene.send(self._scene.frame(play.q[i], qd, play.m_hat[i], play.m_true[i], th, t))
        self._shown = (play.q[i], qd, play.m_hat[i])

    def snapshot(self, *, title: str = "", size: float = 5.0) -> Any:
        """A still picture (matplotlib figure) of what the viewer last showed with
        :meth:`show`, :meth:`show_at` or :meth:`play`: a picture that a notebook keeps where
        the live viewer is blank without its server."""
        from .snapshot import snapshot_pose

        q, qd, m_hat = self._shown
        return snapshot_pose(self.robot, q, qd, m_hat, self._scene.m_ref, title=title, size=size)

    def load_animation(
        self, run: Any, speed: float = 1.0, *, fps: float = DEFAULT_FPS, play: bool = True
    ) -> None:
        """Hand the whole run to the browser as a meshcat animation.

        The browser plays it (meshcat's "Animations" controls: play, pause, reset, time
        scrubber, time scale); a browser that connects later gets it too.

        Args:
            run: A simulation result, replay or playback.
            speed: Playback speed (1 = real time).
            fps: Frames per second of simulated time [1/s].
            play: Start playing at once.
        """
        speed = check_speed(speed)
        frames = self._scene.run_frames(playback_of(run), fps)
        self._scene.send(frames[0])
        self.vis.set_animation(self._scene.animation(frames, fps, speed), play=play)

    def set_camera(
        self, direction: Sequence[float] | None = None, distance: float | None = None
    ) -> None:
        """Place the camera looking at the robot's centre.

        Args:
            direction: From the centre towards the camera, world frame (z up).
            distance: From the centre [m] (default 2.2 × the robot's reach).
        """
        self._scene.set_camera(direction, distance)

    def static_html(self) -> str:
        """The scene as it is now, as one self-contained HTML page (with the animation last
        loaded, if any; :func:`rassor_pin.viz.html.export_html` writes a run's page)."""
        return str(self.vis.static_html())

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
