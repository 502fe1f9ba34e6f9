"""Are the reported σ honest? z = (m̂ − m) / σ over seeds, per condition, with the Cramér–Rao
bound and the efficiency RMS(m̂ − m) / CRB.

Conditions (the paper's arm and §V trajectory, 3 kg, lunar gravity, 1 kHz, unless said):

* clean: perfect sensors, the regolith mass drawn per run in [0.5, 5] kg;
* noise: white σ_q = 1e-4 rad, σ_q̇ = 1e-3 rad/s, σ_τ = 0.01 N·m;
* torque noise only: σ_τ = 0.01 N·m (the efficiency case); the same from rest at q_d(0)
  instead of §V's q(0) (no start-up transient: the paper's start puts a 55 N·m step on an arm at
  rest, whose first 50 ms hold most of the mass's information and which 0.2 s windows blur);
* bias + drift: noise + 0.05 N·m bias and 0.002 N·m/s drift on both joints;
* 12-bit, no rate sensor: 4096 counts/rev, σ_q 1e-4 rad before the encoder, σ_τ 0.01 N·m;
* 1 s log: noise, a 1 s run written as a log and read back (``estimate``'s route); 1 s run:
  the same run's rebuilt stack (the summary's route, with the stack's noise data);
* general URDF: rassor_full.urdf (two drums, base parameters), noise, an exciting trajectory;
* tracked haul: noise, 3 kg dug in [3, 5] s (flagged), the online tracker's final reading.

The summary's route is :func:`rassor_pin.estimation.windows.efficient_stack` (offsets and
drift). ``--baseline`` measures the stacks without their noise data (the σ before the noise model of
:mod:`rassor_pin.estimation.crb`).

A run is within its σ when |z| < 1 (68 % expected), 2σ when |z| < 2 (95 %). Runs go in
parallel (multiprocessing, ``--jobs``)::

    python benchmarks/bench_calibration.py [--runs 100] [--jobs 2] [--quick] [--only NAME …]
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
import warnings
from multiprocessing import Pool
from typing import Any

import numpy as np

NOISE = {"sensors.q_noise_std": 1e-4, "sensors.dq_noise_std": 1e-3, "sensors.tau_noise_std": 0.01}
CONDITIONS: dict[str, tuple[dict[str, Any], float, str]] = {
    "clean": ({}, 10.0, "summary"),
    "noise": (NOISE, 10.0, "summary"),
    "torque noise only": ({"sensors.tau_noise_std": 0.01}, 10.0, "summary"),
    "torque only, from q_d(0)": (
        {"sensors.tau_noise_std": 0.01, "initial.q": [1.1, -math.pi / 2 - 1.0]},
        10.0,
        "summary",
    ),
    "bias + drift": (
        {**NOISE, "sensors.tau_bias": 0.05, "sensors.tau_drift": 0.002},
        10.0,
        "summary",
    ),
    "12-bit, no rate sensor": (
        {
            "sensors.q_noise_std": 1e-4,
            "sensors.tau_noise_std": 0.01,
            "sensors.encoder_counts_per_rev": 4096,
            "sensors.rate_sensor": False,
        },
        10.0,
        "summary",
    ),
    "1 s log": (NOISE, 1.0, "log"),
    "1 s run": (NOISE, 1.0, "summary"),
    "general URDF": (NOISE, 6.0, "general"),
    "tracked haul": (NOISE, 12.0, "tracker"),
}
"""name → (scenario overrides, duration [s], route)."""


def _general(overrides: dict[str, Any], duration: float, seed: int) -> Any:
    from rassor_pin.control.trajectory import CosineTrajectory, JointCosines
    from rassor_pin.model.loading import load_model
    from rassor_pin.sim.sensors import SensorModel
    from rassor_pin.sim.simulation import simulate

    robot = load_model("rassor_full.urdf", with_geometry=False)
    lo, hi = robot.position_limits
    lo, hi = np.maximum(lo, -3.0), np.minimum(hi, 3.0)
    joints = []
    for i in range(robot.nv):  # two cosines per joint inside the limits, at rest at t = 0
        w = (0.7 + 0.31 * i, 1.9 + 0.43 * i)
        a = min(0.2 * (hi[i] - lo[i]), 0.6 * robot.velocity_limit[i] / sum(w), 0.6)
        joints.append(JointCosines(0.5 * (lo[i] + hi[i]), ((0.6 * a, w[0], 0), (0.4 * a, w[1], 0))))
    sensors = SensorModel(**{k.split(".")[1]: v for k, v in overrides.items()}, seed=seed)
    return simulate(robot, CosineTrajectory(*joints), duration=duration, sensors=sensors)


def run_one(name: str, seed: int) -> tuple[float, float, float]:
    """(m̂ − m, σ, CRB) [kg] of one run of a condition (NaN where there is none)."""
    from rassor_pin.estimation.physical import physical_masses
    from rassor_pin.estimation.windows import efficient_stack
    from rassor_pin.sim.scenario import apply_overrides, default_scenario, run_scenario
    from rassor_pin.sim.summary import payload_model

    overrides, duration, route = CONDITIONS[name]
    ov: dict[str, Any] = {"run.duration": duration, "sensors.seed": seed, **overrides}
    if name == "clean":
        ov["robot.regolith_mass"] = float(np.random.default_rng(seed).uniform(0.5, 5.0))
    if route == "tracker":
        ov.update({"payload.schedule": [[0.0, 0.0], [3.0, 0.0], [5.0, 3.0], [duration, 3.0]]})
        ov.update({"excavation.intervals": [[3.0, 5.0]], "tracker.enabled": True})
    res = (
        _general(overrides, duration, seed)
        if route == "general"
        else run_scenario(apply_overrides(default_scenario(), ov))
    )
    truth = float(res.masses_true()[-1, 0])
    if route == "tracker":
        return float(res.m_hat_online[-1, 0]) - truth, float(res.m_std_online[-1, 0]), math.nan
    if route == "log":
        est = _log_estimate(res)
    else:
        model = payload_model(res)
        velocity = "auto" if res.rate_sensed else "integrated"
        st = efficient_stack(res, model, velocity, offsets=True, drift=True)
        est = physical_masses(model, st)[model.links[0]]
    return est.kg - truth, est.std_kg, est.crb_std_kg


def _log_estimate(res: Any) -> Any:
    from rassor_pin.estimation.log import estimate_log
    from rassor_pin.io.log_reading import read_log
    from rassor_pin.io.log_writing import write_log

    with tempfile.TemporaryDirectory() as d, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = os.path.join(d, "run.csv")
        write_log(res, path, velocity=res.rate_sensed)
        log = read_log(path, res.robot, progress=False)
        return estimate_log(log, res.robot, run_icl=False).mass


def _task(args: tuple[str, int, bool]) -> tuple[str, float, float, float]:
    if args[2]:  # the stack without its noise data: the σ before the noise model
        from rassor_pin.estimation import crb

        crb.run_noise = lambda *a, **k: None  # type: ignore[assignment]
    return (args[0], *run_one(args[0], args[1]))


def table(rows: dict[str, np.ndarray]) -> str:
    """The calibration table (errors in g)."""
    head = (
        f"{'condition':24s} {'runs':>4s} {'|z|<1':>6s} {'|z|<2':>6s} {'max|z|':>7s} "
        f"{'med|z|':>6s} {'RMS err':>8s} {'med σ':>7s} {'med CRB':>8s} {'RMS/CRB':>7s}"
    )
    out = [head]
    for name, a in rows.items():
        e, s, c = a[:, 0], a[:, 1], a[:, 2]
        z = np.abs(e / s)
        ok = np.isfinite(z)
        crb = float(np.nanmedian(c)) if np.isfinite(c).any() else math.nan
        rms = float(np.sqrt(np.nanmean(e**2)))
        out.append(
            f"{name:24s} {ok.sum():4d} {100 * np.mean(z[ok] < 1):5.0f}% "
            f"{100 * np.mean(z[ok] < 2):5.0f}% {z[ok].max():7.2f} {np.median(z[ok]):6.2f} "
            f"{1e3 * rms:8.3g} {1e3 * np.nanmedian(s):7.3g} {1e3 * crb:8.3g} {rms / crb:7.2f}"
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="12 runs per condition")
    ap.add_argument("--only", nargs="*", default=list(CONDITIONS), choices=list(CONDITIONS))
    ap.add_argument(
        "--baseline",
        action="store_true",
        help="stacks without their noise data (no errors-in-variables correction; s² from the "
        "constraint violation or overlap × residual variance): the σ before the noise model",
    )
    args = ap.parse_args(argv)
    runs = 12 if args.quick else args.runs
    tasks = [(name, seed, args.baseline) for name in args.only for seed in range(runs)]
    t0 = time.perf_counter()
    with Pool(args.jobs) as pool:
        done = pool.map(_task, tasks, chunksize=1)
    rows = {n: np.array([r[1:] for r in done if r[0] == n]) for n in args.only}
    print(table(rows))
    print(f"({len(tasks)} runs in {time.perf_counter() - t0:.0f} s on {args.jobs} workers)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
