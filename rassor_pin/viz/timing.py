"""Playback timing (the default frame rate, speed and fps checks) and the progress of the slow
exports. Free of numpy, meshcat and the robot model, so that ``view --help`` stays quick.

``progress`` arguments take ``True`` (a tqdm bar with a total on stderr), ``False`` (none),
``None`` (a bar when stderr is a terminal) or a function called with (steps done, total).
"""

from __future__ import annotations

import contextlib
import math
import sys
from collections.abc import Callable, Iterator
from typing import TypeAlias

__all__ = ["DEFAULT_FPS", "Progress", "check_fps", "check_speed", "steps"]

DEFAULT_FPS = 30.0
"""Frames per second of simulated time in animations and live playback [1/s]."""
Progress: TypeAlias = bool | Callable[[int, int], None] | None
"""What a ``progress`` argument takes (module doc)."""


def _positive(value: float, name: str, what: str) -> float:
    if isinstance(value, bool) or not (
        isinstance(value, int | float) and math.isfinite(value) and value > 0
    ):
        raise ValueError(f"{name} = {value!r} must be {what}")
    return float(value)


def check_speed(speed: float) -> float:
    """A playback speed factor (1 = real time); ValueError unless a finite number > 0."""
    return _positive(speed, "speed", "a positive factor (1 = real time)")


def check_fps(fps: float) -> float:
    """A frame rate [1/s]; ValueError unless a finite number > 0."""
    return _positive(fps, "fps", "a positive number of frames per second")


@contextlib.contextmanager
def steps(progress: Progress, total: int, desc: str) -> Iterator[Callable[[int], None]]:
    """A ``step(k)`` function that advances the progress by k of ``total`` steps."""
    if progress is None:
        progress = bool(getattr(sys.stderr, "isatty", lambda: False)())
    if progress is True:
        from tqdm import tqdm

        with tqdm(total=total, unit="step", desc=desc, file=sys.stderr, leave=False,
                  mininterval=0.5) as bar:  # fmt: skip
            yield bar.update
        return
    done = [0]

    def step(k: int) -> None:
        done[0] += k
        if callable(progress):
            progress(done[0], total)

    yield step
