"""``rassor-pin excite``: design a trajectory that identifies the payload masses from the start.

One design for every robot (:func:`rassor_pin.design.design_excitation`); it writes a scenario
that starts on the trajectory at rest ([initial] q = q_d(0), dq = 0). With ``--out S.toml`` the
report goes to stdout and the scenario to S.toml (atomically); without it stdout is the
scenario itself with the report as TOML comments at its top (``rassor-pin excite > S.toml``).
``--json`` prints one JSON object (report, scenario mapping, files written) instead. Inputs are
never written: an output naming the URDF is refused, with or without ``--force``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import RassorError
from .common import (
    CliError,
    add_force_option,
    add_robot_options,
    check_output_file,
    number,
    print_json,
    write_file_atomically,
)

__all__ = ["MAX_HARMONICS", "register", "run", "scenario_document"]

MAX_HARMONICS = 8
"""Most harmonics the search takes (its cost grows with their number)."""
RUN_RATE_HZ = 1000.0
"""[run] rate of the scenario written [Hz] (the paper's controller)."""
MIN_RUN_DURATION_S = 10.0
"""[run] duration of the scenario written, at least [s] (default: max(this, horizon))."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "excite",
        help="design a trajectory that identifies the regolith mass from the start",
        description="Optimise an offset + sum-of-cosines trajectory inside the robot's position, "
        "velocity, acceleration and effort limits (and linear bands: §V's arm range and drum tilt "
        "for the paper's robot) that identifies every payload mass from the start, scored by the "
        "predicted σ of each mass under unit torque noise; write a scenario that starts on it at "
        "rest. Without --out the scenario is printed, the report as TOML comments.",
    )
    add_robot_options(p)
    arg = p.add_argument
    arg("--q1-range", metavar=("LO", "HI"), type=number("an arm angle [deg]"), nargs=2,
        help="paper's robot only: arm angle band [deg] (default §V's 52 63)")  # fmt: skip
    arg("--drum-tilt", metavar="DEG", type=number("an angle [deg]"),
        help="paper's robot only: largest |q1 + q2 + 90°| [deg] (default §V's 5.5)")  # fmt: skip
    arg("--no-bands", action="store_true",
        help="drop the paper robot's §V bands (only the URDF's limits)")  # fmt: skip
    arg("--band", metavar="C1,…,CN:LO,HI", action="append",
        help="an extra band LO <= Σ Ci qi <= HI [rad or m] (repeatable)")  # fmt: skip
    arg("--max-accel", metavar="A", type=number("an acceleration", low=0.0), nargs="+",
        help="largest |q̈_i| [rad/s² or m/s²], one or one per joint (default 5)")  # fmt: skip
    arg("--usage", metavar="F", type=number("a fraction", low=0.0, high=1.0),
        help="fraction of the URDF's position range, velocity and effort limits the "
        "trajectory may use (default 0.9)")  # fmt: skip
    arg("--horizon", metavar="S", type=number("a time [s]", low=0.0),
        help="the score is the σ after this much data [s] (default 5)")  # fmt: skip
    arg("--harmonics", metavar="K", type=int,
        help=f"cosines per joint, 1 to {MAX_HARMONICS} (default 3; --fast 2)")  # fmt: skip
    arg("--seed", metavar="N", type=int, default=0, help="seed of the search")
    arg("--fast", action="store_true",
        help="a quick search (seconds): two base frequencies, one start each")  # fmt: skip
    arg("--duration", metavar="S", type=number("a time [s]", low=0.0),
        help=f"[run] duration of the scenario [s] (default max(horizon, "
        f"{MIN_RUN_DURATION_S:g}))")  # fmt: skip
    arg("--out", metavar="FILE.toml", help="write the scenario here (atomically)")
    arg("--plot", metavar="FILE.png", help="draw the trajectory, its limits and σ(t)")
    add_force_option(p)
    arg("--json", action="store_true", help="one JSON object on stdout")
    arg("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _urdf_file(value: str | None) -> Path:
    from ..model.files import resolve_urdf

    path = resolve_urdf(value)
    if not path.is_file():
        msg = "no such file (nor a shipped URDF of that name); give the path of a .urdf file"
        raise CliError(f"--urdf {value}: {msg}")
    return path


def _check_arguments(args: argparse.Namespace, urdf: Path) -> None:
    if args.harmonics is not None and not 1 <= args.harmonics <= MAX_HARMONICS:
        raise CliError(f"--harmonics {args.harmonics}: give 1 to {MAX_HARMONICS}")
    if args.seed < 0:
        raise CliError(f"--seed {args.seed}: give a seed >= 0")
    if args.no_bands and (args.q1_range is not None or args.drum_tilt is not None):
        msg = "drops the §V bands that --q1-range / --drum-tilt set: give one or the other"
        raise CliError(f"--no-bands {msg}")
    if args.plot is not None and Path(args.plot).suffix.lower() != ".png":
        raise CliError(f"--plot {args.plot}: the figure is a PNG; give a name ending in .png")
    if args.out and args.plot and Path(args.out).resolve() == Path(args.plot).resolve():
        raise CliError(f"--out and --plot both name {args.out}: give two files")
    for flag, path, other in (("--out", args.out, args.plot), ("--plot", args.plot, args.out)):
        folder = Path(path).parent if path is not None else Path()
        if str(folder) and not folder.exists():
            raise CliError(
                f"{flag} {path}: the folder {folder} does not exist; create it first "
                f"(mkdir -p {folder}) or choose another path"
            )
        check_output_file(path, flag, inputs=[str(urdf), other], force=args.force)


def _parse_band(text: str, n: int) -> Any:
    from ..design import LinearBand

    try:
        coeffs, bounds = text.split(":")
        c = [float(v) for v in coeffs.split(",")]
        lo, hi = (float(v) for v in bounds.split(","))
    except ValueError:
        raise CliError(
            f"--band {text!r}: write C1,…,CN:LO,HI (one coefficient per joint, "
            f"{n} here), e.g. --band {','.join(['1'] + ['0'] * (n - 1))}:-0.5,0.5"
        ) from None
    if len(c) != n:
        msg = f"{len(c)} coefficients for a robot of {n} joints; give one per joint"
        raise CliError(f"--band {text!r}: {msg}")
    try:
        return LinearBand(tuple(c), lo, hi, f"band {text}")
    except RassorError as exc:
        raise CliError(f"--band {text!r}: {exc}") from None


def _robot(args: argparse.Namespace, urdf: Path) -> Any:
    """The robot, each refusal naming the option it comes from."""
    from ..exceptions import NonPhysicalParameterError, UrdfError
    from ..model.loading import LUNAR_GRAVITY, check_gravity, load_model

    g = LUNAR_GRAVITY if args.gravity is None else args.gravity
    try:
        check_gravity(g)
        return load_model(
            urdf, g, payload_links=args.payload_link, q_offset=args.q_offset, with_geometry=False
        )
    except NonPhysicalParameterError as exc:
        if exc.name == "q_offset":
            raise CliError(f"--q-offset {' '.join(map(str, args.q_offset))}: {exc}") from None
        if exc.name == "gravity":
            raise CliError(f"--gravity {args.gravity}: {exc}") from None
        raise
    except UrdfError as exc:
        if args.payload_link and "payload" in str(exc):
            raise CliError(f"--payload-link {' '.join(args.payload_link)}: {exc}") from None
        raise


def _limits(args: argparse.Namespace, robot: Any) -> Any:
    from ..design import DEFAULT_MAX_ACCEL, DEFAULT_USAGE, design_limits, paper_bands
    from ..design.limits import PAPER_DRUM_TILT_DEG, PAPER_Q1_RANGE_DEG

    flags = {"--q1-range": args.q1_range, "--drum-tilt": args.drum_tilt}
    flags["--no-bands"] = args.no_bands or None
    paper_flags = [f for f, v in flags.items() if v is not None]
    if robot.paper is None and paper_flags:
        raise CliError(
            f"{paper_flags[0]}: {robot.name} is not the paper's two-joint arm + drum, so it has "
            "no §V bands; give a band on its joints with --band C1,…,CN:LO,HI"
        )
    bands: list[Any] = []
    if robot.paper is not None and not args.no_bands:
        q1 = args.q1_range if args.q1_range is not None else PAPER_Q1_RANGE_DEG
        tilt = args.drum_tilt if args.drum_tilt is not None else PAPER_DRUM_TILT_DEG
        try:
            bands += paper_bands(q1, tilt)
        except RassorError as exc:
            if getattr(exc, "name", "") == "q1_range":
                raise CliError(f"--q1-range {' '.join(f'{v:g}' for v in q1)}: {exc}") from None
            raise CliError(f"--drum-tilt {tilt:g}: {exc}") from None
    bands += [_parse_band(b, robot.nv) for b in args.band or ()]
    accel = args.max_accel if args.max_accel is not None else [DEFAULT_MAX_ACCEL]
    if len(accel) not in (1, robot.nv):
        msg = f"{len(accel)} values for {robot.nv} joints; give one, or one per joint"
        raise CliError(f"--max-accel: {msg}")
    usage = args.usage if args.usage is not None else DEFAULT_USAGE
    return design_limits(
        robot, bands=bands, max_accel=accel[0] if len(accel) == 1 else accel, usage=usage
    )


def _settings(args: argparse.Namespace) -> Any:
    from ..design import DesignSettings

    base = DesignSettings.fast() if args.fast else DesignSettings()
    changes = {"seed": args.seed, "horizon": args.horizon, "harmonics": args.harmonics}
    try:
        return dataclasses.replace(base, **{k: v for k, v in changes.items() if v is not None})
    except ValueError as exc:
        raise CliError(f"--horizon {args.horizon}: {exc}") from None


def scenario_document(
    result: Any, robot: Any, *, duration: float, urdf: str | None, q_offset: Any = None
) -> dict[str, Any]:
    """The scenario that starts on the design at rest: [robot] (URDF, gravity, payload links,
    q_offset if given), [initial] q = q_d(0), dq = q̇_d(0) = 0, [trajectory], [run]."""
    traj = result.trajectory
    q0, dq0, _ = traj(0.0)
    rob: dict[str, Any] = {} if urdf is None else {"urdf": urdf}
    rob |= {"gravity": float(robot.gravity), "payload_links": list(result.links)}
    if q_offset is not None:
        rob["q_offset"] = [float(v) for v in q_offset]
    return {
        "robot": rob,
        "initial": {"q": [float(v) for v in q0], "dq": [float(v) for v in dq0]},
        "trajectory": traj.to_dict(),
        "run": {"duration": float(duration), "rate": RUN_RATE_HZ},
    }


def _urdf_entry(urdf: Path) -> str:
    """A shipped URDF by its bare name (portable), any other by its absolute path."""
    from ..model.files import urdf_path

    shipped = urdf_path(urdf.name)
    return urdf.name if shipped.is_file() and shipped.resolve() == urdf.resolve() else str(urdf)


def _toml(doc: dict[str, Any], header: list[str]) -> str:
    import tomli_w

    return "".join(f"# {line}".rstrip() + "\n" for line in header) + tomli_w.dumps(doc)


def _fmt(x: float) -> str:
    return "∞" if not math.isfinite(x) else f"{x:.3g}"


def _limit_rows(result: Any, robot: Any) -> list[str]:
    rep = result.report
    lines = [f"  {'joint':<22s}{'speed':>9s}{'accel':>9s}{'effort':>9s}{'position margin':>17s}"]
    for j, unit in zip(robot.joint_names, robot.joint_units, strict=True):
        cells = [
            f"{100 * (rep.worst[f'{k} {j}'] / rep.limit[f'{k} {j}']):7.1f}%"
            if math.isfinite(rep.limit[f"{k} {j}"])
            else "   —"
            for k in ("speed", "accel", "effort")
        ]
        lines.append(
            f"  {j:<22s} {cells[0]:>8s} {cells[1]:>8s} {cells[2]:>8s} "
            f"{rep.margins[f'position {j}']:>12.4g} {unit}"
        )
    for b in result.limits.bands:
        margin = rep.margins[f"band {b.name}"]
        lines.append(f"  band {b.name}: [{b.lower:.5g}, {b.upper:.5g}], margin {margin:.3g}")
    ok = "yes" if rep.ok else "NO " + str(sorted(rep.violations()))
    return [*lines, f"  every limit held on {rep.samples} samples of one period: {ok}"]


def _report(result: Any, robot: Any, wall: float, written: dict[str, str]) -> list[str]:
    ex, s = result.excitation, result.series
    lines = [
        f"robot {robot.name}: {robot.nv} joints {list(robot.joint_names)}, g = {robot.gravity:g} "
        f"m/s², payload links {list(result.links)}",
        f"trajectory: {s.harmonics} cosines per joint on ω0 = {s.omega:.4g} rad/s (period "
        f"{s.period:.3g} s); design {wall:.1f} s, {result.solves} local optimisations, "
        f"{result.evaluations} evaluations, seed {result.settings.seed}"
        + (f", shrunk ×{result.shrink:.3f}" if result.shrink < 1 else ""),
        f"predicted σ of each payload mass after {ex.horizon:g} s along q = q_d (1 kHz ICL "
        "stack, unit torque noise per 1 kHz sample, torque offsets fitted alongside):",
    ]
    for link, m in zip(result.links, ex.nominal_masses, strict=True):
        sig = result.sigma[link]
        lines.append(
            f"  {link:<22s} URDF mass {m:.4g} kg   σ {_fmt(sig)} kg per N·m "
            f"({_fmt(100 * sig / m) if m > 0 else '—'} % per N·m)"
        )
    q0, dq0, _ = result.trajectory(0.0)
    return [
        *lines,
        f"  identifiable from t = {_fmt(ex.identifiable_from or math.inf)} s; "
        f"λ_min of the payload block {ex.lambda_min[-1]:.3g}",
        f"limits used (fraction {result.limits.usage:g} of the URDF's):",
        *_limit_rows(result, robot),
        f"starts at rest on the trajectory: q(0) = {np.round(q0, 6).tolist()}, "
        f"max |q̇(0)| = {np.abs(dq0).max():.2g}",
        *(f"wrote {k}: {v}" for k, v in written.items()),
    ]


def _json(
    result: Any, robot: Any, doc: dict[str, Any], wall: float, written: dict[str, str]
) -> dict[str, Any]:
    rep = result.report
    rob = {"urdf": str(robot.urdf_path), "joints": list(robot.joint_names)}
    design = {"wall_s": wall, "solves": result.solves, "evaluations": result.evaluations}
    design |= {"objective": result.objective, "shrink": result.shrink}
    return {
        "robot": rob | {"gravity_m_s2": robot.gravity, "payload_links": list(result.links)},
        "limits": result.limits.to_dict(),
        "excitation": result.excitation.to_dict(),
        "limits_ok": rep.ok,
        "margins": rep.margins,
        "fraction_used": rep.fraction_used(),
        "base_frequency_rad_s": result.series.omega,
        "harmonics": result.series.harmonics,
        "design": design | {"scan": [list(v) for v in result.scan], "seed": result.settings.seed},
        "scenario": doc,
        "written": written,
    }


def run(args: argparse.Namespace) -> int:
    urdf = _urdf_file(args.urdf)
    _check_arguments(args, urdf)
    robot = _robot(args, urdf)
    limits, settings = _limits(args, robot), _settings(args)
    duration = max(settings.horizon, MIN_RUN_DURATION_S) if args.duration is None else args.duration
    if not duration > 2 * settings.window:
        raise CliError(f"--duration {duration:g}: give more than 2 Δt = {2 * settings.window:g} s")
    from tqdm import tqdm

    from ..design import design_excitation

    start = time.perf_counter()
    bar = tqdm(total=settings.solves, desc="excite: local optimisations", unit="solve",
               file=sys.stderr, leave=False, disable=args.quiet)  # fmt: skip
    with bar:
        result = design_excitation(
            robot, args.payload_link, limits, settings, progress=lambda d, _: bar.update(d - bar.n)
        )
    wall = time.perf_counter() - start
    doc = scenario_document(
        result, robot, duration=duration, urdf=_urdf_entry(urdf), q_offset=args.q_offset
    )
    written: dict[str, str] = {}
    if args.plot:
        from ..design.figure import write_design_figure

        write_file_atomically(Path(args.plot), lambda p: write_design_figure(p, result, robot))
        written["plot"] = str(args.plot)
    if args.out:
        header = ["written by `rassor-pin excite`: starts at rest on an exciting trajectory"]
        text = _toml(doc, header + _report(result, robot, wall, {}))
        write_file_atomically(Path(args.out), lambda p: p.write_text(text, encoding="utf-8"))
        written["scenario"] = str(args.out)
    if args.json:
        print_json(_json(result, robot, doc, wall, written))
    elif args.out:
        print("\n".join(_report(result, robot, wall, written)))
    else:
        header = ["written by `rassor-pin excite`", *_report(result, robot, wall, written)]
        sys.stdout.write(_toml(doc, header))
    return 0
