"""``rassor-pin estimate``: the regolith mass from a logged run (CSV)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from typing import Any

from ..control.gains import Gains
from ..control.icl import POLICIES, StackPolicy
from ..estimation.log import estimate_log
from ..io.datalog import LogWarning, read_log
from ..io.results import write_estimate
from ..model.loading import LUNAR_GRAVITY, load_model
from .common import (
    OutputDir,
    add_force_option,
    add_payload_link_option,
    add_robot_options,
    number,
    print_json,
    urdf_argument,
)

ESTIMATE = "estimate.json"
"""Written last: it exists only if the figures before it were written."""
FIGURES = ("mass.png", "residuals.png")
"""The figures ``--out`` holds unless ``--no-figures``."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "estimate",
        help="estimate the regolith mass from a logged run (CSV of t, q, τ)",
        description="Read a log (CSV with columns t_s, q1_rad, q2_rad, tau1_Nm, tau2_Nm and "
        "optionally dq1_rad_s, dq2_rad_s; τ of row k is applied from t_k to t_k+1), replay "
        "the ICL estimator over it (without the tracking term: a log has no desired "
        "trajectory) and solve the batch least squares on the same integral data; report θ̂, "
        "the regolith mass of every estimator with its uncertainty, λ_min and the "
        "conditioning. Exit status 0 also when the log does not identify the mass (see "
        "'identifiable' and 'advice').",
    )
    p.add_argument("log", metavar="LOG.csv", help="the log (only read)")
    add_robot_options(p)
    _add_log_options(p)
    p.add_argument(
        "--policy", choices=POLICIES, default=None, help="ICL stack policy (default cumulative)"
    )
    p.add_argument("--no-icl", action="store_true", help="skip the (slower) ICL replay")
    p.add_argument(
        "--no-offsets",
        action="store_true",
        help="do not fit a constant torque offset per joint in the stack-based estimators",
    )
    p.add_argument("--out", metavar="DIR", help="write estimate.json, mass.png, residuals.png")
    add_force_option(p)
    p.add_argument("--no-figures", action="store_true", help="with --out: no PNG figures")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (SI units)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--track",
        action="store_true",
        help="track a mass that changes (dig, haul, dump): the online tracker over the log, "
        "with the log's 'excavating' 0/1 column if it has one (else changes are detected); "
        "with --out: mass_track.csv, trips.csv, mass_track.png; --json gives the trips",
    )
    add_payload_link_option(p, "reads q{i}_rad, dq{i}_rad_s (optional), tau{i}_Nm for i = 1…N")
    p.set_defaults(func=run)


def _add_log_options(p: argparse.ArgumentParser) -> None:
    """How the log is read: window, velocity, units, gaps, non-finite cells."""
    time_s = number("a time [s]", low=0.0)
    p.add_argument(
        "--window",
        metavar="S",
        type=time_s,
        default=0.2,
        help="integral window Δt [s] (default 0.2, the paper's); also the largest gap bridged",
    )
    p.add_argument(
        "--velocity",
        choices=("auto", "log", "savgol"),
        default="auto",
        help="q̇ from the log's dq columns (log), from q by Savitzky–Golay (savgol), or the "
        "columns if present (auto, default)",
    )
    p.add_argument(
        "--savgol-window",
        metavar="S",
        type=time_s,
        default=0.051,
        help="Savitzky–Golay window for q̇ [s] (default 0.051; longer for noisier angles)",
    )
    p.add_argument(
        "--angles",
        choices=("rad", "deg"),
        default="rad",
        help="unit of the log's angle and rate columns (default rad; deg converts)",
    )
    p.add_argument(
        "--max-gap",
        metavar="S",
        type=time_s,
        default=None,
        help="split the log at time gaps longer than this [s] (default: the window)",
    )
    p.add_argument(
        "--nonfinite",
        choices=("error", "split"),
        default="error",
        help="NaN/inf cells: refuse the log (error, default) or cut those rows out (split)",
    )
    p.add_argument("--strict", action="store_true", help="treat the log's warnings as errors")


