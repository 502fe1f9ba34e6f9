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

from ..model.loading import RobotModel
from .html import inject_overlay
from .replay import Playable, mass_series, run_mass
from .scene import DEFAULT_FPS, Scene, check_speed, frame_indices
from .server import MeshcatServer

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
            window.zmq_socket.setsockopt(zmq.RCVTIMEO, REPLY_TIMEOUT_MS)
            window.server_proc = self._own_server.process if self._own_server else None
            self.vis = meshcat.Visualizer(window=window)
            self._scene = Scene(self.vis, robot, ghost=ghost, markers=markers)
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
        m, _ = run_mass(run)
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
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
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
            clock: Wall-clock time [s] (monotonic).
            sleep: Waits this many seconds of ``clock``.

        Returns:
            The number of frames sent.
        """
        speed = check_speed(speed)
        idx, times = frame_indices(run.t, fps)
        lo = -math.inf if t_start is None else t_start
        hi = math.inf if t_end is None else t_end
        keep = (times >= lo - 1e-12) & (times <= hi + 1e-12)
        idx, times = idx[keep], times[keep]
        if idx.size == 0:
            return 0
        m, _ = run_mass(run)
        q, qd, th = (np.asarray(a, dtype=float) for a in (run.q, run.qd, run.theta_hat))
        start = clock()
        t0 = float(times[0])
        sent = 0
        for k, (i, ti) in enumerate(zip(idx, times, strict=True)):
            due = start + (ti - t0) / speed
            now = clock()
            if k + 1 < idx.size and now > start + (times[k + 1] - t0) / speed:
                continue  # late: skip to keep real time
            if due > now:
                sleep(due - now)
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
        speed = check_speed(speed)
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
        speed = check_speed(speed)
        frames, estimator = self._scene.run_frames(run, fps)
        self._scene.send(frames[0])
        self.vis.set_animation(self._scene.animation(frames, fps, speed), play=True)
        html = str(self.vis.static_html())
        return inject_overlay(html, frames, fps, speed, self.robot, estimator)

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
