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
    p.add_argument(
        "--scenario", metavar="FILE", help="scenario TOML (missing keys: the robot's defaults)"
    )
    p.add_argument(
        "--urdf",
        metavar="FILE",
        type=_urdf_type,
        help="the robot's URDF (default: the shipped rassor.urdf; a bare shipped name works "
        "anywhere)",
    )
    p.add_argument("--gravity", metavar="G", type=gravity, help="gravity magnitude [m/s²]")
    p.add_argument(
        "--payload-link",
        metavar="NAME",
        action="append",
        default=None,
        help="a payload link (repeatable; default: the URDF's links named regolith/payload)",
    )
    p.add_argument(
        "--regolith-mass",
        metavar="KG",
        type=number("a mass [kg]", low=0.0, low_inclusive=True),
        help="the mass of the robot's one payload link [kg]",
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
    p.add_argument(
        "--bag",
        action="store_true",
        help="with --out: also write DIR/run.mcap (joint states, desired trajectory, commands, "
        "excavation flags) for Foxglove, ros2 bag play or 'rassor-pin estimate'",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The command line's dotted-key overrides of the scenario."""
    pairs = (
        ("robot.urdf", urdf_argument(args.urdf)),
        ("robot.gravity", args.gravity),
        ("robot.payload_links", args.payload_link),
        ("robot.regolith_mass", args.regolith_mass),
        ("run.duration", args.duration),
        ("run.rate", args.rate),
        ("gains.policy", args.policy),
    )
    return {k: v for k, v in pairs if v is not None}


def _scenario(args: argparse.Namespace) -> Any:
    """The scenario file (or the defaults) with the command line's overrides, validated as a
    scenario file's keys are (an error names the option's key)."""
    from ..sim.scenario import load_scenario
    from ..sim.scenario_parse import merge_overrides, parse_scenario

    if args.scenario:
        input_file(args.scenario, "--scenario")
        return load_scenario(args.scenario, _overrides(args))
    return parse_scenario(merge_overrides({}, _overrides(args)))


def _outputs(args: argparse.Namespace) -> list[str]:
    names = [SUMMARY, "scenario.toml", "timeseries.csv", "log.csv"]
    if not args.no_figures:
        from ..viz.plots import figure_names

        names += list(figure_names())
    if args.html:
        names.append("animation.html")
    if args.bag:
        names.append(RUN_BAG)
    return names


def run(args: argparse.Namespace) -> int:
    for flag in ("html", "no_figures", "bag"):
        if getattr(args, flag) and not args.out:
            raise _cli_error(f"--{flag.replace('_', '-')} needs --out DIR (it writes a file there)")
    sc = _scenario(args)
    check_memory(sc.run.duration, sc.run.rate, "--duration" if args.duration else "[run] duration")
    out = None
    if args.out:
        inputs = [args.scenario, sc.robot.urdf_path]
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


def _cli_error(message: str) -> Exception:
    from .common import CliError

    return CliError(message)


def _simulate(sc: Any, *, quiet: bool) -> Any:
    """Run the scenario with a progress bar on stderr (unless ``quiet``)."""
    from ..sim.scenario import run_scenario

    if quiet:
        return run_scenario(sc, None)
    from tqdm import tqdm

    n = int(round(sc.run.duration * sc.run.rate)) + 1
    bar = tqdm(total=n, unit="step", desc="simulate", file=sys.stderr, leave=False, mininterval=0.5)
    done = [0]

    def progress(k: int) -> None:
        bar.update(k - done[0])
        done[0] = k

    try:
        return run_scenario(sc, progress)
    finally:
        bar.close()


def _write(out: OutputDir, args: argparse.Namespace, sc: Any, result: Any, summary: Any) -> None:
    """Every output into the staging folder, the summary last."""
    from ..io.log_writing import write_log
    from ..io.results import write_json, write_timeseries

    out.path("scenario.toml").write_text(sc.to_toml(), encoding="utf-8")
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
