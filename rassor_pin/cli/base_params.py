"""``rassor-pin base-params``: the base parameters of any fixed-base URDF."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "base-params",
        help="print the identifiable (base) parameters of any fixed-base URDF",
        description="Load a URDF of revolute and prismatic joints (a chain or a tree), find its "
        "base parameters numerically from Pinocchio's joint-torque regressor on random states "
        "(rank by QR with column pivoting) and print each as its combination of the links' "
        "standard parameters [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (about each joint's "
        "frame), plus one viscous and one Coulomb friction parameter per joint.",
    )
    p.add_argument(
        "--urdf", metavar="FILE", help="the URDF (default: the shipped urdf/rassor.urdf)"
    )
    p.add_argument(
        "--gravity",
        metavar="G",
        type=float,
        default=None,
        help="magnitude of gravity along −z [m/s²] (default: lunar 1.65); it decides which "
        "first moments are identifiable, not the combinations",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (SI units)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..dynamics.base_params import base_parameters, load_urdf
    from .common import print_json

    robot = load_urdf(args.urdf, 1.65 if args.gravity is None else args.gravity)
    base = base_parameters(robot)
    if args.json:
        print_json(base.to_dict())
    else:
        print(base.describe())
    return 0
