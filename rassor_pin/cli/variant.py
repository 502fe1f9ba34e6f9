"""``rassor-pin variant``: write a URDF variant (arm length, masses, drum offset, friction)."""

from __future__ import annotations

import argparse
import dataclasses

from ..model.loading import LUNAR_GRAVITY
from ..model.paper_view import describe
from ..model.variant import VariantSettings, write_variant
from .common import print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "variant",
        help="write a URDF variant of the robot (arm length, masses, drum offset, friction)",
        description="Write a new URDF from the shipped urdf/rassor.urdf (or --from URDF) with "
        "the given changes, validate it (the paper's structure), and print its θ. The source "
        "is never modified and --out is never overwritten without --force. Every change keeps "
        "the source's conventions: --arm-length moves the drum axis and the arm's centre of "
        "mass along the arm; --com-offset puts the drum's and the regolith's centres of mass "
        "at a2 from the drum axis; masses keep their centres of mass and scale their inertia.",
    )
    p.add_argument("--from", dest="source", metavar="URDF", help="source URDF (default: shipped)")
    p.add_argument("--arm-length", metavar="M", type=float, help="a1: pivot to drum axis [m]")
    p.add_argument("--arm-mass", metavar="KG", type=float, help="m1: arm body mass [kg]")
    p.add_argument("--drum-mass", metavar="KG", type=float, help="m_ex: empty drum mass [kg]")
    p.add_argument(
        "--regolith-mass", metavar="KG", type=float, help="m_reg: regolith link mass [kg]"
    )
    p.add_argument(
        "--com-offset",
        metavar="M",
        type=float,
        help="a2: drum axis to the drum's and regolith's centres of mass [m]",
    )
    p.add_argument(
        "--damping",
        metavar=("A", "B"),
        type=float,
        nargs=2,
        help="viscous friction f_v1 f_v2 of the arm and drum joints [N·m·s/rad]",
    )
    p.add_argument(
        "--friction",
        metavar=("A", "B"),
        type=float,
        nargs=2,
        help="Coulomb friction f_s1 f_s2 of the arm and drum joints [N·m]",
    )
    p.add_argument(
        "--gravity",
        metavar="G",
        type=float,
        default=None,
        help="gravity magnitude for validation and the printed θ [m/s²] (default lunar 1.65)",
    )
    p.add_argument(
        "--q-offset",
        metavar=("Q1", "Q2"),
        type=float,
        nargs=2,
        default=None,
        help="q_paper = q_urdf + offset of the source [rad] (default 0 0)",
    )
    p.add_argument("--out", metavar="FILE", required=True, help="the URDF file to write")
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (SI units)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    settings = VariantSettings(
        arm_length=args.arm_length,
        arm_mass=args.arm_mass,
        drum_mass=args.drum_mass,
        regolith_mass=args.regolith_mass,
        com_offset=args.com_offset,
        damping=None if args.damping is None else tuple(args.damping),
        friction=None if args.friction is None else tuple(args.friction),
    )
    variant = write_variant(
        args.out,
        args.source,
        settings,
        force=args.force,
        gravity=LUNAR_GRAVITY if args.gravity is None else args.gravity,
        q_offset=args.q_offset,
    )
    robot = variant.robot
    if args.json:
        print_json(
            {
                "out": str(args.out),
                "source": str(variant.source) if variant.source else None,
                "changes": settings.changes(),
                "gravity_m_s2": robot.gravity,
                "theta": robot.require_paper().theta_dict(),
                "constants": dataclasses.asdict(robot.require_paper().constants),
                "m_reg_kg": robot.require_paper().m_reg,
                "m2_kg": robot.require_paper().m2,
                "a2_m": variant.a2,
                "notes": list(variant.notes),
            }
        )
    else:
        print(f"wrote {args.out}")
        for note in variant.notes:
            print(f"note: {note}")
        print(describe(robot).replace("URDF: <string>", f"URDF: {args.out}"))
    return 0
