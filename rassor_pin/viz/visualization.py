"""Meshcat scenes and animations of a run, for any robot, under one name: :class:`MeshcatServer`
(:mod:`.server`), the scene (:mod:`.scene`), :class:`Viewer` (:mod:`.viewer`),
:func:`export_html` (:mod:`.html`), :class:`Playback` (:mod:`.playback`), :func:`load_replay`
(:mod:`.replay`) and :func:`snapshot` (:mod:`.snapshot`, a still picture)."""

from __future__ import annotations

from .html import export_html
from .playback import Playback, playback_of
from .replay import Replay, load_replay
from .server import MeshcatServer
from .snapshot import snapshot
from .timing import DEFAULT_FPS
from .viewer import Viewer

__all__ = ["DEFAULT_FPS", "MeshcatServer", "Playback", "Replay", "Viewer", "export_html",
           "load_replay", "playback_of", "snapshot"]  # fmt: skip
