"""Robustness of the regolith-mass estimators to real sensors and actuators.

Final mass error m̂_reg − m_reg [g] after 30 s of the paper's trajectory and gains (Table 1,
§V; 3 kg of regolith, lunar gravity, 1 kHz), mean (signed) and worst (largest |error|) over
5 noise seeds, for every estimator of :func:`rassor_pin.estimation.estimators.estimate_all` and
the two baselines (static torque weighing, gradient-only adaptation), under:

* no noise;
* noise: white σ_q = 1e-4 rad, σ_q̇ = 1e-3 rad/s, σ_τ = 0.01 N·m;
* noise + 0.05 N·m torque-sensor bias (both joints);
* noise + bias + 0.002 N·m/s torque drift (both joints);
* 12-bit encoder (4096 counts/rev, q̇ differentiated and filtered at 50 Hz, the sensor model's
  default) + the q and τ noise; the same with the velocity filter at 10 Hz;
* noise + torque saturation at 80 % of the noise-free run's peak |τ| per joint;
* urdf/rassor_drum.urdf (real drum shell, a lump of regolith, a real arm): no noise; noise.

Runs in parallel on the machine's cores (ProcessPoolExecutor, through rassor_pin.sim.sweep); takes
several minutes on 2 cores. Prints the table and writes it into docs/robustness.md (between the
BEGIN/END markers), the runs to OUT/runs.csv and the error plot to OUT/errors.png::

    python benchmarks/bench_robustness.py [--seeds 5] [--duration 30] [--jobs 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rassor_pin.estimation.estimators import DEFAULT_ESTIMATOR
from rassor_pin.sim.scenario import apply_overrides, default_scenario
from rassor_pin.sim.sweep import SweepTask, plot_errors, run_sweep, run_task, write_csv

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "robustness.md"
BEGIN, END = "<!-- BEGIN robustness table -->", "<!-- END robustness table -->"

NOISE = {
    "sensors.q_noise_std": 1e-4,
    "sensors.dq_noise_std": 1e-3,
    "sensors.tau_noise_std": 0.01,
}
BIAS = {**NOISE, "sensors.tau_bias": 0.05}
DRIFT = {**BIAS, "sensors.tau_drift": 0.002}
ENCODER = {**NOISE, "sensors.encoder_counts_per_rev": 4096}
ENCODER_10HZ = {**ENCODER, "sensors.velocity_filter_hz": 10.0}
DRUM = {"robot.urdf": "rassor_drum.urdf"}

COLUMNS = (
    "eq17",
    "eq17_p3",
    "point_regolith",
    "g1",
    "inertia",
    "physical_nooffset",
    "physical",
    "static",
    "gradient",
)


def conditions(peak: np.ndarray) -> list[tuple[str, dict[str, Any], bool]]:
    """(label, overrides, noisy) of every condition but the noise-free paper run."""
    sat = {**NOISE, "actuators.tau_limit": [float(x) for x in 0.8 * peak]}
    return [
        ("noise", NOISE, True),
        ("noise + 0.05 N·m bias", BIAS, True),
        ("noise + bias + 0.002 N·m/s drift", DRIFT, True),
        ("12-bit encoder + noise", ENCODER, True),
        ("12-bit encoder + noise, 10 Hz velocity filter", ENCODER_10HZ, True),
        ("noise + saturation at 80 % peak", sat, True),
        ("drum URDF, no noise", DRUM, False),
        ("drum URDF, noise", {**DRUM, **NOISE}, True),
    ]


def cell(rows: list[dict[str, Any]], name: str) -> str:
    errs = np.array([float(r.get(f"{name}_error_g", math.nan)) for r in rows], dtype=float)
    ok = np.isfinite(errs)
    if not ok.any():
        return "n/i"
    mean, worst = float(errs[ok].mean()), float(np.abs(errs[ok]).max())
    text = f"{mean:+.3g} / {worst:.3g}"
    if not ok.all():
        text += f" ({int((~ok).sum())} n/i)"
    return text


def table(groups: list[tuple[str, list[dict[str, Any]]]]) -> str:
    head = "| condition | " + " | ".join(
        f"**{c}**" if c == DEFAULT_ESTIMATOR else c for c in COLUMNS
    )
    lines = [head + " |", "|" + "---|" * (len(COLUMNS) + 1)]
    for label, rows in groups:
        lines.append(f"| {label} | " + " | ".join(cell(rows, c) for c in COLUMNS) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "robustness")
    ap.add_argument("--no-doc", action="store_true", help="do not rewrite docs/robustness.md")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    base = apply_overrides(default_scenario(), {"run.duration": args.duration})
    data = base.to_dict()
    seeds = list(range(1, args.seeds + 1))

    # The noise-free run: its own row (identical for every seed) and the peak torque demand.
    clean = run_task(SweepTask(data, base.source, 0, {}, gradient=True))
    if clean.get("status") != "ok":
        print(f"noise-free run failed: {clean.get('status')}", file=sys.stderr)
        return 1
    peak = np.array([clean["tau_peak1_Nm"], clean["tau_peak2_Nm"]])
    conds = conditions(peak)
    tasks: list[SweepTask] = []
    labels: list[str] = []
    for label, ov, noisy in conds:
        for s in seeds if noisy else [0]:
            tasks.append(SweepTask(data, base.source, s, dict(ov), gradient=True))
            labels.append(label)
    rows = run_sweep(tasks, jobs=args.jobs, progress=True)
    for r, label in zip(rows, labels, strict=True):
        r["condition"] = label
    clean["condition"] = "no noise"
    all_rows = [clean, *rows]
    groups = [("no noise", [clean])]
    for label, _, _ in conds:
        groups.append((label, [r for r in rows if r["condition"] == label]))
    bad = [r for r in all_rows if r.get("status") != "ok"]
    for r in bad:
        print(f"failed run ({r['condition']}, seed {r['seed']}): {r['status']}", file=sys.stderr)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(all_rows, args.out / "runs.csv")
    plot_errors(
        [r for r in rows if r["condition"] == "noise"],
        args.out / "errors.png",
        title="final mass error, noise (σ_q 1e-4 rad, σ_q̇ 1e-3 rad/s, σ_τ 0.01 N·m)",
    )

    elapsed = time.perf_counter() - start
    text = table(groups)
    note = (
        f"Final error m̂_reg − m_reg [g]: mean (signed) / worst |error| over {args.seeds} seeds "
        f"(one run where there is no noise), {args.duration:g} s runs of the paper's trajectory "
        f"and gains, 3 kg of regolith; n/i = not identifiable. Saturation at 80 % of the "
        f"noise-free peak |τ| = ({peak[0]:.3g}, {peak[1]:.3g}) N·m. Default estimator: "
        f"**{DEFAULT_ESTIMATOR}**. Regenerate with "
        f"`python benchmarks/bench_robustness.py` ({elapsed / 60:.1f} min with "
        f"{args.jobs} jobs)."
    )
    print(text)
    print()
    print(note)
    if not args.no_doc and DOC.is_file():
        doc = DOC.read_text(encoding="utf-8")
        if BEGIN in doc and END in doc:
            pre, _, rest = doc.partition(BEGIN)
            _, _, post = rest.partition(END)
            DOC.write_text(
                pre + BEGIN + "\n" + text + "\n\n" + note + "\n" + END + post, encoding="utf-8"
            )
            print(f"updated {DOC.relative_to(ROOT)}")
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