def run(args: argparse.Namespace) -> int:
    log_path = args.log  # read_log names a folder, FIFO or device given as the log
    urdf = urdf_argument(args.urdf)
    if args.payload_link:
        from ..model.loading import urdf_path
        from .general import run_estimate

        g = LUNAR_GRAVITY if args.gravity is None else args.gravity
        return run_estimate(log_path, urdf or urdf_path(), args.payload_link, gravity=g,
                            as_json=args.json)  # fmt: skip
    if args.track:
        return _track(args, log_path, urdf)
    out = None
    if args.out:
        names = [ESTIMATE, *(() if args.no_figures else FIGURES)]
        out = OutputDir(args.out, names, last=ESTIMATE, inputs=[log_path, urdf], force=args.force)
    gravity = LUNAR_GRAVITY if args.gravity is None else args.gravity
    robot = load_model(urdf, gravity, q_offset=args.q_offset or (0.0, 0.0), with_geometry=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)  # reported in the result's warnings
        log = read_log(
            log_path,
            velocity=args.velocity,
            angles=args.angles,
            max_gap_s=args.window if args.max_gap is None else args.max_gap,
            nonfinite=args.nonfinite,
            savgol_window_s=args.savgol_window,
            strict=args.strict,
        )
    result = _estimate(args, log, robot)
    written = []
    if out is not None:
        with out:
            from ..viz.log_figures import save_figures

            write_estimate(result, out.staging, None if args.no_figures else save_figures)
            written = out.commit()
    for w in result.warnings:
        print(f"rassor-pin estimate: warning: {w}", file=sys.stderr)
    if args.json:
        print_json(result.to_dict())
    else:
        print(result.text())
        if written:
            print(f"files written to {args.out}/: {', '.join(p.name for p in written)}")
    return 0


TRACK_FILES = ("mass_track.csv", "trips.csv", "mass_track.png")
"""What ``estimate --track --out DIR`` writes (the figure last)."""


def _track(args: argparse.Namespace, log_path: str, urdf: str | None) -> int:
    """``estimate --track``: the mass through the log's changes, and the trip ledger."""
    from ..estimation.track import track_log
    from ..io.datalog import read_excavating
    from ..io.results import write_track

    out = None
    if args.out:
        names = list(TRACK_FILES[:2] if args.no_figures else TRACK_FILES)
        out = OutputDir(args.out, names, last=names[-1], inputs=[log_path, urdf], force=args.force)
    gravity = LUNAR_GRAVITY if args.gravity is None else args.gravity
    robot = load_model(urdf, gravity, q_offset=args.q_offset or (0.0, 0.0), with_geometry=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        log = read_log(log_path, velocity=args.velocity, angles=args.angles, strict=args.strict)
    flags = read_excavating(log_path, log)
    track = track_log(log, robot, excavating=flags)
    if out is not None:
        with out:
            write_track(track, out.staging)
            if not args.no_figures:
                from ..viz.track_figure import save_track_figure

                save_track_figure(track, out.staging)
            out.commit()
    if args.json:
        print_json({"log": str(log_path), **track.to_dict()})
    else:
        print(_track_text(log_path, track))
    return 0


def _track_text(log_path: str, track: Any) -> str:
    d = track.to_dict()
    lines = [f"log: {log_path}; changes ({d['method']}) at {d['changes_s']} s"]
    if d["m_reg_hat_kg"] is not None:
        from ..params import format_with_std

        lines.append(
            f"regolith mass now: {format_with_std(d['m_reg_hat_kg'], d['m_reg_std_kg'], 'kg')}"
        )
    for trip in d["trips"]:
        lines.append(
            f"  trip {trip['trip']}: dumped at t = {trip['t_dump_s']:.4g} s: "
            f"{trip['dumped_kg']:.4f} ± {trip['std_kg']:.4f} kg"
        )
    return "\n".join(lines)


def _estimate(args: argparse.Namespace, log: Any, robot: Any) -> Any:
    """:func:`estimate_log` with a progress bar (unless ``--quiet``), and the note on an
    assumed gravity."""
    gains = Gains() if args.policy is None else Gains(policy=StackPolicy(args.policy))
    bar = None
    progress = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(
            total=log.n_samples,
            unit="sample",
            desc="estimate",
            file=sys.stderr,
            leave=False,
            mininterval=0.5,
            disable=None,  # off when stderr is not a terminal
        )
        done = [0]

        def progress(k: int) -> None:
            bar.update(k - done[0])
            done[0] = k

    try:
        result = estimate_log(
            log,
            robot,
            window=args.window,
            gains=gains,
            run_icl=not args.no_icl,
            tau_offsets=not args.no_offsets,
            progress=progress,
        )
    finally:
        if bar is not None:
            bar.close()
    if args.gravity is None:
        extra = (
            f"gravity g = {LUNAR_GRAVITY} m/s² (lunar, the default) was assumed: pass "
            "--gravity 9.81 for a log recorded on Earth",
        )
        result = dataclasses.replace(result, notes=result.notes + extra)
    return result
