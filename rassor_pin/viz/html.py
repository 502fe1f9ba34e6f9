"""One self-contained HTML file of a run that plays offline (no server, no network).

meshcat's :class:`meshcat.animation.Animation` and ``static_html()``, plus an overlay with t,
m̂_reg and â2 (its script is ``overlay.js``, shipped beside this module). Opening
``file.html#t=3.5`` shows the run paused at t = 3.5 s.
"""

from __future__ import annotations

import json
import math
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..model.loading import RobotModel, load_model
from .replay import Playable
from .scene import DEFAULT_FPS, Frame, check_speed

__all__ = ["export_html", "inject_overlay", "overlay_html"]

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


def inject_overlay(html: str, frames: list[Frame], fps: float, speed: float,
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
    overlay = overlay_html(data)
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
    speed = check_speed(speed)
    robot = _with_geometry(result.robot)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    from .viewer import Viewer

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
