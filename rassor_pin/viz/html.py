"""One self-contained HTML file of a run that plays offline (no server, no network).

meshcat's :class:`meshcat.animation.Animation` and ``static_html()``, plus an overlay with t,
each payload link's m̂ and true mass (and the paper's â2), whose script is ``overlay.js``
beside this module. Opening ``file.html#t=3.5`` shows the run paused at t = 3.5 s.
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

from ..model.robot import RobotModel
from .playback import frame_indices, playback_of
from .timing import DEFAULT_FPS, Progress, check_fps, check_speed, steps

__all__ = ["export_html", "inject_overlay", "overlay_data"]

_OVERLAY_BOX = """
<div id="rassor-overlay" style="position:absolute;left:8px;bottom:8px;z-index:10;
 font:13px/1.35 monospace;color:#222;background:rgba(255,255,255,0.82);padding:6px 9px;
 border-radius:4px;pointer-events:none;white-space:pre"></div>
"""


def _num(v: float) -> float | None:
    return round(float(v), 6) if math.isfinite(v) else None


def overlay_data(
    frames: list[Any], fps: float, speed: float, robot: RobotModel, estimator: str
) -> dict[str, Any]:
    """The overlay's data: per frame t [s], each link's m̂ and true mass [kg], â2 [m]."""
    links = [
        {"name": link, "m": [_num(f.m_hat[k]) for f in frames],
         "m_true": [_num(f.m_true[k]) for f in frames]}
        for k, link in enumerate(robot.payload_links)
    ]  # fmt: skip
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
    """meshcat's static page with the overlay's box and script (the run's ``data`` as JSON)
    inserted before its embedded scene, so that the overlay sees every drawing command."""
    script = resources.files(__package__).joinpath("overlay.js").read_text(encoding="utf-8")
    data = dict(data, commands=html.count('fetch("data:'))
    script = script.replace("__DATA__", json.dumps(data, allow_nan=False))
    overlay = f"{_OVERLAY_BOX}<script>\n{script}</script>\n"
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
    """Write a run (result, :class:`~rassor_pin.viz.replay.Replay` or playback) as ONE
    self-contained HTML file at ``path`` (folders created) that plays offline; returns it.

    The file holds meshcat's viewer, the robot's geometry (reloaded if the robot was loaded
    without) and the run as an animation at ``speed`` × real time, ``fps`` frames per second
    of simulated time (robot, ``ghost`` at q_d, the payload ``markers``), with an overlay of t
    [s] and each link's m̂ and true mass [kg]. It plays once on opening; meshcat's "Open
    Controls" → Animations has play/pause/reset and a scrubber; ``file.html#t=3.5`` (or
    ``?t=3.5``) opens it paused at t = 3.5 s. A meshcat server runs for the export only.
    ``progress``: see :mod:`rassor_pin.viz.timing`. ValueError: a bad speed or fps.
    """
    from .viewer import Viewer

    speed, fps = check_speed(speed), check_fps(fps)
    play = playback_of(run)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    n = int(frame_indices(play.t, fps)[0].size)
    with (
        steps(progress, 2 * n + 3, f"html {out.name}") as step,
        Viewer(play.robot, ghost=ghost, markers=markers) as viewer,
    ):
        step(1)
        frames = viewer.scene.run_frames(play, fps, step)
        viewer.scene.send(frames[0])
        viewer.vis.set_animation(viewer.scene.animation(frames, fps, speed, step), play=True)
        step(1)
        html = viewer.static_html()
        step(1)
    html = inject_overlay(html, overlay_data(frames, fps, speed, play.robot, play.estimator))
    out.write_text(html, encoding="utf-8")
    return out
