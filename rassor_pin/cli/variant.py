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
    AB = ("A", "B")
    for flag, metavar, nargs, text in (
        ("--arm-length", "M", None, "a1: pivot to drum axis [m]"),
        ("--arm-mass", "KG", None, "m1: arm body mass [kg]"),
        ("--drum-mass", "KG", None, "m_ex: empty drum mass [kg]"),
        ("--regolith-mass", "KG", None, "m_reg: regolith link mass [kg]"),
        ("--com-offset", "M", None, "a2: drum axis to drum's and regolith's centres of mass [m]"),
        ("--damping", AB, 2, "viscous friction f_v1 f_v2 (arm, drum joint) [N·m·s/rad]"),
        ("--friction", AB, 2, "Coulomb friction f_s1 f_s2 (arm, drum joint) [N·m]"),
        ("--gravity", "G", None, "gravity magnitude [m/s²] (default lunar 1.65)"),
        ("--q-offset", ("Q1", "Q2"), 2, "q_paper = q_urdf + offset of the source [rad]"),
    ):
        p.add_argument(flag, metavar=metavar, type=float, nargs=nargs, help=text)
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
    robot, paper = variant.robot, variant.robot.require_paper()
    if args.json:
        print_json(
            {
                "out": str(args.out),
                "source": str(variant.source) if variant.source else None,
                "changes": settings.changes(),
                "gravity_m_s2": robot.gravity,
                "theta": paper.theta_dict(),
                "constants": dataclasses.asdict(paper.constants),
                "m_reg_kg": paper.m_reg,
                "m2_kg": paper.m2,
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
