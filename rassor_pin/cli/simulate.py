"""``rassor-pin simulate``: the paper's closed loop (or any scenario), summary and figures.

With ``--out DIR`` the outputs are checked before the run (``DIR`` not a file, not an input,
writable; existing outputs refused without ``--force``) and written all at once when it
succeeded, ``summary.json`` last. The run's scenario is saved as ``DIR/scenario.toml``; when
that file is the ``--scenario`` given, the command refuses (inputs are never written).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from typing import Any

from ..control.icl import POLICIES
from ..exceptions import ScenarioError
from ..sim.scenario import Scenario, default_scenario, load_scenario, parse_scenario, run_scenario
from .common import (
    OutputDir,
    _urdf_type,
    add_force_option,
    check_memory,
    gravity,
    input_file,
    number,
    print_json,
    urdf_argument,
)

SUMMARY = "summary.json"
"""Written last: it exists only for a run whose every other output was written."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run the ICL closed loop (the paper's §V simulation by default)",
        description="Simulate the tracking controller (15) with the ICL update law (26) on the "
        "Pinocchio plant, and report the regolith-mass estimate (17 and alternatives). Without "
        "options this is the paper's Table 1 / §V set-up at a 1 kHz controller.",
    )
    p.add_argument("--scenario", metavar="FILE", help="scenario TOML (missing keys: the paper's)")
    p.add_argument(
        "--urdf",
        metavar="FILE",
        type=_urdf_type,
        help="URDF of the arm + drum (default: shipped; a bare shipped name works anywhere)",
    )
    p.add_argument("--gravity", metavar="G", type=gravity, help="gravity magnitude [m/s²]")
    p.add_argument(
        "--regolith-mass",
        metavar="KG",
        type=number("a mass [kg]", low=0.0, low_inclusive=True),
        help="regolith mass m_reg [kg]",
    )
    p.add_argument("--duration", metavar="S", type=number("a time [s]", low=0.0), help="[s]")
    p.add_argument("--rate", metavar="HZ", type=number("a rate [Hz]", low=0.0), help="[Hz]")
    p.add_argument("--policy", choices=POLICIES, help="history-stack policy")
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write summary.json, timeseries.csv, log.csv, scenario.toml and figures (PNG) "
        "into DIR",
    )
    add_force_option(p)
    p.add_argument(
        "--html",
        action="store_true",
        help="with --out: also write DIR/animation.html (meshcat, plays offline)",
    )
    p.add_argument("--no-figures", action="store_true", help="with --out: skip the PNG figures")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _scenario(args: argparse.Namespace) -> Scenario:
    """The scenario file (or the paper's) with the command line's overrides, validated as a
    scenario file's keys are."""
    if args.scenario:
        input_file(args.scenario, "--scenario")
    sc = load_scenario(args.scenario) if args.scenario else default_scenario()
    if args.duration is not None and not args.duration > sc.gains.window:
        raise ScenarioError(
            f"must exceed the window Δt = {sc.gains.window} s", "--duration", args.duration
        )
    overrides: dict[str, dict[str, Any]] = {"robot": {}, "run": {}, "gains": {}}
    for section, key, value in (
        ("robot", "urdf", urdf_argument(args.urdf)),
        ("robot", "gravity", args.gravity),
        ("robot", "regolith_mass", args.regolith_mass),
        ("run", "duration", args.duration),
        ("run", "rate", args.rate),
        ("gains", "policy", args.policy),
    ):
        if value is not None:
            overrides[section][key] = value
    merged = parse_scenario({k: v for k, v in overrides.items() if v}, None, base=sc)
    return dataclasses.replace(merged, source=sc.source)


def _outputs(args: argparse.Namespace) -> list[str]:
    names = [SUMMARY, "scenario.toml", "timeseries.csv", "log.csv"]
    if not args.no_figures:
        from ..viz.plots import PAPER_FIGURES

        names += list(PAPER_FIGURES)
    if args.html:
        names.append("animation.html")
    return names


def run(args: argparse.Namespace) -> int:
    if args.scenario:
        from .general import is_general_scenario_file, run_simulate

        if is_general_scenario_file(args.scenario):  # [robot] payload_links: any URDF
            return run_simulate(args.scenario, as_json=args.json)
    sc = _scenario(args)
    check_memory(sc.run.duration, sc.run.rate, "--duration" if args.duration else "[run] duration")
    out = None
    if args.out:
        inputs = [args.scenario, sc.robot.urdf]
        out = OutputDir(args.out, _outputs(args), last=SUMMARY, inputs=inputs, force=args.force)
    robot = sc.load_robot(with_geometry=bool(args.html))
    result = _simulate(sc, robot, quiet=args.quiet)
    from ..sim.summary import summarize

    summary = summarize(result)
    if out is not None:
        with out:
            _write(out, args, sc, result, summary)
            out.commit()
    if args.json:
        print_json(summary.to_dict())
    else:
        print(summary.text())
        if args.out:
            print(f"files written to {args.out}/")
    return 0


def _simulate(sc: Scenario, robot: Any, *, quiet: bool) -> Any:
    """Run the scenario with a progress bar on stderr (unless ``quiet``)."""
    if quiet:
        return run_scenario(sc, None, robot=robot)
    from tqdm import tqdm

    n = int(round(sc.run.duration * sc.run.rate)) + 1
    bar = tqdm(total=n, unit="step", desc="simulate", file=sys.stderr, leave=False, mininterval=0.5)
    done = [0]

    def progress(k: int) -> None:
        bar.update(k - done[0])
        done[0] = k

    try:
        return run_scenario(sc, progress, robot=robot)
    finally:
        bar.close()


def _write(
    out: OutputDir, args: argparse.Namespace, sc: Scenario, result: Any, summary: Any
) -> None:
    """Every output into the staging folder, the summary last."""
    from ..io.datalog import write_log
    from ..io.results import write_json, write_timeseries

    out.path("scenario.toml").write_text(sc.to_toml(), encoding="utf-8")
    write_timeseries(result, out.path("timeseries.csv"))
    write_log(result, out.path("log.csv"))
    if not args.no_figures:
        import matplotlib

        matplotlib.use("Agg")
        from ..viz.plots import save_paper_figures

        save_paper_figures(result, out.staging)
    if args.html:
        from ..viz.html import export_html

        export_html(result, out.path("animation.html"))
    write_json(out.path(SUMMARY), summary.to_dict())
