"""``rassor-pin base-params``: the identifiable (base) parameters of any fixed-base URDF; and the
robot loading shared with ``theta`` (``--fix-joint``, ``--verbose``)."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..model.robot import RobotModel


def add_model_options(p: argparse.ArgumentParser) -> None:
    """The robot options, ``--fix-joint NAME`` (repeatable) and ``--verbose``."""
    from .common import add_robot_options

    add_robot_options(p)
    p.add_argument(
        "--fix-joint",
        metavar="NAME",
        action="append",
        default=[],
        help="hold this joint fixed at q = 0 (repeatable), e.g. a gripper's mimic finger",
    )
    p.add_argument(
        "--verbose",
        action="store_true",
        help="list on stderr the URDF elements ignored and what loading did",
    )


def load_robot(args: argparse.Namespace) -> RobotModel:
    """The robot of the options (without geometry); ``--verbose`` lists on stderr the ignored
    elements (``<transmission>``, ``<gazebo>``, ``<ros2_control>``) and the loading notes."""
    from ..model.loading import LUNAR_GRAVITY, load_model
    from .common import urdf_argument

    robot = load_model(
        urdf_argument(args.urdf),
        LUNAR_GRAVITY if args.gravity is None else args.gravity,
        q_offset=args.q_offset,
        payload_links=args.payload_link,
        with_geometry=False,
        fixed_joints=args.fix_joint,
    )
    if args.verbose:
        for element in robot.ignored:
            print(f"ignored (no dynamics): <{element}>", file=sys.stderr)
        for note in robot.notes:
            print(f"note: {note}", file=sys.stderr)
    return robot


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "base-params",
        help="print the identifiable (base) parameters of any fixed-base URDF",
        description="Load a URDF (revolute, continuous, prismatic and fixed joints; a chain or a "
        "tree), find its base parameters numerically from Pinocchio's joint-torque regressor "
        "on random states (rank by QR with column pivoting) and print each as its combination "
        "of the links' standard parameters [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (about "
        "each joint's frame), plus one viscous and one Coulomb friction parameter per joint.",
    )
    add_model_options(p)
    p.add_argument(
        "--split",
        action="store_true",
        help="gravity-split base parameters (inertial and gravity columns apart)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (SI units)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..dynamics.parameterization import base_parameterization
    from .common import print_json

    robot = load_robot(args)
    base = base_parameterization(robot, split=args.split)
    if args.json:
        print_json(base.to_dict(robot))
    else:
        print(base.describe(robot))
    return 0
