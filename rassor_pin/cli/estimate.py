"""``rassor-pin estimate``: every payload link's mass from a logged run (CSV or ROS bag) of any
robot, or (``--track``) the masses through its digs and dumps."""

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
        help="estimate the payload masses from a logged run (CSV of t, q, τ, or a ROS bag)",
        description="Read a log (CSV: t_s, per joint q{i}_rad (q{i}_m for a prismatic joint), "
        "tau{i}_Nm and optionally dq{i}_rad_s; τ of row k is applied from t_k to t_k+1; or a ROS "
        "bag of sensor_msgs/msg/JointState, docs/ros2.md), replay the ICL estimator over it "
        "(without the tracking term) and solve the batch least squares on the same integral "
        "data; report θ̂, every payload link's mass with its uncertainty, λ_min and the "
        "conditioning. Exit status 0 also when the log does not identify the mass (see "
        "'identifiable' and 'advice').",
    )
    arg = p.add_argument
    arg("log", metavar="LOG", help="the log (only read): .csv, .csv.gz, or a ROS bag (rosbag2 "
        "folder, .mcap, .db3, ROS 1 .bag)")  # fmt: skip
    add_robot_options(p)
    _add_log_options(p)
    _add_bag_options(p)
    arg("--policy", choices=POLICIES, help="ICL stack policy (default cumulative)")
    arg("--no-icl", action="store_true", help="skip the (slower) ICL replay")
    arg("--no-offsets", action="store_true",
        help="do not fit a constant torque offset per joint with the masses")  # fmt: skip
    arg("--out", metavar="DIR", help="write estimate.json, estimate.mcap and the figures")
    add_force_option(p)
    arg("--no-figures", action="store_true", help="with --out: no PNG figures")
    arg("--json", action="store_true", help="one JSON object on stdout (SI units)")
    arg("--quiet", action="store_true", help="no progress bar")
    arg("--track", action="store_true",
        help="track masses that change (dig, haul, dump) with the online tracker, using the "
        "log's excavation flags if it has them (else changes are detected); with --out: "
        "mass_track.csv, trips.csv, mass_track.png, estimate.mcap")  # fmt: skip
    p.set_defaults(func=run)


def _add_log_options(p: argparse.ArgumentParser) -> None:
    """How the log is read: window, velocity, units, gaps, non-finite cells."""
    time_s, arg = number("a time [s]", low=0.0), p.add_argument
    arg(
        "--window",
        metavar="S",
        type=time_s,
        default=0.2,
        help="integral window Δt [s] (default 0.2, the paper's); also the largest gap bridged",
    )
    arg(
        "--velocity",
        choices=("auto", "log", "savgol"),
        default="auto",
        help="q̇ from the log's rates (log), from q by Savitzky–Golay (savgol), or the rates "
        "if present (auto, default)",
    )
    arg(
        "--savgol-window",
        metavar="S",
        type=time_s,
        default=0.051,
        help="Savitzky–Golay window for q̇ [s] (default 0.051; longer for noisier angles)",
    )
    arg(
        "--angles",
        choices=("rad", "deg"),
        default="rad",
        help="unit of a CSV log's angle and rate columns (default rad; deg converts)",
    )
    arg(
        "--max-gap",
        metavar="S",
        type=time_s,
        help="split the log at time gaps longer than this [s] (default: the window)",
    )
    arg(
        "--nonfinite",
        choices=("error", "split"),
        default="error",
        help="NaN/inf values: refuse the log (error, default) or cut those rows out (split)",
    )
    arg("--strict", action="store_true", help="treat the log's warnings as errors")  # fmt: skip


_BAG_FLAGS = {
    "joint_states": "--joint-states",
    "effort": "--effort",
    "effort_topic": "--effort-topic",
    "excavating_topic": "--excavating-topic",
}


def _add_bag_options(p: argparse.ArgumentParser) -> None:
    """How a ROS bag is read: topics and the effort convention."""
    from ..io.bag_reading import EFFORT_CONVENTIONS

    arg = p.add_argument
    arg(
        "--joint-states",
        metavar="TOPIC",
        help="a bag's sensor_msgs/msg/JointState topic (default /joint_states)",
    )
    arg(
        "--effort",
        choices=EFFORT_CONVENTIONS,
        help="a bag's JointState effort at stamp k: the torque held until stamp k+1 (held, "
        "default, as in a CSV log) or measured at stamp k over the period before (measured)",
    )
    arg(
        "--effort-topic",
        metavar="TOPIC",
        help="take the torques from a bag's std_msgs/msg/Float64MultiArray command topic (one "
        "per joint, URDF order; each held from its receive time)",
    )
    arg("--excavating-topic", metavar="[LINK=]TOPIC", action="append",
        help="a bag's std_msgs/msg/Bool excavation flags, for every payload link or LINK=TOPIC "
        "per link (default /excavating/<link> or /excavating if present)")  # fmt: skip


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


