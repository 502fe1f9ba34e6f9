"""Dig, haul, dump: how fast and how well the online tracker follows a changing mass.

A 55 s cycle on ``urdf/rassor_drum.urdf`` (a drum with real inertia, so the empty drum is a
rigid body too) under lunar gravity, along the paper's §V haul motion from its initial state
(its start-up transient excites every parameter; the steady motion is slow): empty haul, a
dig to 3 kg, a haul, a dump leaving 0.3 kg, a haul, a dig to 2.5 kg, a haul, a dump to 0 kg, a
haul. Excavation intervals carry unmodelled torques
(arm 0.5 ± 1.0 N·m, drum −0.3 ± 0.5 N·m, correlation time 0.05 s). Standard noise: σ_q 1e-4
rad, σ_q̇ 1e-3 rad/s, σ_τ 0.01 N·m; 5 seeds. For each seed the measured run is replayed
through :class:`rassor_pin.estimation.online.MassTracker` twice, with the excavation flags
and without them (change detection). Printed, per route: after each excavation interval
ends, the time until the estimate is within TOL_G of the truth and stays there for the rest
of the haul (worst over seeds and intervals); each trip's dumped mass error [%]; false
changes in a 120 s constant-mass run::

    python benchmarks/bench_track.py [--seeds 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.estimation.online import MassTracker, TrackerSettings
from rassor_pin.model.loading import load_model
from rassor_pin.params import PAPER_Q0
from rassor_pin.sim.excavation import Excavation, PayloadSchedule
from rassor_pin.sim.sensors import SensorModel
from rassor_pin.sim.simulation import simulate

TOL_G = 30.0
"""The issue's band: 1 % of a 3 kg full scale [g]."""
SCHEDULE = ((0, 0.0), (5, 0.0), (7, 3.0), (22, 3.0), (23, 0.3), (30, 0.3), (32, 2.5))
SCHEDULE += ((45, 2.5),)
SCHEDULE += ((46, 0.0),)
INTERVALS = ((5.0, 7.0), (22.0, 23.0), (30.0, 32.0), (45.0, 46.0))
DUMPS = ((23.0, 2.7), (46.0, 2.5))  # (interval end, dumped kg)
DURATION = 55.0


def standard_noise(seed: int) -> SensorModel:
    return SensorModel(q_noise_std=1e-4, dq_noise_std=1e-3, tau_noise_std=0.01, seed=seed)


def replay(res, flags: bool) -> MassTracker:  # type: ignore[no-untyped-def]
    """The tracker fed the run's measurements, as the controller would have online."""
    tr = MassTracker(res.robot, res.rate, TrackerSettings(), res.gains.policy)
    exc = res.excavating
    readings = []
    for k in range(res.t.size):
        tr.push(
            res.t[k],
            res.q_meas[k],
            res.dq_meas[k],
            res.tau_meas[k],
            bool(exc[k, 0]) if flags else None,
        )
        if k % 100 == 99:
            r = tr.mass_estimate()
            readings.append((res.t[k], r.kg if r.identifiable else math.nan))
    tr.flush()
    tr.readings = np.array(readings)  # type: ignore[attr-defined]
    return tr


def recovery_times(tr: MassTracker, truth: PayloadSchedule) -> list[float]:
    """Per interval: time from its end until |error| <= TOL_G for the rest of the haul."""
    t, kg = tr.readings[:, 0], tr.readings[:, 1]  # type: ignore[attr-defined]
    err = np.abs(kg - truth.mass(t)) * 1e3
    out = []
    ends = [b for _, b in INTERVALS]
    nexts = [a for a, _ in INTERVALS[1:]] + [DURATION]
    for end, nxt in zip(ends, nexts, strict=True):
        sel = (t >= end) & (t < nxt)
        bad = ~(err[sel] <= TOL_G)
        if bad[-1]:
            out.append(math.inf)
            continue
        idx = np.flatnonzero(bad)
        out.append(float(t[sel][idx[-1] + 1] - end) if idx.size else 0.0)
    return out


def trip_errors(tr: MassTracker) -> list[float]:
    """Relative error [%] of each dumped mass (inf if the dump was missed)."""
    trips = tr.trips()
    out = []
    for t_end, kg in DUMPS:
        near = [x for x in trips if abs(x.t_dump_s - t_end) < 3.0]
        out.append(100 * abs(near[0].dumped_kg - kg) / kg if near else math.inf)
    return out


def haul_trajectory():  # type: ignore[no-untyped-def]
    return paper_trajectory()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args(argv)
    robot = load_model("rassor_drum.urdf").with_payload_masses({"regolith": 0.0})
    traj = haul_trajectory()
    sched = PayloadSchedule(SCHEDULE)
    rows: dict[str, list[list[float]]] = {"flags": [], "detect": []}
    trips: dict[str, list[list[float]]] = {"flags": [], "detect": []}
    for seed in range(args.seeds):
        exc = Excavation(INTERVALS, (0.5, 1.0), (-0.3, 0.5), seed=seed)
        res = simulate(robot, traj, duration=DURATION, q0=np.array(PAPER_Q0),
                       payloads={"regolith": sched}, excavation={"regolith": exc},
                       sensors=standard_noise(seed))  # fmt: skip
        for route in rows:
            tr = replay(res, route == "flags")
            rows[route].append(recovery_times(tr, sched))
            trips[route].append(trip_errors(tr))
    print(f"within {TOL_G:g} g after each excavation interval ends (worst of {args.seeds} seeds):")
    for route in rows:
        rec = np.array(rows[route])
        te = np.array(trips[route])
        worst = np.max(rec, axis=0).round(2).tolist()
        print(f"  {route:6s}: recovery per interval [s] worst {worst} (max {rec.max():.2f} s);"
              f" trip error worst {te.max():.3f} %")  # fmt: skip
    false = []
    full = robot.with_payload_masses({"regolith": 3.0})
    for seed in range(args.seeds):
        res = simulate(full, traj, duration=120.0, q0=np.array(PAPER_Q0),
                       sensors=standard_noise(100 + seed))  # fmt: skip
        res = dataclasses.replace(res, excavating=np.zeros((res.t.size, 1), bool))
        false.append(len(replay(res, False).changes[0]))
    print(f"false changes in 120 s at constant mass, no flags: {false}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
