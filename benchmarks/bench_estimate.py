"""Time and memory of ``estimate`` on a long log (default: 10 minutes at 1 kHz = 600 000 rows).

The log is synthesized from a known trajectory through Pinocchio's inverse dynamics, much
faster than a closed-loop simulation: q, q̇, q̈ of the paper's desired trajectory, and the
torque of row k the exact average over [t_k, t_k + h) of τ(t) = RNEA(q, q̇, q̈) + F_v q̇ +
F_s sgn q̇ (Simpson's rule on the smooth part, so the zero-order-hold convention of the log
holds to O(h⁴)). It is written with :func:`rassor_pin.io.log_writing.write_log_arrays`, then
read (:func:`rassor_pin.io.log_reading.read_log`) and estimated, each phase timed with
time.perf_counter. Memory: the peak of Python/numpy allocations (tracemalloc, in separate
passes: it slows numpy down) of reading and of the batch least squares, and the process's peak
resident set size (ru_maxrss) at the end. Not a test.

    python benchmarks/bench_estimate.py [--duration 600] [--rate 1000] [--no-icl] [--json]
    python benchmarks/bench_estimate.py --roundtrip 10    # mass errors of simulated round trips
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pinocchio as pin

from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.estimation.log import estimate_log
from rassor_pin.io.log_reading import read_log
from rassor_pin.io.log_writing import write_log, write_log_arrays
from rassor_pin.model.loading import load_model
from rassor_pin.sim.sensors import SensorModel
from rassor_pin.sim.simulation import simulate


def synthesize(robot, duration: float, rate: float) -> tuple[np.ndarray, ...]:  # type: ignore[no-untyped-def]
    """t, q, q̇, τ (row k: τ averaged over [t_k, t_k + h)) of the paper's trajectory."""
    h = 1.0 / rate
    n = int(round(duration * rate))
    traj = paper_trajectory()
    t = h * np.arange(n)
    tt = 0.5 * h * np.arange(2 * n + 1)  # the grid and the midpoints
    q, dq, ddq = traj.evaluate(tt)
    model, data = robot.model, robot.model.createData()
    configs = robot.configs(q)
    tau_rb = np.empty_like(q)
    rnea = pin.rnea
    for i in range(tt.size):
        tau_rb[i] = rnea(model, data, configs[i], dq[i], ddq[i])
    fv = np.asarray(model.damping, dtype=float)
    fs = np.asarray(model.friction, dtype=float)
    smooth = tau_rb + fv * dq
    tau = (smooth[0:-1:2] + 4 * smooth[1::2] + smooth[2::2]) / 6.0
    # Coulomb friction averaged exactly over each period (q̇ linear between the three points)
    s0, s1 = np.sign(dq[0:-1:2]), np.sign(dq[2::2])
    coul = np.where(s0 == s1, s0, 0.0)
    flip = s0 != s1
    if np.any(flip):
        v0, v1 = dq[0:-1:2][flip], dq[2::2][flip]
        f = np.abs(v0) / (np.abs(v0) + np.abs(v1))
        coul[flip] = f * np.sign(v0) + (1 - f) * np.sign(v1)
    tau = tau + fs * coul
    return t, q[0:-1:2], dq[0:-1:2], tau


ROUND_TRIPS = {
    "noise-free": SensorModel(),
    "noisy": SensorModel(q_noise_std=1e-4, dq_noise_std=1e-3, tau_noise_std=0.01, seed=7),
    "torque offset": SensorModel(tau_bias=(0.05, 0.02), tau_noise_std=0.01, seed=4),
}
"""The sensor models of ``--roundtrip`` (the first two are those of tests/test_estimate.py)."""


