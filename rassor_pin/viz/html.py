"""One self-contained HTML file of a run that plays offline (no server, no network).

meshcat's :class:`meshcat.animation.Animation` and ``static_html()``, plus an overlay with t,
each payload link's m̂ and true mass (and the paper's â2), whose script is ``overlay.js``,
shipped beside this module. Opening ``file.html#t=3.5`` shows the run paused at t = 3.5 s.
"""

from __future__ import annotations

import json
import math
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from ..model.robot import RobotModel
from .playback import playback_of
from .progress import Progress, steps
from .timing import DEFAULT_FPS, check_fps, check_speed

__all__ = ["export_html", "inject_overlay", "overlay_data", "overlay_html"]

_OVERLAY_BOX = """
<div id="rassor-overlay" style="position:absolute;left:8px;bottom:8px;z-index:10;
 font:13px/1.35 monospace;color:#222;background:rgba(255,255,255,0.82);padding:6px 9px;
 border-radius:4px;pointer-events:none;white-space:pre"></div>
"""


@cache
def _overlay_script() -> str:
    """The overlay's JavaScript (package data ``rassor_pin/viz/overlay.js``)."""
    return resources.files(__package__).joinpath("overlay.js").read_text(encoding="utf-8")


def overlay_html(data: dict[str, Any]) -> str:
    """The overlay's box and script, with the run's ``data`` (JSON, no NaN) filled in."""
    script = _overlay_script().replace("__DATA__", json.dumps(data, allow_nan=False))
    return f"{_OVERLAY_BOX}<script>\n{script}</script>\n"


def _num(v: float) -> float | None:
    return round(float(v), 6) if math.isfinite(v) else None


def overlay_data(
    frames: list[Any], fps: float, speed: float, robot: RobotModel, estimator: str
) -> dict[str, Any]:
    """The overlay's data: per frame t [s], each link's m̂ and true mass [kg], â2 [m]."""
    links = [
        {
            "name": link,
            "m": [_num(f.m_hat[k]) for f in frames],
            "m_true": [_num(f.m_true[k]) for f in frames],
        }
        for k, link in enumerate(robot.payload_links)
    ]
    a2 = [_num(f.a2_hat) for f in frames]
    return {
        "robot": robot.name,
        "fps": fps,
        "speed": speed,
        "t": [_num(f.t) for f in frames],
        "links": links,
        "a2": a2 if any(v is not None for v in a2) else None,
        "paper": robot.paper is not None and robot.paper.regolith_link is not None,
        "estimator": estimator,
    }


def inject_overlay(html: str, data: dict[str, Any]) -> str:
    """meshcat's static page with the overlay inserted before its embedded scene (so that
    the overlay sees every drawing command)."""
    data = dict(data, commands=html.count('fetch("data:'))
    overlay = overlay_html(data)
    marker = '<script id="embedded-json"></script>'
    if marker in html:
        return html.replace(marker, overlay + marker, 1)
    return html.replace("</body>", overlay + "</body>", 1)


def export_html(
    run: Any,
    path: str | Path,
    *,
    speed: float = 1.0,
    fps: float = DEFAULT_FPS,
    ghost: bool = True,
    markers: bool = True,
    progress: Progress = None,
) -> Path:
    """Write a run as ONE self-contained HTML file that plays offline (no server, no network).

    The file holds meshcat's viewer, the robot's geometry and the run as a meshcat animation
    (robot at q, ghost at q_d, each payload link's mass sphere and true-mass ring, the
    paper's centres of mass on its arm), with an overlay of t [s] and each link's m̂ and true
    mass [kg]. It plays once on opening; meshcat's "Open Controls" → Animations has
    play/pause/reset and a time scrubber. ``file.html#t=3.5`` (or ``?t=3.5``) opens it paused
    at t = 3.5 s of simulated time. A meshcat server is started for the export and stopped
    before returning.

    Args:
        run: A simulation result, :class:`~rassor_pin.viz.replay.Replay` or playback (a
            robot loaded without geometry shows its URDF's, reloaded).
        path: The HTML file to write (folders are created).
        speed: Playback speed: 1 = real time, 2 = twice as fast.
        fps: Frames per second of simulated time [1/s].
        ghost: Show the desired pose q_d as a translucent ghost.
        markers: Show the payload markers.
        progress: ``True``: a progress bar on stderr (tqdm, with a total); ``None`` (the
            default): one when stderr is a terminal; ``False``: none; or a function called
            with (steps done, total steps).

    Returns:
        The path written.

    Raises:
        ValueError: a bad speed or fps.
    """
    speed, fps = check_speed(speed), check_fps(fps)
    play = playback_of(run)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    from .playback import frame_indices
    from .viewer import Viewer

    n = int(frame_indices(play.t, fps)[0].size)
    with (
        steps(progress, 2 * n + 3, f"html {out.name}") as step,
        Viewer(play.robot, ghost=ghost, markers=markers) as viewer,
    ):
        step(1)
        scene = viewer.scene
        frames = scene.run_frames(play, fps, step)
        scene.send(frames[0])
        anim = scene.animation(frames, fps, speed, step)
        viewer.vis.set_animation(anim, play=True)
        step(1)
        html = viewer.static_html()
        step(1)
    html = inject_overlay(html, overlay_data(frames, fps, speed, play.robot, play.estimator))
    out.write_text(html, encoding="utf-8")
    return out
