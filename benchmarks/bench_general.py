"""Benchmark of the general route: payload-mass errors and controller step time.

For each robot (rassor_full with both drums, excavator_3dof under Earth gravity, the paper's
2-joint RASSOR, and a UR5 with a 2 kg flange payload): design the `excite` trajectory
(``--fast``), then run 10 s from rest on it, noise-free and with the standard noise
(σ_q 1e-4 rad, σ_q̇ 1e-3 rad/s, σ_τ 0.01 N·m) for 5 seeds; print per payload the final
relative error of the stack fit, the worst over the seeds, and the time to 1 %. Then the
controller's step time against the number of joints.

    PYTHONPATH=$PWD python benchmarks/bench_general.py [--seeds 5] [--duration 10]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from rassor_pin.control.general_controller import GeneralICLController
from rassor_pin.design.general_excite import design_general
from rassor_pin.dynamics.base_params import base_parameters, load_urdf
from rassor_pin.sim.general import GeneralSensors, simulate_general

from rassor_pin.control.gains_scaling import default_gains
from rassor_pin.model.example_arm import arm_with_payload
from rassor_pin.model.loading import urdf_path

NOISE = GeneralSensors(q_noise_std=1e-4, dq_noise_std=1e-3, tau_noise_std=0.01)


def robots(tmp: Path) -> list[tuple[str, Path, float, list[str]]]:
    return [
        ("rassor", urdf_path("rassor.urdf"), 1.65, ["regolith"]),
        ("excavator_3dof", urdf_path("excavator_3dof.urdf"), 9.80665, ["payload"]),
        ("rassor_full", urdf_path("rassor_full.urdf"), 1.65, ["front_regolith", "rear_regolith"]),
        ("ur5+payload", arm_with_payload("ur5", 2.0, out_dir=tmp), 9.81, ["payload"]),
    ]


def _rel(res, link: str) -> float:  # type: ignore[no-untyped-def]
    p = res.payloads()[link]
    return abs(p["mass_hat_kg"] - p["mass_true_kg"]) / p["mass_true_kg"]


def mass_table(seeds: int, duration: float, tmp: Path) -> None:
    print(f"payload errors, {duration:g} s from rest on the excite --fast trajectory")
    print(f"{'robot':16s} {'N':>2s} {'payload':16s} {'noise-free':>11s} {'t_1%':>6s} "
          f"{'noisy worst':>11s} {'t_1% worst':>10s}")  # fmt: skip
    for name, urdf, g, links in robots(tmp):
        robot = load_urdf(urdf, g)
        base = base_parameters(robot)
        traj = design_general(robot, links, fast=True, base=base).trajectory
        clean = simulate_general(robot, traj, links, duration=duration, base=base)
        noisy = [
            simulate_general(
                robot,
                traj,
                links,
                duration=duration,
                base=base,
                sensors=GeneralSensors(**{**NOISE.__dict__, "seed": s}),
            )
            for s in range(seeds)
        ]
        for link in links:
            t1 = clean.payloads()[link]["time_to_1pct_s"]
            worst = max(_rel(r, link) for r in noisy)
            tn = [r.payloads()[link]["time_to_1pct_s"] for r in noisy]
            tw = "never" if any(t is None for t in tn) else f"{max(tn):.2f}"  # type: ignore[type-var]
            t1s = "never" if t1 is None else f"{t1:.2f}"
            print(
                f"{name:16s} {robot.nv:2d} {link:16s} {_rel(clean, link):11.2e} "
                f"{t1s:>6s} {worst:11.2e} {tw:>10s}"
            )


def step_times(tmp: Path, steps: int = 2000) -> None:
    print(f"\ncontroller step time (mean of {steps} steps, after 300 warm-up)")
    for name, urdf, g, links in robots(tmp):
        robot = load_urdf(urdf, g)
        base = base_parameters(robot)
        traj = design_general(robot, links, fast=True, base=base).trajectory
        ctl = GeneralICLController(base, traj, default_gains(base))
        rng = np.random.default_rng(0)
        q = traj(0.0)[0] + 0.01 * rng.standard_normal(robot.nv)
        dq = 0.1 * rng.standard_normal(robot.nv)
        for k in range(300):
            ctl.step(k * 1e-3, q, dq)
        t0 = time.perf_counter()
        for k in range(300, 300 + steps):
            ctl.step(k * 1e-3, q, dq)
        us = (time.perf_counter() - t0) / steps * 1e6
        print(f"{name:16s} N = {robot.nv}  p = {base.n_base:3d}  {us:8.1f} µs/step")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        mass_table(args.seeds, args.duration, Path(d))
        step_times(Path(d))


if __name__ == "__main__":
    main()
