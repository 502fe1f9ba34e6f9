"""Options and output helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..io.results import jsonable


def add_robot_options(parser: argparse.ArgumentParser, gravity_default: bool = True) -> None:
    """``--urdf FILE`` and ``--gravity G``."""
    parser.add_argument(
        "--urdf",
        metavar="FILE",
        help="URDF of the arm + drum (default: the shipped urdf/rassor.urdf)",
    )
    parser.add_argument(
        "--gravity",
        metavar="G",
        type=float,
        default=None,
        help="magnitude of gravity along −z [m/s²] (default: lunar 1.65)",
    )
    parser.add_argument(
        "--q-offset",
        metavar=("Q1", "Q2"),
        type=float,
        nargs=2,
        default=None,
        help="q_paper = q_urdf + offset [rad], for URDFs with other zero angles (default 0 0)",
    )


def print_json(obj: Any) -> None:
    """Exactly one JSON object on stdout."""
    sys.stdout.write(json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()
