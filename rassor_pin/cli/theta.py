"""``rassor-pin theta``: a URDF's true θ and known constants (the paper's structure)."""

from __future__ import annotations

import argparse
import dataclasses

HINT = (
    " (θ is the paper's two-joint parameterization; this robot's identifiable parameters: "
    "`rassor-pin base-params --urdf FILE`)"
)


def register(sub: argparse._SubParsersAction) -> None:
    from .base_params import add_model_options

    p = sub.add_parser(
        "theta",
        help="print a URDF's θ = [p1, p2, p3, G1, G2, fv1, fv2, fs1, fs2] and known constants",
        description="Load a URDF into Pinocchio, check that it fits the paper's two-joint "
        "structure, and print its true θ (Property 1) and the known constants m1, a1, m_ex, g. "
        "A robot of another structure is refused with the reason (its parameters: "
        "`rassor-pin base-params`).",
    )
    add_model_options(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (SI units)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..exceptions import UrdfError
    from ..model.paper_view import describe
    from .base_params import load_robot
    from .common import CliError, print_json

    robot = load_robot(args)
    try:
        view = robot.require_paper()
    except UrdfError as exc:
        raise CliError(f"{exc}{HINT}") from None
    if args.json:
        print_json(
            {
                "urdf": str(robot.urdf_path) if robot.urdf_path else None,
                "gravity_m_s2": robot.gravity,
                "q_offset_rad": robot.q_offset,
                "joints": list(view.joint_names),
                "theta": view.theta_dict(),
                "constants": dataclasses.asdict(view.constants),
                "m2_kg": view.m2,
                "m_reg_kg": view.m_reg,
                "structure_residual": view.structure_residual,
            }
        )
    else:
        print(describe(robot))
    return 0