def round_trips(duration: float) -> list[dict[str, object]]:
    """simulate (paper trajectory) → write_log (with and without rates) → estimate: the mass
    error [g] and the reported 1σ [g] of the default estimator and of the ICL replay."""
    robot = load_model(with_geometry=False)
    m_true = robot.payload_masses()[robot.payload_links[0]]
    rows: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory() as d:
        for name, sensors in ROUND_TRIPS.items():
            run = simulate(robot, paper_trajectory(), duration=duration, sensors=sensors)
            for rates in (True, False):
                path = write_log(run, Path(d) / "log.csv", velocity=rates)
                e = estimate_log(read_log(path), robot)
                icl = next(iter(e.payloads_icl.values()), None)
                rows.append(
                    {
                        "sensors": name,
                        "q_dot": "logged" if rates else "Savitzky-Golay",
                        "estimator": e.default_estimator,
                        "error_g": (e.mass.kg - m_true) * 1e3,
                        "std_g": e.mass.std_kg * 1e3,
                        "icl_error_g": None if icl is None else (icl.kg - m_true) * 1e3,
                        "eq17_error_g": (e.estimators["eq17"].kg - m_true) * 1e3,
                    }
                )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="log length [s]")
    ap.add_argument("--rate", type=float, default=1000.0, help="sampling rate [Hz]")
    ap.add_argument("--no-icl", action="store_true", help="skip the ICL replay")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ap.add_argument(
        "--roundtrip",
        metavar="S",
        type=float,
        default=None,
        help="instead: mass errors of simulate → write_log → estimate round trips of S seconds",
    )
    args = ap.parse_args(argv)
    if args.roundtrip is not None:
        rows = round_trips(args.roundtrip)
        if args.json:
            sys.stdout.write(json.dumps(rows, indent=2) + "\n")
        else:
            print(f"{'sensors':14s} {'q_dot':15s} {'error [g]':>10s} {'1σ [g]':>10s} "
                  f"{'ICL [g]':>10s} {'eq17 [g]':>10s}")  # fmt: skip
            for r in rows:
                icl = "-" if r["icl_error_g"] is None else f"{r['icl_error_g']:.4g}"
                print(
                    f"{r['sensors']:14s} {r['q_dot']:15s} {r['error_g']:10.4g} "
                    f"{r['std_g']:10.3g} {icl:>10s} {r['eq17_error_g']:10.4g}"
                )
        return 0
    robot = load_model(with_geometry=False)
    m_true = robot.payload_masses()[robot.payload_links[0]]
    figures: dict[str, object] = {
        "rows": int(round(args.duration * args.rate)),
        "duration_s": args.duration,
        "rate_Hz": args.rate,
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    t0 = time.perf_counter()
    t, q, dq, tau = synthesize(robot, args.duration, args.rate)
    figures["synthesize_s"] = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "log.csv"
        t0 = time.perf_counter()
        write_log_arrays(path, t, q, tau, dq)
        figures["write_s"] = time.perf_counter() - t0
        figures["file_MB"] = path.stat().st_size / 1e6
        del t, q, dq, tau
        tracemalloc.start()
        t0 = time.perf_counter()
        log = read_log(path, max_gap_s=0.2)
        figures["read_s_traced"] = time.perf_counter() - t0
        figures["read_peak_MB"] = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
        t0 = time.perf_counter()
        log = read_log(path, max_gap_s=0.2)
        figures["read_s"] = time.perf_counter() - t0
    # warm-up on a 2 s slice (the compiled ICL kernels load from numba's cache, or compile)
    m = min(log.n_samples, int(2 * args.rate))
    head = dataclasses.replace(
        log, t=log.t[:m], q=log.q[:m], dq=log.dq[:m], tau=log.tau[:m], segments=((0, m),)
    )
    estimate_log(head, robot, run_icl=not args.no_icl)
    t0 = time.perf_counter()
    ls = estimate_log(log, robot, run_icl=False)
    figures["estimate_ls_s"] = time.perf_counter() - t0
    tracemalloc.start()  # a second pass for the memory (tracemalloc slows numpy down)
    estimate_log(log, robot, run_icl=False)
    figures["estimate_ls_peak_MB"] = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    figures["log_arrays_MB"] = sum(a.nbytes for a in (log.t, log.q, log.dq, log.tau)) / 1e6
    result = ls
    if not args.no_icl:
        t0 = time.perf_counter()
        result = estimate_log(log, robot, run_icl=True)
        figures["estimate_with_icl_s"] = time.perf_counter() - t0
        icl_mass = next(iter(result.payloads_icl.values()), None)
        figures["m_reg_icl_error_g"] = (
            (icl_mass.kg - m_true) * 1e3 if icl_mass is not None else None
        )
        figures["icl_us_per_sample"] = (
            (figures["estimate_with_icl_s"] - figures["estimate_ls_s"]) / log.n_samples * 1e6  # type: ignore[operator]
        )
    figures["peak_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3
    figures["m_reg_error_g"] = (result.mass.kg - m_true) * 1e3
    figures["m_reg_std_g"] = result.mass.std_kg * 1e3
    figures["estimator"] = result.default_estimator
    figures["windows"] = result.windows_used
    if args.json:
        sys.stdout.write(json.dumps(figures, indent=2) + "\n")
    else:
        for k, v in figures.items():
            print(f"{k:24s} {v:.4g}" if isinstance(v, float) else f"{k:24s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
