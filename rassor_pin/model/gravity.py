"""Gravity (a URDF cannot set it: given at loading, a magnitude along the world's −z [m/s²]):
the magnitudes of the bodies a robot works on, and the plausible range."""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import NonPhysicalParameterError

LUNAR_GRAVITY = 1.65
"""Magnitude of lunar surface gravity used in the paper's Table 1 [m/s²]."""
MARS_GRAVITY = 3.721
"""Magnitude of Martian surface gravity [m/s²]."""
EARTH_GRAVITY = 9.80665
"""Standard gravity [m/s²]."""
MIN_GRAVITY = 1e-6
"""Smallest accepted gravity magnitude [m/s²] (the asteroid Bennu has about 6e-5)."""
MAX_GRAVITY = 100.0
"""Largest accepted gravity magnitude [m/s²] (Jupiter's cloud tops have 24.8)."""


def check_gravity(gravity: float) -> None:
    """A finite g within [MIN_GRAVITY, MAX_GRAVITY] [m/s²], else NonPhysicalParameterError."""
    number = isinstance(gravity, int | float | np.floating)
    if isinstance(gravity, bool) or not number or not math.isfinite(gravity) or gravity <= 0:
        plain = repr(float(gravity)) if number else repr(gravity)
        msg = (
            f"gravity = {plain} m/s² must be a positive number (lunar 1.65, Mars 3.721, Earth 9.81)"
        )
        raise NonPhysicalParameterError(msg, "gravity", gravity)
    if not MIN_GRAVITY <= gravity <= MAX_GRAVITY:
        msg = (
            f"gravity = {gravity:g} m/s² is outside the plausible range [{MIN_GRAVITY:g}, "
            f"{MAX_GRAVITY:g}] m/s² (lunar 1.65, Mars 3.721, Earth 9.81); give the magnitude "
            "in m/s²"
        )
        raise NonPhysicalParameterError(msg, "gravity", gravity)
