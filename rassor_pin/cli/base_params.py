"""``rassor-pin base-params``: the identifiable (base) parameters of any fixed-base URDF."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from .common import add_robot_options

    p = sub.add_parser(
        "base-params",
        help="print the identifiable (base) parameters of any fixed-base URDF",
        description="Load a URDF (revolute, continuous, prismatic and fixed joints; a chain or a "
        "tree), find its base parameters numerically from Pinocchio's joint-torque regressor "
        "on random states (rank by QR with column pivoting) and print each as its combination "
        "of the links' standard parameters [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (about "
        "each joint's frame), plus one viscous and one Coulomb friction parameter per joint.",
    )
    add_robot_options(p)
    p.add_argument(
        "--split",
        action="store_true",
        help="gravity-split base parameters (inertial and gravity columns apart)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (SI units)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..dynamics.parameterization import base_parameterization
    from ..model.loading import LUNAR_GRAVITY, load_model
    from .common import print_json, urdf_argument

    robot = load_model(
        urdf_argument(args.urdf),
        LUNAR_GRAVITY if args.gravity is None else args.gravity,
        q_offset=args.q_offset,
        payload_links=args.payload_link,
        with_geometry=False,
    )
    base = base_parameterization(robot, split=args.split)
    if args.json:
        print_json(base.to_dict(robot))
    else:
        print(base.describe(robot))
    return 0
