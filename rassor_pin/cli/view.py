"""``rassor-pin view DIR``: replay a saved run in a live meshcat viewer.

Only the argument parser is built at import; the replay, meshcat and the robot model load in
:func:`run`, so that ``rassor-pin view --help`` is quick.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from ..viz.timing import DEFAULT_FPS

if TYPE_CHECKING:
    from ..viz.replay import Replay


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="replay a run saved by `simulate --out DIR` in a live meshcat viewer",
        description="Start a meshcat server on 127.0.0.1, load the run saved in DIR "
        "(summary.json + timeseries.csv, as written by `rassor-pin simulate --out DIR`; any "
        "robot) and hand it to the viewer as an animation: the robot at q, the desired pose "
        "q_d as a green ghost, and per payload link a magenta sphere whose volume follows the "
        "estimated mass inside a yellow ring for the true mass (on the paper's arm also the "
        "true (yellow) and estimated (magenta) centres of mass of drum + regolith). Prints "
        "the URL to open in a browser (the animation plays when the page opens; meshcat's "
        "'Open Controls' → Animations has play/pause/reset and a time scrubber), then waits "
        "for Ctrl-C and stops the server.",
    )
    arg = p.add_argument
    # fmt: off
    arg("directory", metavar="DIR", type=Path, help="folder of a saved run")
    arg("--speed", metavar="X", type=float, default=1.0,
        help="playback speed: 1 = real time (default), 2 = twice as fast, 0.5 = half speed")
    arg("--fps", metavar="F", type=float, default=DEFAULT_FPS,
        help=f"frames per second of simulated time (default {DEFAULT_FPS:g})")
    arg("--no-wait", action="store_true",
        help="print the URL and exit at once (stops the server), e.g. for scripts and tests")
    # fmt: on
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    for flag, value in (("--speed", args.speed), ("--fps", args.fps)):
        if not (math.isfinite(value) and value > 0):
            print(f"rassor-pin view: error: {flag} {value} must be a number > 0", file=sys.stderr)
            return 2
    from ..viz.replay import load_replay

    try:
        replay = load_replay(args.directory)
    except (FileNotFoundError, ValueError) as exc:
        print(f"rassor-pin view: error: {exc}", file=sys.stderr)
        return 2
    return _serve(replay, args)


def _serve(replay: Replay, args: argparse.Namespace) -> int:
    """Hand the replay to a live viewer, print its URL, wait for Ctrl-C (or SIGTERM)."""
    from ..viz.viewer import Viewer

    stop = threading.Event()

    def on_term(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        with Viewer(replay.robot) as viewer:
            print(viewer.url, flush=True)  # a browser that connects now gets the animation too
            viewer.load_animation(replay, speed=args.speed, fps=args.fps)
            if args.no_wait:
                return 0
            msg = f"replaying {args.directory} ({replay.duration:g} s at {args.speed:g}x)"
            print(f"{msg}; open the URL above in a browser. Press Ctrl-C to stop.",
                  file=sys.stderr, flush=True)  # fmt: skip
            try:
                while not stop.wait(0.5):
                    pass
            except KeyboardInterrupt:
                pass
    finally:
        signal.signal(signal.SIGTERM, previous)
    return 0
