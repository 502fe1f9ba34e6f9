"""The controller's hot path against Pinocchio's floor, and the command line's start-up.

Prints three figures (each a ratio measured on this machine, in the same conditions):

* the median ``ICLController.step`` time over the median time of six
  ``pinocchio.computeJointTorqueRegressor`` calls (what one step's regressors cost), both
  timed interleaved, sample by sample, in this process; with the step's p50/p99/p99.9 [µs],
  and the same ratio for a step whose ICL update (``ICLEstimator.update``) is a no-op (what
  the rest of the step costs);
* the wall time of the whole process ``rassor-pin simulate --json --quiet`` (the paper's
  20 s run), median of ``--runs`` runs;
* the wall time of ``rassor-pin --help`` over that of ``python -c "import pinocchio, numpy"``
  (medians of ``--runs`` runs each, interleaved).

    python benchmarks/bench_step.py [--steps 20000] [--runs 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import time

import numpy as np
import pinocchio as pin

from rassor_pin.control.controller import ICLController
from rassor_pin.control.trajectory import paper_trajectory
from rassor_pin.dynamics.regressor import BASIS_INPUTS, Regressor
from rassor_pin.model.loading import load_model


def step_vs_regressors(steps: int) -> dict[str, float]:
    """Interleaved samples of one step and of six regressor calls [µs]."""
    robot = load_model(with_geometry=False)
    reg = Regressor(robot)
    traj = paper_trajectory()
    ctrl = ICLController(reg, traj, theta_hat0=robot.theta)
    bare = ICLController(Regressor(robot), traj, theta_hat0=robot.theta)
    theta = bare.theta_hat
    bare.estimator.update = lambda *args: theta  # type: ignore[method-assign]
    m, d = robot.model, robot.model.createData()
    f = pin.computeJointTorqueRegressor
    (v0, a0), (v1, a1), (v2, a2), (v3, a3), (v4, a4), (v5, a5) = BASIS_INPUTS
    h = ctrl.dt
    t_all = np.arange(steps + 1000) * h
    qd_all, dqd_all, _ = traj.evaluate(t_all)
    q_all = qd_all + 1e-3 * np.sin(3.0 * t_all)[:, None]  # near the trajectory, moving
    dq_all = dqd_all + 3e-3 * np.cos(3.0 * t_all)[:, None]
    for k in range(1000):  # fill the window: every step below does all the ICL work
        ctrl.step(float(t_all[k]), q_all[k], dq_all[k])
        bare.step(float(t_all[k]), q_all[k], dq_all[k])
    step = np.empty(steps)
    six = np.empty(steps)
    no_icl = np.empty(steps)
    clock = time.perf_counter
    for i in range(steps):
        k = 1000 + i
        q, dq, t = q_all[k], dq_all[k], float(t_all[k])
        t0 = clock()
        f(m, d, q, v0, a0)
        f(m, d, q, v1, a1)
        f(m, d, q, v2, a2)
        f(m, d, q, v3, a3)
        f(m, d, q, v4, a4)
        f(m, d, q, v5, a5)
        t1 = clock()
        ctrl.step(t, q, dq)
        t2 = clock()
        bare.step(t, q, dq)
        t3 = clock()
        six[i] = t1 - t0
        step[i] = t2 - t1
        no_icl[i] = t3 - t2
    step *= 1e6
    six *= 1e6
    no_icl *= 1e6
    return {
        "six_regressors_p50_us": float(np.median(six)),
        "step_p50_us": float(np.median(step)),
        "step_p99_us": float(np.percentile(step, 99)),
        "step_p99.9_us": float(np.percentile(step, 99.9)),
        "ratio_step_over_six_regressors": float(np.median(step) / np.median(six)),
        "step_without_icl_update_p50_us": float(np.median(no_icl)),
        "ratio_step_without_icl_update": float(np.median(no_icl) / np.median(six)),
    }


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def process_times(runs: int) -> dict[str, float]:
    """Whole-process wall times [s] (medians over ``runs``)."""
    exe = shutil.which("rassor-pin") or "rassor-pin"
    cli = [exe] if shutil.which("rassor-pin") else [sys.executable, "-m", "rassor_pin.cli"]
    del exe
    _wall([*cli, "simulate", "--json", "--quiet"])  # warm the numba cache and the page cache
    sim = [_wall([*cli, "simulate", "--json", "--quiet"]) for _ in range(runs)]
    helps, imports = [], []
    for _ in range(runs):
        helps.append(_wall([*cli, "--help"]))
        imports.append(_wall([sys.executable, "-c", "import pinocchio, numpy"]))
    h, i = statistics.median(helps), statistics.median(imports)
    return {
        "simulate_json_quiet_s": statistics.median(sim),
        "simulate_json_quiet_min_s": min(sim),
        "help_s": h,
        "import_pinocchio_numpy_s": i,
        "ratio_help_over_import": h / i,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="timed steps")
    parser.add_argument("--runs", type=int, default=5, help="runs of each process")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = parser.parse_args(argv)
    if args.steps < 100 or args.runs < 1:
        parser.error("--steps must be >= 100 and --runs >= 1")
    out = {**step_vs_regressors(args.steps), **process_times(args.runs)}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"step: {out['ratio_step_over_six_regressors']:.2f}× six computeJointTorqueRegressor "
        f"calls ({out['step_p50_us']:.1f} vs {out['six_regressors_p50_us']:.1f} µs, medians); "
        f"step p50/p99/p99.9 = {out['step_p50_us']:.1f} / {out['step_p99_us']:.1f} / "
        f"{out['step_p99.9_us']:.1f} µs"
    )
    print(
        f"step with a no-op ICL update: {out['ratio_step_without_icl_update']:.2f}× "
        f"({out['step_without_icl_update_p50_us']:.1f} µs)"
    )
    print(
        f"rassor-pin simulate --json --quiet (20 s paper run, whole process): "
        f"{out['simulate_json_quiet_s']:.2f} s median of {args.runs} "
        f"(min {out['simulate_json_quiet_min_s']:.2f} s)"
    )
    print(
        f"rassor-pin --help: {out['help_s']:.3f} s = {out['ratio_help_over_import']:.2f}× "
        f'python -c "import pinocchio, numpy" ({out["import_pinocchio_numpy_s"]:.3f} s)'
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
