"""``rassor-pin simulate``: the closed loop of any scenario (the paper's by default), its
summary and figures.

With ``--out DIR`` the outputs are checked before the run (``DIR`` not a file, not an input,
writable; existing outputs refused without ``--force``) and written all at once when it
succeeded, ``summary.json`` last. The run's scenario is saved as ``DIR/scenario.toml``; when
that file is the ``--scenario`` given, the command refuses (inputs are never written). Every
option applies to every robot; one that a scenario cannot honour is refused with the reason.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..control.icl import POLICIES
from .common import (
    CliError,
    OutputDir,
    add_force_option,
    add_robot_options,
    check_memory,
    number,
    print_json,
    urdf_argument,
)

SUMMARY = "summary.json"
"""Written last: it exists only for a run whose every other output was written."""
RUN_BAG = "run.mcap"
"""What ``--bag`` adds to ``--out``."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run the ICL closed loop (the paper's §V simulation by default)",
        description="Simulate the tracking controller (15) with the ICL update law (26) on the "
        "Pinocchio plant of any robot, and report its payload masses. Without options this is "
        "the paper's Table 1 / §V set-up at a 1 kHz controller.",
    )
    arg = p.add_argument
    arg("scenario_name", nargs="?", metavar="SCENARIO",
        help="a scenario TOML, or a shipped scenario's name: dig (dig–haul–dump with the "
        "paper's arm), two_drums (both drums of rassor_full); see scenarios/README.md")  # fmt: skip
    arg("--scenario", metavar="FILE", help="scenario TOML (missing keys: the robot's defaults)")
    add_robot_options(p)
    arg(
        "--regolith-mass",
        metavar="KG",
        type=number("a mass [kg]", low=0.0, low_inclusive=True),
        help="the mass of the robot's one payload link [kg]",
    )
    arg("--duration", metavar="S", type=number("a time [s]", low=0.0), help="[s]")
    arg("--rate", metavar="HZ", type=number("a rate [Hz]", low=0.0), help="[Hz]")
    arg("--policy", choices=POLICIES, help="history-stack policy")
    arg(
        "--out",
        metavar="DIR",
        help="write summary.json, timeseries.csv, log.csv, scenario.toml and figures into DIR",
    )
    add_force_option(p)
    arg(
        "--html",
        action="store_true",
        help="with --out: also write DIR/animation.html (meshcat, plays offline)",
    )
    arg("--no-figures", action="store_true", help="with --out: skip the PNG figures")
    arg(
        "--bag",
        action="store_true",
        help="with --out: also write DIR/run.mcap (joint states, desired trajectory, commands, "
        "excavation flags) for Foxglove, ros2 bag play or 'rassor-pin estimate'",
    )
    arg("--json", action="store_true", help="one JSON object on stdout")
    arg("--quiet", action="store_true", help="no progress bar")  # fmt: skip
    p.set_defaults(func=run)


def _scenario(args: argparse.Namespace) -> Any:
    """The scenario file (or the defaults) with the command line's overrides, validated as a
    scenario file's keys are (an error names the option's key)."""
    from ..sim.scenario import load_scenario
    from ..sim.scenario_parse import merge_overrides, parse_scenario

    pairs = (
        ("robot.urdf", urdf_argument(args.urdf)),
        ("robot.gravity", args.gravity),
        ("robot.q_offset", args.q_offset),
        ("robot.payload_links", args.payload_link),
        ("robot.regolith_mass", args.regolith_mass),
        ("run.duration", args.duration),
        ("run.rate", args.rate),
        ("gains.policy", args.policy),
    )
    overrides = {k: v for k, v in pairs if v is not None}
    if args.scenario and args.scenario_name:
        raise CliError(f"give one scenario: {args.scenario_name} or --scenario {args.scenario}")
    args.scenario = args.scenario or args.scenario_name
    if args.scenario:  # a file, or a shipped scenario's name (read_scenario_data names the rest)
        return load_scenario(args.scenario, overrides)
    return parse_scenario(merge_overrides({}, overrides))


def _outputs(args: argparse.Namespace) -> list[str]:
    names = [SUMMARY, "scenario.toml", "timeseries.csv", "log.csv"]
    if not args.no_figures:
        from ..viz.plots import figure_names

        names += list(figure_names())
    return names + ["animation.html"] * args.html + [RUN_BAG] * args.bag


def run(args: argparse.Namespace) -> int:
    for flag in ("html", "no_figures", "bag"):
        if getattr(args, flag) and not args.out:
            raise CliError(f"--{flag.replace('_', '-')} needs --out DIR (it writes a file there)")
    sc = _scenario(args)
    check_memory(sc.run.duration, sc.run.rate, "--duration" if args.duration else "[run] duration")
    out = None
    if args.out:
        inputs = [sc.source, sc.robot.urdf_path]
        out = OutputDir(args.out, _outputs(args), last=SUMMARY, inputs=inputs, force=args.force)
    result = _simulate(sc, quiet=args.quiet or args.json)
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


def _simulate(sc: Any, *, quiet: bool) -> Any:
    """Run the scenario with a progress bar on stderr (unless ``quiet``)."""
    from tqdm import tqdm

    from ..sim.scenario import run_scenario

    n = int(round(sc.run.duration * sc.run.rate)) + 1
    with tqdm(total=n, unit="step", desc="simulate", file=sys.stderr, leave=False,
              mininterval=0.5, disable=quiet) as bar:  # fmt: skip
        return run_scenario(sc, None if quiet else lambda k: bar.update(k - bar.n))


def _write(out: OutputDir, args: argparse.Namespace, sc: Any, result: Any, summary: Any) -> None:
    """Every output into the staging folder, the summary last."""
    from ..io.jsonio import atomic_open
    from ..io.log_writing import write_log
    from ..io.results import write_json, write_timeseries

    with atomic_open(out.path("scenario.toml")) as fh:
        fh.write(sc.to_toml())
    write_timeseries(result, out.path("timeseries.csv"))
    write_log(result, out.path("log.csv"))
    if not args.no_figures:
        import matplotlib

        matplotlib.use("Agg")
        from ..viz.plots import save_figures

        save_figures(result, out.staging, progress=not args.quiet)
    if args.html:
        from ..viz.html import export_html

        export_html(result, out.path("animation.html"), progress=not args.quiet)
    if args.bag:
        from ..io.bag_writing import write_run_bag

        write_run_bag(result, out.path(RUN_BAG))
    write_json(out.path(SUMMARY), summary.to_dict())