def _robot_and_log(args: argparse.Namespace) -> tuple[Any, Any]:
    """The robot of the robot options, and the log (a CSV or a bag) read for it."""
    from ..io.bag_reading import bag_kind, read_bag
    from ..io.log_format import LogWarning
    from ..io.log_reading import ReadOptions, read_log
    from ..model.loading import LUNAR_GRAVITY, load_model

    g = LUNAR_GRAVITY if args.gravity is None else args.gravity
    robot = load_model(urdf_argument(args.urdf), g, q_offset=args.q_offset,
                       payload_links=args.payload_link, with_geometry=False)  # fmt: skip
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
            return robot, read_bag(args.log, robot, options=opts, progress=progress, **bag)
        fields = {f.name: getattr(opts, f.name) for f in dataclasses.fields(opts)}
        return robot, read_log(args.log, robot, progress=progress, **fields)


def run(args: argparse.Namespace) -> int:
    inputs = [args.log, urdf_argument(args.urdf)]
    if args.track:
        names = [BAG, *(TRACK_FILES[:2] if args.no_figures else TRACK_FILES)]
    else:
        names = [BAG, *(() if args.no_figures else FIGURES), ESTIMATE]
    out = None
    if args.out:
        out = OutputDir(args.out, names, last=names[-1], inputs=inputs, force=args.force)
    robot, log = _robot_and_log(args)
    result = _track(args, log, robot) if args.track else _estimate(args, log, robot)
    if out is not None:
        from ..io.bag_writing import write_estimate_bag

        with out:
            write_estimate_bag(out.path(BAG), result, log, robot)
            if args.track:
                from ..io.results import write_track

                write_track(result, out.staging)
                if not args.no_figures:
                    from ..viz.track_figure import save_track_figure

                    save_track_figure(result, out.staging)
            else:
                from ..io.results import write_estimate
                from ..viz.log_figures import save_figures

                write_estimate(result, out.staging, None if args.no_figures else save_figures)
            written = out.commit()
    for w in () if args.track else result.warnings:
        print(f"rassor-pin estimate: warning: {w}", file=sys.stderr)
    if args.json:
        print_json({"log": str(args.log), **result.to_dict()} if args.track else result.to_dict())
        return 0
    print(_track_text(args.log, result) if args.track else result.text())
    if out is not None and not args.track:
        print(f"files written to {args.out}/: {', '.join(p.name for p in written)}")
    return 0


def _track(args: argparse.Namespace, log: Any, robot: Any) -> Any:
    """``--track``: the masses through the log's changes, and the trip ledger."""
    from ..control.icl import StackPolicy
    from ..estimation.online import TrackerSettings
    from ..estimation.track import track_log

    policy = StackPolicy(args.policy) if args.policy else None
    settings = TrackerSettings(window=args.window)
    return track_log(log, robot, excavating=log.excavating, settings=settings, policy=policy)


def _track_text(log_path: str, track: Any) -> str:
    from ..params import format_with_std

    d = track.to_dict()
    lines = [f"log: {log_path}; payload masses by {d['method']}"]
    for link, v in d["links"].items():
        now = "not identifiable"
        if v["mass_kg"] is not None:
            now = format_with_std(v["mass_kg"], v["std_kg"], "kg")
        changes = ", ".join(f"{x:.4g}" for x in v["changes_s"]) or "none"
        lines.append(f"payload {link!r} now: {now}; changes at [{changes}] s")
    for trip in d["trips"] or [None]:
        if trip is None:
            lines.append("trips: none")
            continue
        ok = trip.get("status", "ok") == "ok"
        status = "" if ok else f"  [{trip['status']}: {trip.get('reason', '')}]"
        lines.append(
            f"  trip {trip['trip']} ({trip['link']}): dumped at t = {trip['t_dump_s']:.4g} s: "
            f"{format_with_std(trip['dumped_kg'], trip['std_kg'], 'kg')}{status}"
        )
    return "\n".join(lines)


def _estimate(args: argparse.Namespace, log: Any, robot: Any) -> Any:
    """:func:`estimate_log` with a progress bar (unless ``--quiet``), and the note on an
    assumed gravity."""
    from tqdm import tqdm

    from ..control.gains_scaling import default_gains
    from ..control.icl import StackPolicy
    from ..dynamics.regressor import Regressor
    from ..estimation.log import estimate_log
    from ..model.loading import LUNAR_GRAVITY

    policy = StackPolicy(args.policy) if args.policy else StackPolicy()
    gains = default_gains(Regressor(robot), 1.0 / float(log.dt), window=args.window, policy=policy)
    with tqdm(total=log.n_samples, unit="sample", desc="estimate", file=sys.stderr, leave=False,
              mininterval=0.5, disable=args.quiet or args.json) as bar:  # fmt: skip
        result = estimate_log(log, robot, window=args.window, gains=gains,
                              run_icl=not args.no_icl, tau_offsets=not args.no_offsets,
                              progress=lambda k: bar.update(k - bar.n))  # fmt: skip
    if args.gravity is None:
        extra = (
            f"gravity g = {LUNAR_GRAVITY} m/s² (lunar, the default) was assumed: pass "
            "--gravity 9.81 for a log recorded on Earth",
        )
        result = dataclasses.replace(result, notes=result.notes + extra)
    return result
