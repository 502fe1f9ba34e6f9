"""Microseconds per call of the paper's regressors: Pinocchio-derived vs hand-written.

Times rassor_pin.dynamics.regressor.Regressor.{Y1, Y2, Y3, Y4, polar} (the polar plan: six
Pinocchio joint-torque regressor calls for the two-joint arm), the hand-written closed forms
rassor_pin.dynamics.paper.{Y1, Y2, Y3, Y4} and their vectorized batch_Y1 on 1000 samples (per
sample), for the shipped RASSOR URDF. Each entry is the median over ``--repeats`` repeats of
``--calls`` calls, timed with time.perf_counter. Not a test.

    python benchmarks/bench_regressor.py [--repeats 20] [--calls 2000] [--json]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from rassor_pin.dynamics import paper
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.model.loading import load_model


def time_call(fn: Callable[[], object], repeats: int, calls: int) -> dict[str, float]:
    """Median (and min, max) µs per call of ``fn`` over ``repeats`` × ``calls``."""
    fn()  # warm up
    per_call = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        per_call.append((time.perf_counter() - t0) / calls * 1e6)
    return {
        "median_us": statistics.median(per_call),
        "min_us": min(per_call),
        "max_us": max(per_call),
    }


def cases(robot) -> dict[str, Callable[[], object]]:
    rng = np.random.default_rng(12345)
    q, dq, ddq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
    qd, dqd, ddqd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
    q_prev, dq_prev = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
    alpha = 2.0
    Q, DQ, DDQ = (rng.uniform(-3, 3, (1000, 2)) for _ in range(3))
    reg = Regressor(robot)
    return {
        "Regressor.Y1": lambda: reg.Y1(q, dq, ddq),
        "Regressor.Y2": lambda: reg.Y2(q, dq, qd, dqd, ddqd, alpha),
        "Regressor.Y3": lambda: reg.Y3(q, dq, q_prev, dq_prev),
        "Regressor.Y4": lambda: reg.Y4(q, dq),
        "Regressor.polar": lambda: reg.polar(q),
        "paper.Y1": lambda: paper.Y1(q, dq, ddq),
        "paper.Y2": lambda: paper.Y2(q, dq, qd, dqd, ddqd, alpha),
        "paper.Y3": lambda: paper.Y3(q, dq, q_prev, dq_prev),
        "paper.Y4": lambda: paper.Y4(q, dq),
        "paper.batch_Y1 (1000 samples)": lambda: paper.batch_Y1(Q, DQ, DDQ),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20, help="repeats (median taken)")
    parser.add_argument("--calls", type=int, default=2000, help="calls per repeat")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.calls < 1:
        parser.error("--repeats and --calls must be >= 1")

    robot = load_model(with_geometry=False)
    results = {name: time_call(fn, args.repeats, args.calls) for name, fn in cases(robot).items()}
    meta = {
        "urdf": str(robot.urdf_path),
        "repeats": args.repeats,
        "calls": args.calls,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "machine": platform.machine(),
    }
    if args.json:
        json.dump({"meta": meta, "results": results}, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(
        f"µs per call, median of {args.repeats} × {args.calls} calls "
        f"(pinocchio {meta['pinocchio']}, numpy {meta['numpy']}, python {meta['python']})"
    )
    width = max(len(n) for n in results)
    print(f"{'function':<{width}}  {'median':>9}  {'min':>9}  {'max':>9}")
    for name, r in results.items():
        print(f"{name:<{width}}  {r['median_us']:9.2f}  {r['min_us']:9.2f}  {r['max_us']:9.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
