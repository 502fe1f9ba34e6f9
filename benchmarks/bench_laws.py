"""The online update laws side by side (:mod:`rassor_pin.control.laws`).

Two runs per law, each law in the same controller (eq. 15, Table 1 gains):

* the paper's simulation (§V: 3 kg, lunar gravity, 1 kHz, perfect sensors, 20 s);
* a noisy excavation cycle: standard noise (σ_q 1e-4 rad, σ_q̇ 1e-3 rad/s, σ_τ 0.01 N·m),
  3 kg dug into the empty drum over [3, 5] s with excavation torques (arm 0.5 ± 1.0 N·m,
  drum −0.3 ± 0.5 N·m), 20 s; figures from the end of the dig on.

The law's mass m̂(t) is its θ̂(t) projected on the physical θ in the metric of the run's final
stack. Printed per law and run: time until |m̂ − m| stays below 1 % [s], RMS of m̂ − m from 7 s
on (after the dig: from 7 s after it) [g], final error [g], efficiency = final |error| / the
Cramér–Rao bound of the data after the dig (noisy run only), eq. (17)'s RMS after 7 s (paper
run) and the median ``ICLController.step`` time [µs] over ``--steps`` steps of one
controller fed the paper's trajectory (all laws timed interleaved in one process)::

    python benchmarks/bench_laws.py [--steps 5000] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

from rassor_pin.control.controller import ICLController
from rassor_pin.control.gains import Gains
from rassor_pin.control.laws import LAW_NAMES
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.estimation.estimators import physical_series
from rassor_pin.estimation.physical import physical_masses
from rassor_pin.estimation.windows import rebuild_stack
from rassor_pin.model.loading import load_model
from rassor_pin.sim.scenario import apply_overrides, default_scenario, run_scenario
from rassor_pin.sim.summary import eq17_rms_after, payload_model, settle_time

DIG = (3.0, 5.0)
CYCLE = {
    "run.duration": 20.0,
    "sensors.q_noise_std": 1e-4,
    "sensors.dq_noise_std": 1e-3,
    "sensors.tau_noise_std": 0.01,
    "payload.schedule": [[0.0, 0.0], [DIG[0], 0.0], [DIG[1], 3.0], [20.0, 3.0]],
    "excavation.intervals": [list(DIG)],
    "excavation.arm_torque": [0.5, 1.0],
    "excavation.drum_torque": [-0.3, 0.5],
}


def _after(res, t0: float):  # type: ignore[no-untyped-def]
    """The run's measured log from t0 on (for the bound of the data after a dig)."""
    k = int(np.searchsorted(res.t, t0))
    cut = {f: getattr(res, f)[k:] for f in ("t", "q_meas", "dq_meas", "tau_meas")}
    return dataclasses.replace(res, **cut)


def figures(res, t_from: float, noisy: bool) -> dict[str, float | None]:  # type: ignore[no-untyped-def]
    model = payload_model(res)
    m = physical_series(model, res.theta_hat, np.asarray(res.S))[:, 0]
    truth = res.masses_true()[:, 0]
    sel = res.t >= t_from
    err = (m - truth)[sel]
    rms_sel = res.t[sel] >= t_from + 7.0 if noisy else res.t[sel] >= 7.0
    out: dict[str, float | None] = {
        "t1": settle_time(res.t[sel] - t_from, err, 0.01 * float(truth[-1])),
        "rms_g": 1e3 * float(np.sqrt(np.nanmean(err[rms_sel] ** 2))),
        "final_g": 1e3 * float(abs(err[-1])),
        "eff": None,
        "eq17_g": eq17_rms_after(res),
    }
    if noisy:
        est = physical_masses(model, rebuild_stack(_after(res, t_from), drift=True))
        crb = est[model.links[0]].crb_std_kg
        out["eff"] = abs(float(err[-1])) / crb if math.isfinite(crb) else None
    return out


def step_times(steps: int) -> dict[str, float]:
    """Median step time [µs] of each law's controller, timed interleaved."""
    robot = load_model(with_geometry=False)
    traj = paper_trajectory()
    ctrls = {law: ICLController(robot, traj, Gains(law=law)) for law in LAW_NAMES}
    t = np.arange(steps + 1000) * 1e-3
    qd, dqd, _ = traj.evaluate(t)
    q = qd + 1e-3 * np.sin(3.0 * t)[:, None]
    dq = dqd + 3e-3 * np.cos(3.0 * t)[:, None]
    times = {law: np.empty(steps) for law in LAW_NAMES}
    clock = time.perf_counter
    for k in range(steps + 1000):
        for law, c in ctrls.items():
            t0 = clock()
            c.step(float(t[k]), q[k], dq[k])
            if k >= 1000:
                times[law][k - 1000] = clock() - t0
    return {law: 1e6 * float(np.median(v)) for law, v in times.items()}


def _fmt(x: float | None, f: str = ".3g") -> str:
    width = int("".join(ch for ch in f.split(".")[0] if ch.isdigit()) or 0)
    return "—".rjust(width) if x is None else format(x, f)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--quick", action="store_true", help="14 s runs, 1000 timed steps")
    args = ap.parse_args(argv)
    end = 14.0 if args.quick else 20.0  # the cycle's RMS from 7 s after the dig: >= 12 s
    paper = apply_overrides(default_scenario(), {"run.duration": end})
    schedule = [[0.0, 0.0], [DIG[0], 0.0], [DIG[1], 3.0], [end, 3.0]]
    cycle = apply_overrides(paper, {**CYCLE, "run.duration": end, "payload.schedule": schedule})
    us = step_times(1000 if args.quick else args.steps)
    print(f"{'law':7s} {'run':10s} {'t 1% [s]':>8s} {'RMS [g]':>8s} {'final [g]':>9s} "
          f"{'eff':>6s} {'eq17 [g]':>9s} {'step [µs]':>9s}")  # fmt: skip
    for law in LAW_NAMES:
        for name, sc, t_from in (("paper", paper, 0.0), ("excavation", cycle, DIG[1])):
            sc = dataclasses.replace(sc, gains=dataclasses.replace(sc.gains, law=law))
            f = figures(run_scenario(sc), t_from, name == "excavation")
            print(
                f"{law:7s} {name:10s} {_fmt(f['t1'], '8.2f')} {_fmt(f['rms_g'], '8.3g')} "
                f"{_fmt(f['final_g'], '9.3g')} {_fmt(f['eff'], '6.2f')} "
                f"{_fmt(f['eq17_g'] if name == 'paper' else None, '9.4f')} {us[law]:9.1f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
