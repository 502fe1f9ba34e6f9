"""The controller's hot path against Pinocchio's floor, and the command line's start-up.

* Per robot (N = 2 paper RASSOR, 3 excavator_3dof, 4 rassor_full, 6 UR5 + 2 kg payload): the
  median ``ICLController.step`` time over the median time of the regressor floor, min(1 + N +
  N(N+1)/2, 2N + 4) ``pinocchio.computeJointTorqueRegressor`` calls (the fewest evaluations
  any plan needs), timed interleaved sample by sample in this process; with p50/p99 [µs].
* Unless ``--no-process``: the wall time of ``rassor-pin simulate --json --quiet`` (the paper's
  20 s run, median of ``--runs``) and of ``rassor-pin --help`` over ``python -c "import
  pinocchio, numpy"`` (interleaved medians).

    python benchmarks/bench_step.py [--steps 20000] [--runs 5] [--no-process] [--json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from rassor_pin.control.controller import ICLController
from rassor_pin.design import DesignSettings, design_excitation
from rassor_pin.model.example_arm import arm_with_payload
from rassor_pin.model.loading import load_model

WARMUP = 1000
"""Steps before timing: the window is full, so every timed step does all the ICL work."""


def robots(tmp: Path) -> list[tuple[str, object]]:
    """(name, robot) of the benchmark's robots, N = 2, 3, 4, 6."""
    return [
        ("rassor", load_model("rassor.urdf", with_geometry=False)),
        ("excavator_3dof", load_model("excavator_3dof.urdf", 9.80665, with_geometry=False)),
        ("rassor_full", load_model("rassor_full.urdf", with_geometry=False)),
        ("ur5+payload", load_model(arm_with_payload("ur5", 2.0, out_dir=tmp), 9.81,
                                    with_geometry=False)),
    ]  # fmt: skip


def floor_calls(n: int) -> int:
    """Regressor evaluations of the cheaper plan: polar 1 + N + N(N+1)/2, direct 2N + 4."""
    return min(1 + n + n * (n + 1) // 2, 2 * n + 4)


def step_vs_floor(name: str, robot, steps: int) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Interleaved samples of one step and of the floor's regressor calls [µs]."""
    traj = design_excitation(robot, settings=DesignSettings.fast()).trajectory
    ctrl = ICLController(robot, traj)
    n, calls = robot.nv, floor_calls(robot.nv)
    rng = np.random.default_rng(0)
    V, A = rng.standard_normal((calls, n)), rng.standard_normal((calls, n))
    m, d, f = robot.model, robot.model.createData(), pin.computeJointTorqueRegressor
    t_all = np.arange(steps + WARMUP) * ctrl.dt
    qd, dqd, _ = traj.evaluate(t_all)
    q_all = qd + 1e-3 * np.sin(3.0 * t_all)[:, None]  # near the trajectory, moving
    dq_all = dqd + 3e-3 * np.cos(3.0 * t_all)[:, None]
    configs = robot.configs(q_all)
    for k in range(WARMUP):
        ctrl.step(float(t_all[k]), q_all[k], dq_all[k])
    step, floor = np.empty(steps), np.empty(steps)
    clock = time.perf_counter
    for i in range(steps):
        k = WARMUP + i
        q, dq, t, c = q_all[k], dq_all[k], float(t_all[k]), configs[k]
        t0 = clock()
        for j in range(calls):
            f(m, d, c, V[j], A[j])
        t1 = clock()
        ctrl.step(t, q, dq)
        step[i], floor[i] = clock() - t1, t1 - t0
    step, floor = step * 1e6, floor * 1e6
    return {
        "robot": name,  # type: ignore[dict-item]
        "N": n,
        "p": ctrl.param.n,
        "plan": ctrl.regressor.plan,  # type: ignore[dict-item]
        "floor_calls": calls,
        "floor_p50_us": float(np.median(floor)),
        "step_p50_us": float(np.median(step)),
        "step_p99_us": float(np.percentile(step, 99)),
        "ratio_step_over_floor": float(np.median(step) / np.median(floor)),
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
    parser.add_argument("--steps", type=int, default=20000, help="timed steps per robot")
    parser.add_argument("--runs", type=int, default=5, help="runs of each process")
    parser.add_argument("--no-process", action="store_true", help="only the step ratios")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = parser.parse_args(argv)
    if args.steps < 100 or args.runs < 1:
        parser.error("--steps must be >= 100 and --runs >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        rows = [step_vs_floor(name, r, args.steps) for name, r in robots(Path(tmp))]
    out: dict[str, object] = {"steps": rows}
    if not args.no_process:
        out |= process_times(args.runs)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for r in rows:
        print(
            f"{r['robot']:15s} N = {r['N']}  p = {r['p']:3d}  {r['plan']:6s} step "
            f"{r['ratio_step_over_floor']:.2f}× the floor of {r['floor_calls']} regressor calls "
            f"({r['step_p50_us']:.1f} vs {r['floor_p50_us']:.1f} µs, medians; p99 "
            f"{r['step_p99_us']:.1f} µs)"
        )
    if not args.no_process:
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
