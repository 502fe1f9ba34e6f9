"""Meshcat scenes and animations of a run, for any robot (Pinocchio's ``MeshcatVisualizer``).

The pieces live in their own modules; this one gathers them under one name:

* :mod:`rassor_pin.viz.server` — :class:`MeshcatServer`, a meshcat server in a child process;
* :mod:`rassor_pin.viz.scene` — the scene: robot, desired-pose ghost, payload markers;
* :mod:`rassor_pin.viz.viewer` — :class:`Viewer`, a live viewer in a browser;
* :mod:`rassor_pin.viz.html` — :func:`export_html`, one self-contained HTML file;
* :mod:`rassor_pin.viz.playback` — :class:`Playback`, what a scene shows of a run;
* :mod:`rassor_pin.viz.replay` — :func:`load_replay`, a run that ``simulate --out DIR`` saved;
* :mod:`rassor_pin.viz.snapshot` — :func:`snapshot`, a still picture of the scene (PNG).
"""

from __future__ import annotations

from .html import export_html
from .playback import Playback, playback_of
from .replay import Replay, load_replay
from .server import MeshcatServer
from .snapshot import snapshot
from .timing import DEFAULT_FPS
from .viewer import Viewer

__all__ = [
    "DEFAULT_FPS",
    "MeshcatServer",
    "Playback",
    "Replay",
    "Viewer",
    "export_html",
    "load_replay",
    "playback_of",
    "snapshot",
]
