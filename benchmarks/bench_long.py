"""Long runs stay stable under both history-stack policies.

Prints, for each policy and duration: the final mass error, the largest |θ̂ − θ| over the last
10 s, the largest tracking error over the last 10 s, and the wall time.

    python benchmarks/bench_long.py [--durations 120 600]
"""

from __future__ import annotations

import argparse

import numpy as np

from rassor_pin.control.controller import Gains
from rassor_pin.control.icl import StackPolicy
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.model.loading import load_model
from rassor_pin.sim.simulation import simulate
from rassor_pin.sim.summary import summarize


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[120.0, 600.0])
    args = parser.parse_args()
    robot = load_model(with_geometry=False)
    print(
        "| policy | duration [s] | final mass error [g] | max ‖θ̂ − θ‖∞ last 10 s | "
        "max ‖e‖ last 10 s [rad] | wall [s] |"
    )
    print("|---|---|---|---|---|---|")
    for duration in args.durations:
        for policy in ("paper", "cumulative"):
            r = simulate(
                robot, paper_trajectory(), Gains(policy=StackPolicy(policy)), duration=duration
            )
            s = summarize(r)
            last = r.t >= duration - 10.0
            dth = np.abs(r.theta_hat[last] - r.theta).max()
            e = np.linalg.norm(r.e[last], axis=1).max()
            err = "n/a" if s.mass_abs_error_final_g is None else f"{s.mass_abs_error_final_g:.3g}"
            print(
                f"| {policy} | {duration:g} | {err} | {dth:.2e} | {e:.2e} | {r.wall_s:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
