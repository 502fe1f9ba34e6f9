"""Exciting trajectories: the paper's vs optimised ones, along q = q_d and in closed loop.

1. Designs the trajectory that ``rassor-pin excite`` writes by default (objective ``mass``,
   horizon 20 s, seed 0, paper §V constraints) and, for comparison, the one that maximizes
   λ_min (``--objective lambda_min``); reports the optimiser's wall time.
2. Excitation along q = q_d (no tracking error): λ_min{Σ 𝒴ᵢᵀ𝒴ᵢ} at 10 s and 20 s (weight 1
   per 1 kHz sample, every window; and the default stack: cumulative, reversal-free, weight
   100), time to λ_min >= 1, condition number, the predicted bias ± std of eq. (17) under the
   noise below, and the constraint check (5 kHz over 60 s).
3. Closed loop (paper Table 1 gains, the package's default cumulative stack, 1 kHz, 3 kg of
   regolith, lunar gravity), every run starting ON its trajectory (q(0) = q_d(0),
   q̇(0) = q̇_d(0); for the optimised ones that is at rest): θ̂(0) = 0 (the paper's) and
   θ̂(0) = the empty drum's θ (m_reg = 0: a robot that knows itself), without noise and with
   white noise σ_q = 1e-4 rad, σ_q̇ = 1e-3 rad/s, σ_τ = 0.01 N·m (seeds 0..N−1). Time to 1 %
   and to 0.1 % mass error = the first time after which |m̂_reg − m_reg| stays below 1 % /
   0.1 % of m_reg until the end; for the package's default estimator (``physical``) and for
   the paper's eq. (17). The paper's own §V start (off the trajectory) is a reference row.

Prints the tables (markdown); ``--doc`` also writes them into docs/excitation.md between the
BEGIN/END markers. Runs the simulations in parallel (``--jobs``); ~3–5 min on 2 cores::

    python benchmarks/bench_excitation.py [--seeds 5] [--duration 20] [--jobs 2] [--doc]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from rassor_pin.control.icl import StackPolicy
from rassor_pin.control.trajectory import CosineTrajectory, paper_trajectory
from rassor_pin.design.excitation import excitation, mass_error_prediction
from rassor_pin.design.trajectory_design import (
    DesignConstraints,
    DesignSettings,
    check_constraints,
    design_trajectory,
)
from rassor_pin.estimation import payload
from rassor_pin.model.loading import load_model
from rassor_pin.sim.simulation import SensorModel, simulate
from rassor_pin.sim.summary import mass_history, settle_time, summarize

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "excitation.md"
BEGIN, END = "<!-- BEGIN excitation tables -->", "<!-- END excitation tables -->"

NOISE = SensorModel(q_noise_std=1e-4, dq_noise_std=1e-3, tau_noise_std=0.01)
PAPER_Q0 = (math.sqrt(2) * math.pi / 2, -(1 + math.sqrt(2)) * math.pi / 2)


def _terms(traj: CosineTrajectory) -> tuple[Any, ...]:
    return tuple((j.offset, j.terms) for j in traj.joints)


def _from_terms(terms: tuple[Any, ...]) -> CosineTrajectory:
    (o1, t1), (o2, t2) = terms
    return CosineTrajectory.from_terms((o1, o2), t1, t2)


def _run(task: dict[str, Any]) -> dict[str, Any]:
    """One closed-loop run (in a worker process)."""
    robot = load_model(with_geometry=False)
    traj = _from_terms(task["terms"])
    if task["start"] == "on":
        q0, dq0, _ = traj(0.0)
    else:
        q0, dq0 = np.asarray(PAPER_Q0), np.zeros(2)
    theta0 = robot.with_regolith_mass(0.0).theta if task["prior"] == "empty" else None
    seed = task["seed"]
    sensors = None if seed is None else dataclasses.replace(NOISE, seed=seed)
    res = simulate(
        robot,
        traj,
        duration=task["duration"],
        q0=q0,
        dq0=dq0,
        theta_hat0=theta0,
        sensors=sensors,
    )
    summ = summarize(res)
    m_true = robot.m_reg
    m17 = mass_history(res, "eq17")
    err17 = m17 - m_true
    return {
        **{k: task[k] for k in ("name", "prior", "seed", "start")},
        "t1": summ.time_to_1pct_s,
        "t01": summ.time_to_0p1pct_s,
        "final_g": None
        if summ.m_reg_hat_final_kg is None
        else (summ.m_reg_hat_final_kg - m_true) * 1e3,
        "t1_eq17": settle_time(res.t, err17, 0.01 * m_true),
        "t01_eq17": settle_time(res.t, err17, 0.001 * m_true),
        "final_eq17_g": float(err17[-1] * 1e3) if math.isfinite(err17[-1]) else None,
        "lambda_sim": float(res.lambda_min[-1]),
        "e_max_mrad": float(np.abs(res.e).max() * 1e3),
        "wall_s": res.wall_s,
    }


def _t(x: float | None) -> str:
    return "never" if x is None else f"{x:.2f}"


def _g(x: float | None) -> str:
    return "—" if x is None else f"{x:+.1f}"


def _noisy(rows: list[dict[str, Any]], key: str) -> str:
    vals = [r[key] for r in rows]
    ok = [v for v in vals if v is not None]
    if not ok:
        return f"never (0/{len(vals)})"
    worst = "never" if len(ok) < len(vals) else f"{max(ok):.2f}"
    return f"{np.median(ok):.2f} / {worst} ({len(ok)}/{len(vals)})"


def _final_noisy(rows: list[dict[str, Any]], key: str) -> str:
    vals = [r[key] for r in rows]
    if any(v is None for v in vals):
        n_bad = sum(v is None for v in vals)
        vals = [v for v in vals if v is not None]
        if not vals:
            return "— (not identifiable)"
        return f"{np.mean(vals):+.1f} (max {max(vals, key=abs):+.1f}; {n_bad} not identif.)"
    return f"{np.mean(vals):+.1f} (max {max(vals, key=abs):+.1f})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="noise seeds (default 5)")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--doc", action="store_true", help="write the tables into docs/excitation.md")
    args = ap.parse_args(argv)

    robot = load_model(with_geometry=False)
    c = DesignConstraints()
    designs: dict[str, Any] = {}
    for name, objective in (("optimised (mass)", "mass"), ("optimised (λ_min)", "lambda_min")):
        t0 = time.perf_counter()
        res = design_trajectory(robot, c, DesignSettings(objective=objective))
        designs[name] = (res, time.perf_counter() - t0)
    trajs: dict[str, CosineTrajectory] = {"paper §V": paper_trajectory()}
    trajs.update({k: v[0].trajectory for k, v in designs.items()})

    out: list[str] = []
    out.append(
        f"Optimiser (default settings, seed 0, {os.cpu_count()} cores): "
        + "; ".join(
            f"{k}: {w:.1f} s, {r.solves} SLSQP solves, {r.evaluations} evaluations, "
            f"ω0 = {r.fourier.omega:.4g} rad/s (period {r.fourier.period:.3g} s)"
            for k, (r, w) in designs.items()
        )
    )
    out.append("")
    out.append("Along q = q_d (no tracking error), weight 1 per 1 kHz sample unless noted:")
    out.append("")
    out.append(
        "| trajectory | λ_min(10 s) | λ_min(20 s) | ×paper (20 s) | λ_min(20 s), default "
        "stack | time to λ_min ≥ 1 | cond(Σ(20 s)) | predicted eq.17 bias ± std (noise) "
        "| constraints (worst margin) |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|")
    lam_paper = excitation(trajs["paper §V"], horizon=20.0).lambda_min_final
    for name, tr in trajs.items():
        e10 = excitation(tr, horizon=10.0)
        e20 = excitation(tr, horizon=20.0)
        es = excitation(tr, horizon=20.0, policy=StackPolicy())
        pred = mass_error_prediction(tr, robot.theta, robot.constants.g, horizon=20.0)
        rep = check_constraints(tr, robot, c, duration=60.0)
        worst = min(rep.margins, key=lambda k: rep.margins[k])
        status = (
            "ok"
            if rep.ok
            else "violated: " + ", ".join(f"{k} {v:+.4f}" for k, v in rep.violations().items())
        )
        out.append(
            f"| {name} | {e10.lambda_min_final:.3g} | {e20.lambda_min_final:.3g} | "
            f"{e20.lambda_min_final / lam_paper:.3g} | {es.lambda_min_final:.3g} | "
            f"{_t(e20.time_to_threshold)} | {e20.condition_final:.3g} | "
            f"{pred.bias_kg * 1e3:+.3g} ± {pred.std_kg * 1e3:.3g} g | "
            f"{status} ({worst} {rep.margins[worst]:+.2g}) |"
        )
    out.append("")
    print("\n".join(out), flush=True)

    tasks = []
    for name, tr in trajs.items():
        for prior in ("zeros", "empty"):
            for seed in (None, *range(args.seeds)):
                tasks.append(
                    {
                        "name": name,
                        "terms": _terms(tr),
                        "prior": prior,
                        "seed": seed,
                        "start": "on",
                        "duration": args.duration,
                    }
                )
    for seed in (None, *range(args.seeds)):
        tasks.append(
            {
                "name": "paper §V",
                "terms": _terms(trajs["paper §V"]),
                "prior": "zeros",
                "seed": seed,
                "start": "paper",
                "duration": args.duration,
            }
        )
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(_run, tasks))
    wall = time.perf_counter() - t0

    tab: list[str] = []
    tab.append(
        f"Closed loop, {args.duration:g} s at 1 kHz (Table 1 gains, default cumulative stack); "
        f"time to 1 % / 0.1 % mass error [s]; noisy: median / worst over {args.seeds} seeds "
        "(reached/total); final error [g] (noisy: mean, largest):"
    )
    tab.append("")
    tab.append(
        "| trajectory | start | θ̂(0) | noise | 1 % (physical) | 0.1 % (physical) | final [g] "
        "(physical) | 1 % (eq. 17) | 0.1 % (eq. 17) | final [g] (eq. 17) |"
    )
    tab.append("|---|---|---|---|---|---|---|---|---|---|")
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["name"], r["start"], r["prior"]), []).append(r)
    for (name, start, prior), rs in groups.items():
        clean = next(r for r in rs if r["seed"] is None)
        noisy = [r for r in rs if r["seed"] is not None]
        st = "on q_d(0), q̇_d(0)" if start == "on" else "§V: q(0) = (√2π/2, −(1+√2)π/2)"
        pr = "0" if prior == "zeros" else "empty drum"
        tab.append(
            f"| {name} | {st} | {pr} | none | {_t(clean['t1'])} | {_t(clean['t01'])} | "
            f"{_g(clean['final_g'])} | {_t(clean['t1_eq17'])} | {_t(clean['t01_eq17'])} | "
            f"{_g(clean['final_eq17_g'])} |"
        )
        if noisy:
            tab.append(
                f"| {name} | {st} | {pr} | σ | {_noisy(noisy, 't1')} | {_noisy(noisy, 't01')} | "
                f"{_final_noisy(noisy, 'final_g')} | {_noisy(noisy, 't1_eq17')} | "
                f"{_noisy(noisy, 't01_eq17')} | {_final_noisy(noisy, 'final_eq17_g')} |"
            )
    tab.append("")
    tab.append(
        f"{len(rows)} runs in {wall:.0f} s on {args.jobs} workers; default estimator "
        f"`{payload.DEFAULT_ESTIMATOR}`. Command: `python benchmarks/bench_excitation.py "
        f"--seeds {args.seeds} --duration {args.duration:g}`"
    )
    print("\n".join(tab), flush=True)
    if args.doc:
        text = DOC.read_text(encoding="utf-8") if DOC.exists() else f"{BEGIN}\n{END}\n"
        if BEGIN not in text or END not in text:
            text += f"\n{BEGIN}\n{END}\n"
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        block = "\n".join([*out, *tab])
        DOC.write_text(f"{head}{BEGIN}\n{block}\n{END}{tail}", encoding="utf-8")
        print(f"wrote {DOC}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
