"""Mass estimation with joint encoders and no rate sensor.

The default scenario (paper trajectory and gains, 3 kg of regolith, lunar gravity, 1 kHz),
30 s, σ_τ = 0.01 N·m, a 12-bit (4096 counts/rev) or 14-bit (16384) encoder and no rate sensor
(the controller's q̇ is the sensor model's differentiated, filtered angle). For each seed the
default estimator ``physical`` on:

* **online**: the velocity-free stack of :func:`rassor_pin.estimation.windows.rebuild_stack`
  with ``online=True`` (the windows an online estimator has at t = 30 s with the fixed lag of
  :class:`rassor_pin.estimation.smoothing.FixedLagSmoother`, 0.1 s);
* **offline log**: the run written as a CSV log without rate columns
  (:func:`rassor_pin.io.log_writing.write_log` with ``velocity=False``), read back
  (:func:`rassor_pin.io.log_reading.read_log`) and replayed by
  :func:`rassor_pin.estimation.windows.log_stack`;
* **rassor-pin estimate**: the same log through :func:`rassor_pin.estimation.log.estimate_log`
  (what the CLI does: its payload estimators use the velocity-free stack when the log has no
  rate columns; with the plausibility checks).

Prints the table (mean / worst |error| [g], median σ [g], seeds with |error| <= 3σ) and writes
it into docs/robustness.md between the BEGIN/END encoder markers::

    python benchmarks/bench_encoder.py [--seeds 20] [--duration 30] [--jobs 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation.payload_model import PayloadModel
from rassor_pin.estimation.physical import MassEstimate, physical_masses
from rassor_pin.estimation.windows import log_stack, rebuild_stack
from rassor_pin.sim.scenario import default_scenario, run_scenario
from rassor_pin.sim.sensors import SensorModel

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "robustness.md"
BEGIN, END = "<!-- BEGIN encoder table -->", "<!-- END encoder table -->"
COUNTS = {"12-bit": 4096, "14-bit": 16384}
ROUTES = ("online", "offline log", "rassor-pin estimate")


def run_seed(args: tuple[int, int, float]) -> dict[str, tuple[float, float]]:
    """(error [g], σ [g]) of every route for one encoder resolution and seed."""
    from rassor_pin.estimation.log import estimate_log
    from rassor_pin.io.log_reading import read_log
    from rassor_pin.io.log_writing import write_log

    counts, seed, duration = args
    sc = default_scenario()
    sens = SensorModel(tau_noise_std=0.01, encoder_counts_per_rev=counts, seed=seed)
    sc = dataclasses.replace(sc, sensors=sens, run=dataclasses.replace(sc.run, duration=duration))
    res = run_scenario(sc)
    robot = res.robot
    link = robot.payload_links[0]
    m_true = robot.payload_masses()[link]
    reg = Regressor(robot, res.param)
    model = PayloadModel(reg)

    def err(e: MassEstimate) -> tuple[float, float]:
        return 1e3 * (e.kg - m_true), 1e3 * e.std_kg

    online = rebuild_stack(res, offsets=True, drift=True, online=True, regressor=reg)
    out = {"online": err(physical_masses(model, online)[link])}
    with tempfile.TemporaryDirectory() as d:
        path = write_log(res, Path(d) / "run.csv", velocity=False)
        log = read_log(path)  # default checks: the chatter of τ is not taken for outliers
    st = log_stack(log, robot, res.gains, offsets=True, drift=True, regressor=reg)
    out["offline log"] = err(physical_masses(model, st)[link])
    est = estimate_log(log, robot, run_icl=False)
    out["rassor-pin estimate"] = err(est.payloads[link])
    return out


def summarize(runs: list[dict[str, tuple[float, float]]], route: str) -> str:
    """'mean / worst | median σ | k/n within 3σ' of one route."""
    a = np.array([r[route] for r in runs], dtype=float)
    err, std = a[:, 0], a[:, 1]
    ok = int(np.sum(np.abs(err) <= 3 * std))
    return f"{err.mean():+.3g} / {np.abs(err).max():.3g} | {np.median(std):.3g} | {ok}/{len(err)}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-doc", action="store_true", help="do not rewrite docs/robustness.md")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    tasks = [(c, s, a.duration) for c in COUNTS.values() for s in range(a.seeds)]
    with ProcessPoolExecutor(a.jobs) as ex:
        results = list(ex.map(run_seed, tasks))
    lines = [
        "| encoder, no rate sensor | route | mean / worst error [g] | median σ [g] | "
        "|error| <= 3σ |",
        "|---|---|---|---|---|",
    ]
    for label, c in COUNTS.items():
        runs = [r for (cc, _, _), r in zip(tasks, results, strict=True) if cc == c]
        lines += [f"| {label} | {route} | {summarize(runs, route)} |" for route in ROUTES]
    wall = time.perf_counter() - t0
    lines.append("")
    lines.append(
        f"Default estimator `physical`, {a.seeds} seeds, {a.duration:g} s of the default scenario, "
        f"σ_τ = 0.01 N·m. Regenerate with `python benchmarks/bench_encoder.py` "
        f"({wall / 60:.1f} min with {a.jobs} jobs)."
    )
    table = "\n".join(lines)
    print(table)
    if not a.no_doc and DOC.exists():
        text = DOC.read_text()
        if BEGIN in text and END in text:
            pre, rest = text.split(BEGIN, 1)
            _, post = rest.split(END, 1)
            DOC.write_text(f"{pre}{BEGIN}\n{table}\n{END}{post}")
    return 0 if all(math.isfinite(v) for r in results for e in r.values() for v in e) else 1


if __name__ == "__main__":
    sys.exit(main())
