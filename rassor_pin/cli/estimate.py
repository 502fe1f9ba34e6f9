"""``rassor-pin estimate``: every payload link's mass from a logged run of any robot."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from typing import Any

from ..control.icl import POLICIES
from .common import (
    CliError,
    OutputDir,
    add_force_option,
    add_robot_options,
    number,
    print_json,
    urdf_argument,
)

ESTIMATE = "estimate.json"
"""Written last: it exists only if the figures before it were written."""
FIGURES = ("mass.png", "residuals.png")
"""The figures ``--out`` holds unless ``--no-figures``."""
TRACK_FILES = ("mass_track.csv", "trips.csv", "mass_track.png")
"""What ``estimate --track --out DIR`` writes (the figure last)."""
BAG = "estimate.mcap"
"""The estimate (or the track) as a bag on the log's clock, with every ``--out``."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "estimate",
        help="estimate the regolith mass from a logged run (CSV of t, q, τ)",
        description="Read a log (CSV: t_s, per joint q{i}_rad (q{i}_m for a prismatic joint), "
        "tau{i}_Nm and optionally dq{i}_rad_s; τ of row k is applied from t_k to t_k+1), replay "
        "the ICL estimator over it (without the tracking term: a log has no desired "
        "trajectory) and solve the batch least squares on the same integral data; report θ̂, "
        "every payload link's mass with its uncertainty, λ_min and the conditioning. Exit "
        "status 0 also when the log does not identify the mass (see 'identifiable' and "
        "'advice'). A ROS bag (rosbag2 folder, .mcap, .db3, ROS 1 .bag) is read as a log of its "
        "JointState topic (docs/ros2.md).",
    )
    p.add_argument(
        "log",
        metavar="LOG",
        help="the log (only read): CSV (.csv, .csv.gz), or a ROS bag (rosbag2 folder, .mcap, "
        ".db3, ROS 1 .bag)",
    )
    add_robot_options(p)
    _add_log_options(p)
    _add_bag_options(p)
    p.add_argument(
        "--policy", choices=POLICIES, default=None, help="ICL stack policy (default cumulative)"
    )
    p.add_argument("--no-icl", action="store_true", help="skip the (slower) ICL replay")
    p.add_argument(
        "--no-offsets",
        action="store_true",
        help="do not fit a constant torque offset per joint with the masses",
    )
    p.add_argument(
        "--out", metavar="DIR", help="write estimate.json, estimate.mcap, mass.png, residuals.png"
    )
    add_force_option(p)
    p.add_argument("--no-figures", action="store_true", help="with --out: no PNG figures")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (SI units)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--track",
        action="store_true",
        help="track masses that change (dig, haul, dump): the online tracker over the log, "
        "with the log's 'excavating' (or 'excavating_<link>') 0/1 columns if it has them (else "
        "changes are detected); with --out: mass_track.csv, trips.csv, mass_track.png; --json "
        "gives the trips",
    )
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


def _add_bag_options(p: argparse.ArgumentParser) -> None:
    """How a ROS bag is read: topics and the effort convention."""
    from ..io.bag_reading import EFFORT_CONVENTIONS

    p.add_argument(
        "--joint-states",
        metavar="TOPIC",
        help="a bag's sensor_msgs/msg/JointState topic (default /joint_states)",
    )
    p.add_argument(
        "--effort",
        choices=EFFORT_CONVENTIONS,
        help="a bag's JointState effort at stamp k: the torque held until stamp k+1 (held, "
        "default, as in a CSV log) or measured at stamp k over the period before (measured)",
    )
    p.add_argument(
        "--effort-topic",
        metavar="TOPIC",
        help="take the torques from a bag's std_msgs/msg/Float64MultiArray command topic (one "
        "per joint, URDF order; each held from its receive time)",
    )
    p.add_argument(
        "--excavating-topic",
        metavar="[LINK=]TOPIC",
        action="append",
        help="a bag's std_msgs/msg/Bool excavation flags, for every payload link or LINK=TOPIC "
        "per link (default /excavating/<link> or /excavating if present)",
    )


_BAG_FLAGS = {
    "joint_states": "--joint-states",
    "effort": "--effort",
    "effort_topic": "--effort-topic",
    "excavating_topic": "--excavating-topic",
}


def _bag_options(args: argparse.Namespace, is_bag: bool) -> dict[str, Any]:
    """read_bag's topic options given (refused for a CSV log)."""
    opts = {k: getattr(args, k) for k in _BAG_FLAGS if getattr(args, k) is not None}
    if opts and not is_bag:
        used = ", ".join(_BAG_FLAGS[k] for k in opts)
        raise CliError(f"{used} apply to ROS bags; {args.log} is a CSV log")
    flags = [f.split("=", 1) for f in opts.pop("excavating_topic", ())]
    if len(flags) == 1 and len(flags[0]) == 1:
        opts["excavating_topics"] = flags[0][0]
    elif flags and all(len(x) == 2 for x in flags):
        opts["excavating_topics"] = dict(flags)
    elif flags:
        raise CliError("--excavating-topic: give one TOPIC, or LINK=TOPIC for each link")
    return opts


