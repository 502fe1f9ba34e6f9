"""Speed and accuracy of the closed loop.

Prints: µs per controller step (median), wall seconds of the default 20 s run and its
real-time factor, and a table of the regolith-mass RMS error after 7 s [g] (eq. 17 as
written, and the default estimator) for both history-stack policies, with the sampled
digital controller at several control rates and with the paper's continuous-time
simulation at several stack data rates (paper Table 1 gains, §V initial state). See
benchmarks/bench_step.py for the step-time ratio against Pinocchio.

    python benchmarks/bench_simulation.py [--rates …] [--continuous-rates …] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from rassor_pin.control.controller import Gains, ICLController
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.exceptions import SimulationDivergedError
from rassor_pin.model.loading import load_model
from rassor_pin.sim.scenario import parse_scenario, run_scenario
from rassor_pin.sim.simulation import simulate
from rassor_pin.sim.summary import summarize


def step_time_us(repeats: int = 7, calls: int = 2000) -> float:
    robot = load_model(with_geometry=False)
    ctrl = ICLController(robot, paper_trajectory())
    q = np.array([1.0, -2.5])
    dq = np.array([0.1, 0.2])
    for k in range(400):  # fill the window so every step does all the ICL work
        ctrl.step(k * 1e-3, q, dq + 1e-4 * k)
    samples = []
    for r in range(repeats):
        t0 = time.perf_counter()
        for k in range(calls):
            ctrl.step(0.4 + (r * calls + k) * 1e-3, q, dq + 1e-6 * k)
        samples.append((time.perf_counter() - t0) / calls * 1e6)
    return float(np.median(samples))


def policy_table(sampling: str, rates: list[float], duration: float) -> list[dict[str, object]]:
    """Mass and tracking errors of both stack policies at each rate, for one sampling
    (``"sampled"``: the 1 kHz-style digital controller; ``"continuous"``: the paper's own
    simulation, ``rate`` the stack's data rate)."""
    table = []
    for policy in ("paper", "cumulative"):
        for rate in rates:
            sc = parse_scenario(
                {
                    "gains": {"policy": policy},
                    "run": {"sampling": sampling, "rate": rate, "duration": duration},
                }
            )
            try:
                r = run_scenario(sc)
            except SimulationDivergedError as exc:
                table.append(
                    {
                        "sampling": sampling,
                        "policy": policy,
                        "rate_Hz": rate,
                        "diverged_at_s": exc.t,
                    }
                )
                continue
            s = summarize(r)
            m = next(iter(s.payloads.values()))
            table.append(
                {
                    "sampling": sampling,
                    "policy": policy,
                    "rate_Hz": rate,
                    "eq17_rms_after_7s_g": s.eq17_rms_after_7s_g,
                    "mass_rms_after_7s_g": m["rms_after_7s_g"],
                    "mass_abs_error_final_g": m["error_final_g"],
                    "time_to_0p1pct_s": m["time_to_0p1pct_s"],
                    "tracking_error_at_7s_rad": float(np.linalg.norm(r.e[int(7 * rate)])),
                    "wall_s": r.wall_s,
                }
            )
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[500.0, 1000.0, 2000.0, 5500.0])
    parser.add_argument(
        "--continuous-rates", type=float, nargs="+", default=[1000.0, 2000.0, 5500.0, 5650.0]
    )
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    robot = load_model(with_geometry=False)
    out: dict[str, object] = {"controller_step_us_median": step_time_us()}
    res = simulate(robot, paper_trajectory(), Gains(), duration=20.0)
    out["wall_20s_run_s"] = res.wall_s
    out["real_time_factor"] = 20.0 / res.wall_s
    out["table"] = policy_table("sampled", args.rates, args.duration) + policy_table(
        "continuous", args.continuous_rates, args.duration
    )
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"controller step: {out['controller_step_us_median']:.1f} µs (median)")
    print(
        f"default 20 s run: {out['wall_20s_run_s']:.2f} s wall, real-time factor "
        f"{out['real_time_factor']:.1f}×"
    )
    print()
    print(
        "| sampling | policy | rate [Hz] | eq. (17) RMS after 7 s [g] | default estimator RMS "
        "after 7 s [g] | final error [g] | error < 0.1 % from [s] | ‖e(7 s)‖ [rad] |"
    )
    print("|---|---|---|---|---|---|---|---|")

    def f(x: float | None, fmt: str, none: str = "never") -> str:
        return none if x is None else format(x, fmt)

    for row in out["table"]:  # type: ignore[attr-defined]
        if "diverged_at_s" in row:
            print(
                f"| {row['sampling']} | {row['policy']} | {row['rate_Hz']:g} | closed loop "
                "diverged at "
                f"t = {row['diverged_at_s']:.3f} s (k = 50 too stiff for this period) | | | | |"
            )
            continue
        cells = [
            f(row["eq17_rms_after_7s_g"], ".3g", "not finite"),
            f(row["mass_rms_after_7s_g"], ".3g", "undefined (not identifiable)"),
        ]
        print(
            f"| {row['sampling']} | {row['policy']} | {row['rate_Hz']:g} | {cells[0]} |"
            f" {cells[1]} |"
            f" {f(row['mass_abs_error_final_g'], '.3g')} | {f(row['time_to_0p1pct_s'], '.2f')} |"
            f" {row['tracking_error_at_7s_rad']:.2e} |"
        )


if __name__ == "__main__":
    main()
