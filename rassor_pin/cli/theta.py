"""``rassor-pin theta``: a URDF's true θ and known constants."""

from __future__ import annotations

import argparse
import dataclasses

from ..model.loading import LUNAR_GRAVITY, describe, load_model
from .common import add_robot_options, print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "theta",
        help="print a URDF's θ = [p1, p2, p3, G1, G2, fv1, fv2, fs1, fs2] and known constants",
        description="Load a URDF into Pinocchio, check that it fits the paper's two-joint "
        "structure, and print its true θ (Property 1) and the known constants m1, a1, m_ex, g.",
    )
    add_robot_options(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (SI units)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    robot = load_model(
        args.urdf,
        LUNAR_GRAVITY if args.gravity is None else args.gravity,
        q_offset=args.q_offset or (0.0, 0.0),
        with_geometry=False,
    )
    if args.json:
        print_json(
            {
                "urdf": str(robot.urdf_path) if robot.urdf_path else None,
                "gravity_m_s2": robot.gravity,
                "q_offset_rad": robot.q_offset,
                "joints": list(robot.joint_names),
                "theta": robot.theta_dict(),
                "constants": dataclasses.asdict(robot.constants),
                "m2_kg": robot.m2,
                "m_reg_kg": robot.m_reg,
                "structure_residual": robot.structure_residual,
            }
        )
    else:
        print(describe(robot))
    return 0
