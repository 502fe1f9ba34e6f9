"""A ROS bag against the same data as CSV: time and peak memory of ``estimate`` and ``--track``.

The data (default: one hour at 1 kHz, 3.6 M samples) is the shipped robot along a sum of
cosines (:data:`MOTION`; exact q, q̇, q̈), its torque Pinocchio's inverse dynamics at each period's
midpoint (the torque held over the period, to O(h²)), with seeded sensor noise (σ_q 1e-4 rad,
σ_q̇ 1e-3 rad/s, σ_τ 0.01 N·m). It is written once as a CSV log
(:func:`rassor_pin.io.log_writing.write_log_arrays`) and once as an MCAP bag of
``sensor_msgs/msg/JointState`` (:func:`rassor_pin.io.bag_writing.write_joint_states`) in a
temporary folder. Each job runs in a fresh child process: read the file
(:func:`~rassor_pin.io.log_reading.read_log` or :func:`~rassor_pin.io.bag_reading.read_bag`),
then :func:`~rassor_pin.estimation.log.estimate_log` or
:func:`~rassor_pin.estimation.track.track_log`; a 3 s file of each kind is read and estimated
first, so that imports and compilation are outside the figures. Jobs run CSV, bag, bag, CSV
(one run, interleaved, so that the machine's load falls on both routes). Printed per job: the
read and total wall time, the peak RSS above the RSS after the warm-up (after the read, and in
all), the mass; then the ratios bag / CSV and peak memory / bag size. ``--read-only`` times and
measures the readers alone, on data written fast (τ without dynamics), for bags longer than the
estimate jobs allow here. Not a test.

    python benchmarks/bench_bag.py [--duration 3600] [--quick] [--read-only]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RATE_HZ = 1000.0
QUICK_S = 60.0
"""--quick: a minute of data (CI scale)."""
WARM_S = 3.0
NOISE = (1e-4, 1e-3, 0.01)
"""σ of q [rad], q̇ [rad/s], τ [N·m]."""
BLOCK = 200_000
"""Samples synthesized at a time."""
SEED = 20240521
MOTION = ((1.0, (0.3, 1.1, 0.0), (0.15, 2.3, 0.5)), (-2.6, (0.8, 0.7, 0.0), (0.3, 1.9, 1.0)))
"""(offset, (A, ω, φ) …) per joint: arm and drum swing through large angles at incommensurate
frequencies, exciting every parameter (the paper's slow §V motion alone does not)."""
JOBS = (("csv", "estimate"), ("bag", "estimate"), ("bag", "track"), ("csv", "track"))
READ_JOBS = (("csv", "read"), ("bag", "read"))
"""--read-only: the readers alone, on data without dynamics (τ noise only: fast to write)."""


def synthesize(duration: float, dynamics: bool = True) -> tuple[np.ndarray, ...]:
    """t, q, q̇, τ of the robot along :data:`MOTION` (module docstring; τ noise only unless
    ``dynamics``)."""
    from rassor_pin.control.trajectory import CosineTrajectory
    from rassor_pin.dynamics.regressor import Regressor
    from rassor_pin.model.loading import load_model

    robot = load_model(with_geometry=False)
    offsets = [joint[0] for joint in MOTION]
    reg, traj = Regressor(robot), CosineTrajectory.from_terms(offsets, *[j[1:] for j in MOTION])
    rng = np.random.default_rng(SEED)
    n, h = int(round(duration * RATE_HZ)), 1.0 / RATE_HZ
    t = np.arange(n) * h
    q, dq, tau = (np.empty((n, robot.nv)) for _ in range(3))
    for a in range(0, n, BLOCK):
        b = min(n, a + BLOCK)
        q[a:b], dq[a:b], _ = traj.evaluate(t[a:b])
        qm, dqm, ddqm = traj.evaluate(t[a:b] + h / 2)
        tau[a:b] = [reg.rnea(*x) for x in zip(qm, dqm, ddqm, strict=True)] if dynamics else 0.0
    for x, s in zip((q, dq, tau), NOISE, strict=True):
        x += rng.normal(0.0, s, x.shape)
    return t, q, dq, tau, robot.joint_names


def write_files(folder: Path, duration: float, stem: str, dynamics: bool) -> tuple[Path, Path]:
    from rassor_pin.io.bag_writing import write_joint_states
    from rassor_pin.io.log_writing import write_log_arrays

    t, q, dq, tau, joints = synthesize(duration, dynamics)
    csv = write_log_arrays(folder / f"{stem}.csv", t, q, tau, dq)
    bag = write_joint_states(folder / f"{stem}.mcap", t, q, tau, dq, joints=joints)
    return csv, bag


def _rss_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def child(kind: str, job: str, path: str, warm: str) -> None:
    """One job in this process: one JSON line of figures."""
    import warnings

    from rassor_pin.estimation.log import estimate_log
    from rassor_pin.estimation.track import track_log
    from rassor_pin.io.bag_reading import read_bag
    from rassor_pin.io.log_reading import read_log
    from rassor_pin.model.loading import load_model

    warnings.simplefilter("ignore")
    robot = load_model(with_geometry=False)

    def run(p: str) -> tuple[float, float, float, int]:
        t0 = time.perf_counter()
        read = read_bag if kind == "bag" else read_log
        log = read(p, robot, progress=False)
        t1, read_peak = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        if job == "read":
            kg = float("nan")
        elif job == "estimate":
            kg = estimate_log(log, robot).mass.kg
        else:
            kg = float(track_log(log, robot).kg[-1, 0])
        return t1 - t0, time.perf_counter() - t0, kg, read_peak

    run(warm)
    base = _rss_kb()
    read_s, total_s, kg, read_peak = run(path)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    mb = {"peak_mb": (peak - base) / 1024, "read_peak_mb": (read_peak - base) / 1024}
    print(
        json.dumps({"read_s": read_s, "total_s": total_s, "kg": kg, "base_mb": base / 1024, **mb})
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3600.0, help="[s] of data")
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_S:g} s of data")
    parser.add_argument("--read-only", action="store_true", help="the readers alone (READ_JOBS)")
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(*args.child)
        return
    duration = QUICK_S if args.quick else args.duration
    with tempfile.TemporaryDirectory(prefix="bench-bag-") as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        dynamics, jobs = (False, READ_JOBS) if args.read_only else (True, JOBS)
        files = dict(
            zip(("csv", "bag"), write_files(folder, duration, "log", dynamics), strict=True)
        )
        warm = dict(zip(("csv", "bag"), write_files(folder, WARM_S, "warm", dynamics), strict=True))
        size = {k: p.stat().st_size / 2**20 for k, p in files.items()}
        print(f"{duration:g} s at {RATE_HZ:g} Hz ({int(duration * RATE_HZ)} samples), written in "
              f"{time.perf_counter() - t0:.0f} s: CSV {size['csv']:.0f} MiB, bag "
              f"{size['bag']:.0f} MiB")  # fmt: skip
        print("| file | job | read [s] | total [s] | peak RSS above base [MiB]: read, total "
              "| mass [kg] |\n|---|---|---|---|---|---|")  # fmt: skip
        res = {}
        for kind, job in jobs:
            cmd = [
                sys.executable,
                __file__,
                "--child",
                kind,
                job,
                str(files[kind]),
                str(warm[kind]),
            ]
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            r = res[kind, job] = json.loads(out.strip().splitlines()[-1])
            print(f"| {kind} | {job} | {r['read_s']:.1f} | {r['total_s']:.1f} | "
                  f"{r['read_peak_mb']:.0f}, {r['peak_mb']:.0f} | {r['kg']:.6f} |",
                  flush=True)  # fmt: skip
    for job in dict.fromkeys(j for _, j in jobs):
        b, c = res["bag", job], res["csv", job]
        print(f"{job}: bag / CSV time {b['total_s'] / c['total_s']:.2f} (limit 1.5); bag peak "
              f"memory / bag size: read {b['read_peak_mb'] / size['bag']:.2f}, total "
              f"{b['peak_mb'] / size['bag']:.2f} (limit 2; CSV route's total / bag size "
              f"{c['peak_mb'] / size['bag']:.2f}; with the {b['base_mb']:.0f} MiB of the process "
              f"before: {(b['peak_mb'] + b['base_mb']) / size['bag']:.2f})")  # fmt: skip


if __name__ == "__main__":
    main()