def _robot(args: argparse.Namespace) -> Any:
    from ..model.loading import LUNAR_GRAVITY, load_model

    gravity = LUNAR_GRAVITY if args.gravity is None else args.gravity
    return load_model(
        urdf_argument(args.urdf),
        gravity,
        q_offset=args.q_offset,
        payload_links=args.payload_link,
        with_geometry=False,
    )


def _read(args: argparse.Namespace, robot: Any) -> Any:
    from ..io.bag_reading import bag_kind, read_bag
    from ..io.log_format import LogWarning
    from ..io.log_reading import ReadOptions, read_log

    is_bag = bag_kind(args.log) is not None
    bag = _bag_options(args, is_bag)
    opts = ReadOptions(
        velocity=args.velocity,
        angles=args.angles,
        max_gap_s=args.window if args.max_gap is None else args.max_gap,
        nonfinite=args.nonfinite,
        savgol_window_s=args.savgol_window,
        strict=args.strict,
    )
    progress = not (args.quiet or args.json)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)  # reported in the result's warnings
        if is_bag:
            return read_bag(args.log, robot, options=opts, progress=progress, **bag)
        fields = {f.name: getattr(opts, f.name) for f in dataclasses.fields(opts)}
        return read_log(args.log, robot, progress=progress, **fields)


def run(args: argparse.Namespace) -> int:
    inputs = [args.log, urdf_argument(args.urdf)]
    if args.track:
        return _track(args, inputs)
    out = None
    if args.out:
        names = [ESTIMATE, BAG, *(() if args.no_figures else FIGURES)]
        out = OutputDir(args.out, names, last=ESTIMATE, inputs=inputs, force=args.force)
    robot = _robot(args)
    log = _read(args, robot)
    result = _estimate(args, log, robot)
    written = []
    if out is not None:
        with out:
            from ..io.results import write_estimate
            from ..viz.log_figures import save_figures

            _write_bag(out, result, log, robot)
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


def _track(args: argparse.Namespace, inputs: list[Any]) -> int:
    """``estimate --track``: the masses through the log's changes, and the trip ledger."""
    from ..control.icl import StackPolicy
    from ..estimation.online import TrackerSettings
    from ..estimation.track import track_log
    from ..io.results import write_track

    out = None
    if args.out:
        names = [BAG, *(TRACK_FILES[:2] if args.no_figures else TRACK_FILES)]
        out = OutputDir(args.out, names, last=names[-1], inputs=inputs, force=args.force)
    robot = _robot(args)
    log = _read(args, robot)
    policy = StackPolicy(args.policy) if args.policy else None
    track = track_log(
        log,
        robot,
        excavating=log.excavating,
        settings=TrackerSettings(window=args.window),
        policy=policy,
    )
    if out is not None:
        with out:
            _write_bag(out, track, log, robot)
            write_track(track, out.staging)
            if not args.no_figures:
                from ..viz.track_figure import save_track_figure

                save_track_figure(track, out.staging)
            out.commit()
    if args.json:
        print_json({"log": str(args.log), **track.to_dict()})
    else:
        print(_track_text(args.log, track))
    return 0


def _write_bag(out: OutputDir, result: Any, log: Any, robot: Any) -> None:
    from ..io.bag_writing import write_estimate_bag

    write_estimate_bag(out.path(BAG), result, log, robot)


def _track_text(log_path: str, track: Any) -> str:
    from ..params import format_with_std

    d = track.to_dict()
    lines = [f"log: {log_path}; payload masses by {d['method']}"]
    for link, v in d["links"].items():
        now = (
            format_with_std(v["mass_kg"], v["std_kg"], "kg")
            if v["mass_kg"] is not None
            else "not identifiable"
        )
        changes = ", ".join(f"{x:.4g}" for x in v["changes_s"]) or "none"
        lines.append(f"payload {link!r} now: {now}; changes at [{changes}] s")
    if not d["trips"]:
        lines.append("trips: none")
    for trip in d["trips"]:
        status = (
            ""
            if trip.get("status", "ok") == "ok"
            else f"  [{trip['status']}: {trip.get('reason', '')}]"
        )
        lines.append(
            f"  trip {trip['trip']} ({trip['link']}): dumped at t = {trip['t_dump_s']:.4g} s: "
            f"{format_with_std(trip['dumped_kg'], trip['std_kg'], 'kg')}{status}"
        )
    return "\n".join(lines)


def _estimate(args: argparse.Namespace, log: Any, robot: Any) -> Any:
    """:func:`estimate_log` with a progress bar (unless ``--quiet``), and the note on an
    assumed gravity."""
    from ..control.gains_scaling import default_gains
    from ..control.icl import StackPolicy
    from ..dynamics.regressor import Regressor
    from ..estimation.log import estimate_log
    from ..model.loading import LUNAR_GRAVITY

    policy = StackPolicy(args.policy) if args.policy else StackPolicy()
    gains = default_gains(Regressor(robot), 1.0 / float(log.dt), window=args.window, policy=policy)
    bar = progress = None
    if not (args.quiet or args.json):
        from tqdm import tqdm

        bar = tqdm(
            total=log.n_samples,
            unit="sample",
            desc="estimate",
            file=sys.stderr,
            leave=False,
            mininterval=0.5,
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
