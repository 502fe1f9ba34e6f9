"""``rassor-pin simulate``: the paper's closed loop (or any scenario), summary and figures."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ..control.icl import POLICIES
from ..exceptions import ScenarioError
from ..io.results import write_json, write_timeseries
from ..sim.scenario import default_scenario, load_scenario, run_scenario
from ..sim.summary import summarize
from .common import print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run the ICL closed loop (the paper's §V simulation by default)",
        description="Simulate the tracking controller (15) with the ICL update law (26) on the "
        "Pinocchio plant, and report the regolith-mass estimate (17 and alternatives). Without "
        "options this is the paper's Table 1 / §V set-up at a 1 kHz controller.",
    )
    p.add_argument("--scenario", metavar="FILE", help="scenario TOML (missing keys: the paper's)")
    p.add_argument("--urdf", metavar="FILE", help="URDF of the arm + drum (default: shipped)")
    p.add_argument("--gravity", metavar="G", type=float, help="gravity magnitude [m/s²]")
    p.add_argument("--regolith-mass", metavar="KG", type=float, help="regolith mass m_reg [kg]")
    p.add_argument("--duration", metavar="S", type=float, help="simulated time [s]")
    p.add_argument("--rate", metavar="HZ", type=float, help="control rate [Hz]")
    p.add_argument("--policy", choices=POLICIES, help="history-stack policy")
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write summary.json, timeseries.csv, log.csv and figures (PNG) into DIR",
    )
    p.add_argument(
        "--html",
        action="store_true",
        help="with --out: also write DIR/animation.html (meshcat, plays offline)",
    )
    p.add_argument("--no-figures", action="store_true", help="with --out: skip the PNG figures")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _scenario(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    sc = load_scenario(args.scenario) if args.scenario else default_scenario()
    robot = sc.robot
    if args.urdf is not None:
        robot = dataclasses.replace(robot, urdf=str(Path(args.urdf).resolve()))
    if args.gravity is not None:
        if not args.gravity > 0:
            raise ScenarioError("must be > 0", "--gravity", args.gravity)
        robot = dataclasses.replace(robot, gravity=args.gravity)
    if args.regolith_mass is not None:
        if not args.regolith_mass >= 0:
            raise ScenarioError("must be >= 0", "--regolith-mass", args.regolith_mass)
        robot = dataclasses.replace(robot, regolith_mass=args.regolith_mass)
    run = sc.run
    if args.duration is not None:
        if not args.duration > sc.gains.window:
            raise ScenarioError(
                f"must exceed the window Δt = {sc.gains.window} s", "--duration", args.duration
            )
        run = dataclasses.replace(run, duration=args.duration)
    if args.rate is not None:
        run = dataclasses.replace(run, rate=args.rate)
    gains = sc.gains
    if args.policy is not None:
        gains = dataclasses.replace(
            gains, policy=dataclasses.replace(gains.policy, name=args.policy)
        )
    return dataclasses.replace(sc, robot=robot, run=run, gains=gains)


def run(args: argparse.Namespace) -> int:
    sc = _scenario(args)
    robot = sc.load_robot(with_geometry=bool(args.html))
    n = int(round(sc.run.duration * sc.run.rate)) + 1
    progress = None
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(
            total=n, unit="step", desc="simulate", file=sys.stderr, leave=False, mininterval=0.5
        )
        done = [0]

        def progress(k: int) -> None:
            bar.update(k - done[0])
            done[0] = k

    try:
        result = run_scenario(sc, progress, robot=robot)
    finally:
        if bar is not None:
            bar.close()
    summary = summarize(result)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "summary.json", summary.to_dict())
        (out / "scenario.toml").write_text(sc.to_toml())
        write_timeseries(result, out / "timeseries.csv")
        from ..io.datalog import write_log

        write_log(result, out / "log.csv")
        if not args.no_figures:
            import matplotlib

            matplotlib.use("Agg")
            from ..viz.plots import save_paper_figures

            save_paper_figures(result, out)
        if args.html:
            from ..viz.visualization import export_html

            export_html(result, out / "animation.html")
    if args.json:
        print_json(summary.to_dict())
    else:
        print(summary.text())
        if args.out:
            print(f"files written to {args.out}/")
    return 0
