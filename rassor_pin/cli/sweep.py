"""``rassor-pin sweep``: Monte Carlo over seeds and scenario fields, in parallel."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ScenarioError
from ..sim.scenario import apply_overrides, default_scenario, load_scenario
from ..sim.sweep import error_names, make_tasks, parse_set, plot_errors, run_sweep, write_csv
from .common import (
    CliError,
    OutputDir,
    add_force_option,
    check_memory,
    input_file,
    number,
    print_json,
)

RUNS = "runs.csv"
"""The table of runs, written last (the figure before it)."""
ERRORS = "errors.png"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="Monte Carlo over seeds and scenario fields; runs.csv + errors.png",
        description="Run the closed loop for every combination of the --set values and every "
        "seed, in parallel (process pool, or a Dask cluster with --dask), and write "
        "DIR/runs.csv (one row per run: the swept fields, the seed, each estimator's and "
        "baseline's kg / std / identifiable / error in g) and DIR/errors.png (error "
        "distribution per estimator). Example: rassor-pin sweep --seeds 5 "
        "--set sensors.tau_noise_std=0,0.01 --set robot.regolith_mass=1,3 --duration 30 "
        "--jobs 2 --out DIR",
    )
    p.add_argument("--scenario", metavar="FILE", help="base scenario TOML (default: the paper's)")
    p.add_argument("--seeds", metavar="N", type=int, default=5, help="seeds per grid point (5)")
    p.add_argument(
        "--seed-start", metavar="S", type=int, default=0, help="first seed (0): seeds S..S+N-1"
    )
    p.add_argument(
        "--set",
        metavar="SECTION.KEY=V1[,V2...]",
        action="append",
        default=[],
        dest="sets",
        help="sweep a scenario field over values (repeatable; the grid is their product), e.g. "
        "sensors.tau_noise_std=0,0.01 or robot.urdf=rassor.urdf,rassor_drum.urdf; a per-joint "
        "field takes one number for both joints or [a,b]",
    )
    p.add_argument(
        "--duration", metavar="S", type=number("a time [s]", low=0.0), help="per run [s]"
    )
    p.add_argument("--jobs", metavar="N", type=int, default=None, help="parallel workers (cores)")
    p.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on a Dask cluster: a scheduler address (tcp://host:8786) or 'local' for a "
        "LocalCluster of --jobs workers (needs the 'dask' extra)",
    )
    p.add_argument(
        "--gradient",
        action="store_true",
        help="also run the gradient-only baseline (no ICL term; doubles the time)",
    )
    p.add_argument("--out", metavar="DIR", default="sweep-results", help="output folder")
    add_force_option(p)
    p.add_argument("--json", action="store_true", help="one JSON summary object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _summary(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for name in error_names(rows):
        e = np.array([float(r.get(f"{name}_error_g", math.nan)) for r in rows], dtype=float)
        ok = np.isfinite(e)
        out[name] = {
            "mean_error_g": float(e[ok].mean()) if ok.any() else None,
            "mean_abs_error_g": float(np.abs(e[ok]).mean()) if ok.any() else None,
            "worst_abs_error_g": float(np.abs(e[ok]).max()) if ok.any() else None,
            "identifiable_runs": int(ok.sum()),
        }
    return out


def run(args: argparse.Namespace) -> int:
    if args.seeds < 1:
        raise ScenarioError("must be >= 1", "--seeds", args.seeds)
    if args.seed_start < 0:
        raise CliError(f"--seed-start {args.seed_start} must be >= 0")
    if args.jobs is not None and args.jobs < 1:
        raise ScenarioError("must be >= 1", "--jobs", args.jobs)
    if args.scenario:
        input_file(args.scenario, "--scenario")
    base = load_scenario(args.scenario) if args.scenario else default_scenario()
    if args.duration is not None:
        if not args.duration > base.gains.window:
            raise ScenarioError(
                f"must exceed the window Δt = {base.gains.window} s", "--duration", args.duration
            )
        base = apply_overrides(base, {"run.duration": args.duration})
    sets = [parse_set(s) for s in args.sets]
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    tasks = make_tasks(base, sets, seeds, gradient=args.gradient)
    check_memory(base.run.duration, base.run.rate)
    out = OutputDir(args.out, [RUNS, ERRORS], last=RUNS, inputs=[args.scenario], force=args.force)
    if args.dask is not None:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            print(
                "rassor-pin sweep: error: --dask needs dask.distributed; "
                "pip install 'rassor-pin[dask]'",
                file=sys.stderr,
            )
            return 2
    rows = run_sweep(tasks, jobs=args.jobs, dask=args.dask, progress=not args.quiet)
    with out:
        plot_errors(rows, out.path(ERRORS))
        write_csv(rows, out.path(RUNS))
        out.commit()
    csv_path, png_path = Path(args.out) / RUNS, Path(args.out) / ERRORS
    failed = [r for r in rows if r.get("status") != "ok"]
    summary = _summary(rows)
    if args.json:
        print_json(
            {
                "runs": len(rows),
                "failed": len(failed),
                "runs_csv": str(csv_path),
                "errors_png": str(png_path),
                "grid": {k: v for k, v in sets},
                "seeds": list(seeds),
                "estimators": summary,
            }
        )
    else:
        print(f"{len(rows)} runs ({len(failed)} failed) -> {csv_path}, {png_path}")
        print(_table(summary, len(rows)))
    for r in failed:
        print(
            f"rassor-pin sweep: run seed {r.get('seed')} failed: {r.get('status')}", file=sys.stderr
        )
    return 3 if failed else 0


def _table(summary: dict[str, dict[str, Any]], runs: int) -> str:
    """The error per estimator, one line each."""

    def f(x: float | None) -> str:
        return "n/i" if x is None else f"{x:.4g}"

    lines = [f"{'estimator':20s} {'mean [g]':>10s} {'mean|e| [g]':>12s} {'worst [g]':>10s}  ok"]
    for name, s in summary.items():
        lines.append(
            f"{name:20s} {f(s['mean_error_g']):>10s} {f(s['mean_abs_error_g']):>12s} "
            f"{f(s['worst_abs_error_g']):>10s}  {s['identifiable_runs']}/{runs}"
        )
    return "\n".join(lines)
