"""Benchmark of every robot: payload-mass errors from rest on the ``excite --fast`` trajectory.

For each robot of :func:`bench_step.robots` (the paper's RASSOR, excavator_3dof under Earth
gravity, rassor_full with both drums, a UR5 with a 2 kg flange payload): design the trajectory,
run ``--duration`` s from rest on it noise-free and with the standard noise (σ_q 1e-4 rad,
σ_q̇ 1e-3 rad/s, σ_τ 0.01 N·m) for ``--seeds`` seeds; print per payload the final relative error
of the default estimator, the worst over the seeds, and the time to 1 %. The step times against
the regressor floor are ``bench_step.py --no-process``.

    python benchmarks/bench_general.py [--seeds 5] [--duration 10]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from bench_step import robots

from rassor_pin.design import DesignSettings, design_excitation
from rassor_pin.sim.sensors import SensorModel
from rassor_pin.sim.simulation import simulate
from rassor_pin.sim.summary import summarize

NOISE = {"q_noise_std": 1e-4, "dq_noise_std": 1e-3, "tau_noise_std": 0.01}


def _figures(robot, traj, duration: float, sensors: SensorModel) -> dict:  # type: ignore[no-untyped-def]
    q0 = traj(0.0)[0]
    res = simulate(robot, traj, duration=duration, q0=q0, sensors=sensors)
    return summarize(res).payloads


def _rel(p: dict) -> float:  # type: ignore[type-arg]
    if p["mass_hat_kg"] is None:
        return float("inf")
    return abs(p["mass_hat_kg"] - p["mass_true_kg"]) / p["mass_true_kg"]


def mass_table(n: int, duration: float, tmp: Path) -> None:
    print(f"payload errors, {duration:g} s from rest on the excite --fast trajectory")
    print(f"{'robot':16s} {'N':>2s} {'payload':16s} {'noise-free':>11s} {'t_1%':>6s} "
          f"{'noisy worst':>11s} {'t_1% worst':>10s}")  # fmt: skip
    for name, robot in robots(tmp):
        traj = design_excitation(robot, settings=DesignSettings.fast()).trajectory
        clean = _figures(robot, traj, duration, SensorModel())
        noisy = [_figures(robot, traj, duration, SensorModel(**NOISE, seed=s)) for s in range(n)]
        for link, p in clean.items():
            t1 = p["time_to_1pct_s"]
            tn = [r[link]["time_to_1pct_s"] for r in noisy]
            tw = "never" if any(t is None for t in tn) else f"{max(tn):.2f}"
            t1s = "never" if t1 is None else f"{t1:.2f}"
            worst = max(_rel(r[link]) for r in noisy)
            print(f"{name:16s} {robot.nv:2d} {link:16s} {_rel(p):11.2e} {t1s:>6s} "
                  f"{worst:11.2e} {tw:>10s}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        mass_table(args.seeds, args.duration, Path(d))
    return 0


if __name__ == "__main__":
    sys.exit(main())
