"""A live meshcat viewer of a run in a browser (headless: it opens no browser itself).

:meth:`Viewer.play` streams a run against the clock, :meth:`Viewer.show` shows one instant,
:meth:`Viewer.load_animation` hands the whole run to the browser's animation player. A viewer
that starts its own :class:`~rassor_pin.viz.server.MeshcatServer` (the default) stops it in
:meth:`Viewer.close`.
"""

from __future__ import annotations

import contextlib
import io
import math
import subprocess
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..model.robot import RobotModel
from .playback import Playback, frame_indices, playback_of
from .scene import Frame, Scene
from .server import MeshcatServer
from .timing import DEFAULT_FPS, check_speed

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)  # meshcat 0.3.2 imports zmq.eventloop
    import meshcat
    import zmq
    from meshcat.visualizer import ViewerWindow

__all__ = ["REPLY_TIMEOUT_MS", "Viewer"]

REPLY_TIMEOUT_MS = 60_000
"""How long a command may wait for the server's reply before failing [ms]."""


class Viewer:
    """A live meshcat viewer of a robot; a context manager (or call :meth:`close`)::

        with Viewer(result.robot) as viewer:
            print(viewer.url)          # open it in a browser
            viewer.play(result, speed=2.0)

    Args:
        robot: The robot (its URDF's visual geometry, or a stick model when it has none).
        server: A running :class:`MeshcatServer` to use (not stopped by :meth:`close`); by
            default the viewer starts its own.
        zmq_url: Or the zmq URL of a server started elsewhere (``meshcat-server``).
        ghost: Show the desired pose q_d as a translucent ghost.
        markers: Show the payload markers (mass spheres, true-mass rings, centres of mass).

    Attributes:
        vis: The ``meshcat.Visualizer`` (``vis.window.server_proc``: the server process it
            owns, else ``None``).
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
        self._closed = False
        self._q: tuple[np.ndarray, np.ndarray | None] = (robot.neutral(), None)
        self._own_server: MeshcatServer | None = None
        if server is None and zmq_url is None:
            server = self._own_server = MeshcatServer()
        try:
            url = zmq_url if zmq_url is not None else server.zmq_url  # type: ignore[union-attr]
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL
                window = ViewerWindow(zmq_url=url, start_server=False, server_args=[])
            window.zmq_socket.setsockopt(zmq.RCVTIMEO, REPLY_TIMEOUT_MS)  # fail, not hang
            window.server_proc = self.server_process
            self.vis = meshcat.Visualizer(window=window)
            self.scene = Scene(self.vis, robot, ghost=ghost, markers=markers)
            self.show(robot.neutral())
        except BaseException:
            self.close()
            raise

    @property
    def url(self) -> str:
        """The page to open in a browser, e.g. ``http://127.0.0.1:7000/static/``."""
        return str(self.vis.window.web_url)

    @property
    def server_process(self) -> subprocess.Popen[bytes] | None:
        """The meshcat server process this viewer owns, or ``None``."""
        return self._own_server.process if self._own_server is not None else None

    def _send(self, frame: Frame) -> None:
        self.scene.send(frame)
        self._shown = frame

    def show(
        self,
        q: Sequence[float] | np.ndarray,
        qd: Sequence[float] | np.ndarray | None = None,
        m_hat: Sequence[float] | None = None,
        m_true: Sequence[float] | None = None,
        theta_hat: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        """Show one instant: coordinates q and desired qd [rad or m] (ghost hidden inside the
        robot if ``None``), each payload link's m̂ (``None``: spheres hidden) and true mass
        (``None``: the URDF's) [kg], and the paper's θ̂ (9,) for the estimated centre of mass."""
        q = np.asarray(q, dtype=float)
        qd_arr = q if qd is None else np.asarray(qd, dtype=float)
        th = None if theta_hat is None else np.asarray(theta_hat, dtype=float)
        self._send(self.scene.frame(q, qd_arr, m_hat, m_true, th))
        self._q = (q, qd_arr)

    def show_at(self, run: Any, t: float) -> None:
        """Show a run (result, replay or playback) at its last sample at or before t [s]."""
        play = playback_of(run)
        self.scene.use_run(play)
        self._play_sample(play, play.index_at(t))

    def _play_sample(self, play: Playback, i: int, t: float | None = None) -> None:
        self._send(self.scene.frame_at(play, i, t))
        self._q = (play.q[i], None if play.qd is None else play.qd[i])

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
        """Stream a run (result, replay or playback) at ``speed`` × real time between
        ``t_start`` and ``t_end`` [s] (default: all), ``fps`` frames per second of simulated
        time; frames that would be late are skipped, so the playback keeps to ``clock``
        (monotonic [s]; ``sleep`` waits on it). ``progress(t, m̂ per link)`` after each frame.
        Blocks until done; returns the number of frames sent."""
        speed = check_speed(speed)
        play = playback_of(run)
        idx, times = frame_indices(play.t, fps)
        lo = -math.inf if t_start is None else t_start
        hi = math.inf if t_end is None else t_end
        keep = (times >= lo - 1e-12) & (times <= hi + 1e-12)
        idx, times = idx[keep], times[keep]
        if idx.size == 0:
            return 0
        self.scene.use_run(play)
        start, t0, sent = clock(), float(times[0]), 0
        for k, (i, ti) in enumerate(zip(idx, times, strict=True)):
            due, now = start + (ti - t0) / speed, clock()
            if k + 1 < idx.size and now > start + (times[k + 1] - t0) / speed:
                continue  # late: skip to keep real time
            if due > now:
                sleep(due - now)
            self._play_sample(play, int(i), float(ti))
            sent += 1
            if progress is not None:
                progress(float(ti), play.m_hat[i])
        return sent

    def snapshot(self, *, title: str = "", size: float = 5.0) -> Any:
        """A still picture (matplotlib figure) of what the viewer last showed: one that a
        notebook keeps where the live viewer is blank without its server."""
        from .snapshot import snapshot_pose

        (q, qd), m_hat = self._q, np.asarray(self._shown.m_hat, dtype=float)
        m_true = np.asarray(self._shown.m_true, dtype=float)
        return snapshot_pose(self.robot, q, qd, m_hat, self.scene.m_ref, m_true, title=title,
                             size=size)  # fmt: skip

    def load_animation(
        self, run: Any, speed: float = 1.0, *, fps: float = DEFAULT_FPS, play: bool = True
    ) -> None:
        """Hand the whole run to the browser as a meshcat animation at ``speed`` × real time
        (meshcat's "Animations" controls: play, pause, reset, scrubber, time scale); a browser
        that connects later gets it too. ``play``: start playing at once."""
        speed = check_speed(speed)
        frames = self.scene.run_frames(playback_of(run), fps)
        self._send(frames[0])
        self.vis.set_animation(self.scene.animation(frames, fps, speed), play=play)

    def static_html(self) -> str:
        """The scene now (with the animation last loaded) as one self-contained HTML page."""
        return str(self.vis.static_html())

    def jupyter_cell(self, height: int = 400) -> Any:
        """An IPython ``HTML`` object with the live viewer in an iframe (blank without the
        server: :meth:`snapshot` gives a picture that stays)."""
        return self.vis.jupyter_cell(height=height)

    def close(self) -> None:
        """Disconnect and stop the server this viewer started (idempotent)."""
        self._closed = True
        if getattr(self, "vis", None) is not None:
            with contextlib.suppress(Exception):
                self.vis.window.zmq_socket.close(linger=0)
        if self._own_server is not None:
            self._own_server.close()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<Viewer of {self.robot.name} ({'closed' if self.closed else self.url})>"
