"""``rassor-pin sweep``: Monte Carlo over seeds and scenario fields, in parallel; the error
table per estimator, split by the swept values."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ScenarioError
from ..sim import sweep as sw
from ..sim.scenario import apply_overrides, default_scenario, load_scenario
from .common import CliError, OutputDir, add_force_option, check_memory, number, print_json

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
    arg = p.add_argument
    # fmt: off
    arg("--scenario", metavar="FILE",
        help="base scenario TOML or a shipped scenario's name (default: the paper's)")
    arg("--seeds", metavar="N", type=int, default=5, help="seeds per grid point (5)")
    arg("--seed-start", metavar="S", type=int, default=0, help="first seed (0): seeds S..S+N-1")
    arg("--set", metavar="SECTION.KEY=V1[,V2...]", action="append", default=[], dest="sets",
        help="sweep a scenario field over values (repeatable; the grid is their product), "
        "e.g. sensors.tau_noise_std=0,0.01 or robot.urdf=rassor.urdf,rassor_drum.urdf; a "
        "per-joint field takes one number for both joints or [a,b]")
    arg("--duration", metavar="S", type=number("a time [s]", low=0.0), help="per run [s]")
    arg("--jobs", metavar="N", type=int, default=None, help="parallel workers (cores)")
    arg("--dask", metavar="ADDRESS",
        help="run on a Dask cluster: a scheduler address (tcp://host:8786) or 'local' for a "
        "LocalCluster of --jobs workers (needs the 'dask' extra)")
    arg("--gradient", action="store_true",
        help="also run the gradient-only baseline (no ICL term; doubles the time)")
    arg("--out", metavar="DIR", default="sweep-results", help="output folder")
    add_force_option(p)
    arg("--json", action="store_true", help="one JSON summary object on stdout")
    arg("--quiet", action="store_true", help="no progress bar")
    # fmt: on
    p.set_defaults(func=run)


def _summary(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per estimator: mean, mean |e| and worst |e| of the error [g], and the runs it had."""
    out: dict[str, dict[str, Any]] = {}
    for name in sw.error_names(rows):
        e = np.array([float(r.get(f"{name}_error_g", math.nan)) for r in rows], dtype=float)
        e = e[np.isfinite(e)]
        stats = (e.mean(), np.abs(e).mean(), np.abs(e).max()) if e.size else (None,) * 3
        keys = ("mean_error_g", "mean_abs_error_g", "worst_abs_error_g")
        out[name] = {k: None if v is None else float(v) for k, v in zip(keys, stats, strict=True)}
        out[name]["identifiable_runs"] = int(e.size)
    return out


def _by_setting(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """:func:`_summary` of each grid setting (the swept values that differ between runs)."""
    cols, settings = sw.sweep_settings(rows)
    out = []
    for values in dict.fromkeys(settings):
        group = [r for r, s in zip(rows, settings, strict=True) if s == values]
        out.append({"setting": dict(zip(cols, values, strict=True)),
                    "label": sw.setting_label(cols, values), "runs": len(group),
                    "estimators": _summary(group)})  # fmt: skip
    return out


def _base(args: argparse.Namespace) -> Any:
    """The base scenario with ``--duration``, checked."""
    if args.seeds < 1:
        raise ScenarioError("must be >= 1", "--seeds", args.seeds)
    if args.seed_start < 0:
        raise CliError(f"--seed-start {args.seed_start} must be >= 0")
    if args.jobs is not None and args.jobs < 1:
        raise ScenarioError("must be >= 1", "--jobs", args.jobs)
    base = load_scenario(args.scenario) if args.scenario else default_scenario()
    if args.duration is not None:
        if not args.duration > base.gains.window:
            msg = f"must exceed the window Δt = {base.gains.window} s"
            raise ScenarioError(msg, "--duration", args.duration)
        base = apply_overrides(base, {"run.duration": args.duration})
    check_memory(base.run.duration, base.run.rate)
    return base


def run(args: argparse.Namespace) -> int:
    base = _base(args)
    sets = [sw.parse_set(s) for s in args.sets]
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    tasks = sw.make_tasks(base, sets, seeds, gradient=args.gradient)
    out = OutputDir(args.out, [RUNS, ERRORS], last=RUNS, inputs=[base.source], force=args.force)
    if args.dask is not None:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise CliError(
                "--dask needs dask.distributed; pip install 'rassor-pin[dask]'"
            ) from None
    rows = sw.run_sweep(tasks, jobs=args.jobs, dask=args.dask, progress=not args.quiet)
    with out:
        sw.plot_errors(rows, out.path(ERRORS))
        sw.write_csv(rows, out.path(RUNS))
        out.commit()
    csv_path, png_path = Path(args.out) / RUNS, Path(args.out) / ERRORS
    failed = [r for r in rows if r.get("status") != "ok"]
    groups = _by_setting(rows)
    if args.json:
        print_json({"runs": len(rows), "failed": len(failed), "runs_csv": str(csv_path),
                    "errors_png": str(png_path), "grid": dict(sets), "seeds": list(seeds),
                    "estimators": _summary(rows), "by_setting": groups})  # fmt: skip
    else:
        print(f"{len(rows)} runs ({len(failed)} failed) -> {csv_path}, {png_path}")
        for g in groups:
            if len(groups) > 1:
                print(f"{g['label']} ({g['runs']} runs):")
            print(_table(g["estimators"], g["runs"]))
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
