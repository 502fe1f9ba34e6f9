"""Playback timing of the meshcat views: the default frame rate and the speed check.

Kept free of numpy, meshcat and the robot model, so that ``rassor-pin view --help`` can show
the defaults without loading them.
"""

from __future__ import annotations

import math

__all__ = ["DEFAULT_FPS", "check_fps", "check_speed"]

DEFAULT_FPS = 30.0
"""Frames per second of simulated time in animations and live playback [1/s]."""


def check_speed(speed: float) -> float:
    """A playback speed factor (1 = real time) as a float.

    Raises:
        ValueError: not a finite number > 0.
    """
    if isinstance(speed, bool) or not (
        isinstance(speed, int | float) and math.isfinite(speed) and speed > 0
    ):
        raise ValueError(f"speed = {speed!r} must be a positive factor (1 = real time)")
    return float(speed)


def check_fps(fps: float) -> float:
    """A frame rate [1/s] as a float.

    Raises:
        ValueError: not a finite number > 0.
    """
    if isinstance(fps, bool) or not (
        isinstance(fps, int | float) and math.isfinite(fps) and fps > 0
    ):
        raise ValueError(f"fps = {fps!r} must be a positive number of frames per second")
    return float(fps)
