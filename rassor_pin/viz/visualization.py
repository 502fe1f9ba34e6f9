"""Meshcat scenes and animations of a closed-loop run (Pinocchio's ``MeshcatVisualizer``).

The pieces live in their own modules; this one gathers them under one name:

* :mod:`rassor_pin.viz.server` — :class:`MeshcatServer`, a meshcat server in a child process;
* :mod:`rassor_pin.viz.scene` — the scene: robot, desired-pose ghost, centre-of-mass markers;
* :mod:`rassor_pin.viz.viewer` — :class:`Viewer`, a live viewer in a browser;
* :mod:`rassor_pin.viz.html` — :func:`export_html`, one self-contained HTML file;
* :mod:`rassor_pin.viz.replay` — :func:`load_replay`, a run that ``simulate --out DIR`` saved.
"""

from __future__ import annotations

from .html import export_html
from .replay import Playable, Replay, load_replay, mass_series
from .scene import DEFAULT_FPS
from .server import MeshcatServer
from .viewer import Viewer

__all__ = [
    "DEFAULT_FPS",
    "MeshcatServer",
    "Playable",
    "Replay",
    "Viewer",
    "export_html",
    "load_replay",
    "mass_series",
]
